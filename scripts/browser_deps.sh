#!/usr/bin/env bash
# Installs what the headless-browser tests (tests/datagen/test_annotate.py, test_teleop_live.py) need:
# Debian's chromium and its matching chromedriver, the selenium client in .venv, and Xvfb (a virtual
# display for the MuJoCo-viewer test). Safe to re-run: each step is skipped when
# its tool is already there. Without root or sudo it installs nothing system-wide and says so; the browser
# tests then skip with the command that installs them.
set -euo pipefail
cd "$(dirname "$0")/.."

missing=()
command -v chromium >/dev/null 2>&1 || missing+=(chromium)
command -v chromedriver >/dev/null 2>&1 || missing+=(chromium-driver)
command -v xvfb-run >/dev/null 2>&1 || missing+=(xvfb xauth)  # a display for MuJoCo's viewer (teleop)
if [ "${#missing[@]}" -gt 0 ]; then
  sudo=""
  if [ "$(id -u)" != 0 ]; then
    if ! command -v sudo >/dev/null 2>&1 || ! sudo -n true 2>/dev/null; then
      echo "note: ${missing[*]} not installed (apt-get needs root); the browser tests will skip." >&2
      echo "      To run them: sudo apt-get install ${missing[*]}" >&2
      missing=()
    else
      sudo=sudo
    fi
  fi
  if [ "${#missing[@]}" -gt 0 ]; then
    echo "==> installing ${missing[*]} (apt-get)"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
  fi
fi

if ! .venv/bin/python -c 'import selenium' 2>/dev/null; then
  echo "==> installing selenium into .venv"
  .venv/bin/python -m pip install -q "selenium>=4.20,<5" 2> >(grep -v "^WARNING: Location" >&2)
fi
