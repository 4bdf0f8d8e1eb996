#!/usr/bin/env bash
# Installs what the headless-browser tests (tests/datagen/test_annotate.py) need: Debian's chromium and
# its matching chromedriver, and the selenium client in .venv. Safe to re-run: each step is skipped when
# its tool is already there. Needs root (or sudo) for apt-get; the tests skip, saying so, without it.
set -euo pipefail
cd "$(dirname "$0")/.."

missing=()
command -v chromium >/dev/null 2>&1 || missing+=(chromium)
command -v chromedriver >/dev/null 2>&1 || missing+=(chromium-driver)
if [ "${#missing[@]}" -gt 0 ]; then
  sudo=""
  if [ "$(id -u)" != 0 ]; then
    command -v sudo >/dev/null 2>&1 || { echo "error: installing ${missing[*]} needs root (apt-get)" >&2; exit 1; }
    sudo=sudo
  fi
  echo "==> installing ${missing[*]} (apt-get)"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

if ! .venv/bin/python -c 'import selenium' 2>/dev/null; then
  echo "==> installing selenium into .venv"
  .venv/bin/python -m pip install -q "selenium>=4.20,<5" 2> >(grep -v "^WARNING: Location" >&2)
fi
