#!/usr/bin/env bash
# One-command set-up on a fresh machine.
#   ./setup.sh demo   install leglab into .venv and run the main demo on its built-in default
#   ./setup.sh test   install leglab (with test extras) into .venv and run the whole test suite
# Extra arguments are passed on to the demo / to pytest.
set -euo pipefail
cd "$(dirname "$0")"

pick_python() {
  # Newest Drake wheels need Python 3.12; 3.11 works with an older Drake.
  for candidate in python3.12 "$(pyenv root 2>/dev/null)/versions/3.12"*/bin/python3.12 python3.11 python3; do
    if command -v "$candidate" >/dev/null 2>&1 && "$candidate" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
      echo "$candidate"; return 0
    fi
  done
  echo "setup.sh: needs Python >= 3.11" >&2; return 1
}

mode="${1:-}"; shift || true
case "$mode" in
  demo|test) ;;
  *) echo "usage: ./setup.sh demo|test [args...]" >&2; exit 2 ;;
esac

if [ ! -x .venv/bin/python ]; then
  "$(pick_python)" -m venv .venv
fi
# Install (editable, with the test extras) only when the packaging files changed since the last install:
# code changes need no reinstall, so a second run starts at once.
stamp=.venv/.leglab-install-stamp
want=$(cat pyproject.toml setup.py | sha256sum | cut -d' ' -f1)
if [ ! -x .venv/bin/leglab ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "setup.sh: installing leglab and its dependencies into .venv (a few minutes on a fresh machine)" >&2
  .venv/bin/python -m pip install --quiet --upgrade pip
  log=$(mktemp)
  if ! .venv/bin/python -m pip install --quiet -e ".[test]" >"$log" 2>&1; then
    cat "$log" >&2; rm -f "$log"; exit 1
  fi
  rm -f "$log"
  echo "$want" > "$stamp"
fi

if [ "$mode" = demo ]; then
  exec .venv/bin/leglab run humanoid-walk "$@"
else
  exec .venv/bin/python -m pytest -n 2 --dist loadfile "$@"
fi
