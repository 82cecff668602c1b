#!/usr/bin/env bash
# Create .venv with a Python >= 3.12 found on this machine and install the package into it.
# Used by `make demo` / `make test`; safe to re-run (pip skips what is already there).
set -euo pipefail
cd "$(dirname "$0")/.."

works() {  # a candidate interpreter must actually run and be >= 3.12 (pyenv shims may not)
  "$1" -c 'import sys, venv; sys.exit(0 if sys.version_info >= (3, 12) else 1)' >/dev/null 2>&1
}

find_python() {
  for c in python3.13 python3.12 python3; do
    if command -v "$c" >/dev/null 2>&1 && works "$c"; then command -v "$c"; return 0; fi
  done
  local root
  root=$(pyenv root 2>/dev/null || echo "$HOME/.pyenv")
  for c in "$root"/versions/3.13*/bin/python3 "$root"/versions/3.12*/bin/python3; do
    if [ -x "$c" ] && works "$c"; then echo "$c"; return 0; fi
  done
  return 1
}

if [ ! -x .venv/bin/python ] || ! works .venv/bin/python; then
  PY=$(find_python) || {
    echo "error: no Python >= 3.12 found. Install python3.12 (apt, pyenv or python.org) and re-run." >&2
    exit 2
  }
  echo "creating .venv with $PY ($("$PY" --version))"
  rm -rf .venv
  "$PY" -m venv .venv
  .venv/bin/python -m pip install --quiet --upgrade pip
fi
.venv/bin/python -m pip install --quiet -e ".[test]"
.venv/bin/python -c "import dolfinx_solver, dolfinx; print('dolfinx', dolfinx.__version__, 'ready in .venv')"
