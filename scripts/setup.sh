#!/usr/bin/env bash
# One-command set-up on a fresh machine: finds Python >= 3.12 (pyenv installs included), makes .venv,
# installs the package with its test tools, and makes sure headless MuJoCo rendering (EGL) works.
# Safe to re-run: every step is skipped when already done.
set -euo pipefail
cd "$(dirname "$0")/.."

find_python() {
  local candidates=()
  [ -n "${PYTHON:-}" ] && candidates+=("$PYTHON")
  candidates+=(python3.13 python3.12 python3)
  local root="${PYENV_ROOT:-$HOME/.pyenv}"
  for v in "$root"/versions/3.1[2-9]*/bin/python3; do [ -x "$v" ] && candidates+=("$v"); done
  for c in "${candidates[@]}"; do
    local exe
    exe=$(command -v "$c" 2>/dev/null) || continue
    # pyenv shims fail unless the version is selected; ask the interpreter itself.
    if "$exe" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' 2>/dev/null; then
      echo "$exe"; return 0
    fi
  done
  return 1
}

if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)'; then
  PY=$(find_python) || {
    echo "error: lerobot-juicer needs Python >= 3.12 (LeRobot 0.6 does) and none was found." >&2
    echo "       Install one (e.g. 'pyenv install 3.12') or point PYTHON=/path/to/python3.12 at it." >&2
    exit 1
  }
  echo "==> creating .venv with $PY ($("$PY" --version))"
  rm -rf .venv
  "$PY" -m venv .venv
fi

stamp=.venv/.juicer-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  echo "==> installing lerobot_policy_juicer and its dependencies (first time: a few minutes)"
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -e ".[test]"
  touch "$stamp"
fi

# Headless rendering: MuJoCo's EGL back end needs libEGL plus Mesa's software driver on a GPU-less machine.
if ! ldconfig -p | grep -q "libEGL_mesa.so.0" || ! ldconfig -p | grep -q "libEGL.so.1"; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "==> installing EGL/Mesa libraries for headless rendering"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 >/dev/null
  else
    echo "warning: libEGL/Mesa not found; install libegl1 libegl-mesa0 libgl1-mesa-dri (or set MUJOCO_GL=osmesa with libosmesa6)" >&2
  fi
fi
echo "==> set-up done (python: $(.venv/bin/python --version))"
