#!/usr/bin/env bash
# The README's test command: set up (venv, package, Debian's chromium for the browser
# tests when we may install it), then run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then
    echo "installing Debian's chromium for the browser tests ..."
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  else
    echo "note: no chromium and not root: the browser tests will be skipped" >&2
  fi
fi
echo "checking the code style (ruff check and ruff format --check, line length 100) ..."
.venv/bin/ruff check --quiet .
.venv/bin/ruff format --check --quiet .
# the suite starts some 140 Python processes (CLI runs, servers, workers, Dask): let them keep
# the workbench's and the tests' compiled bytecode (in the __pycache__/ folders git ignores)
# rather than each compiling the sources again, whatever PYTHONDONTWRITEBYTECODE says outside
unset PYTHONDONTWRITEBYTECODE
# two processes (one per core; tests of one file stay together, so their fixtures are built once)
echo "running the test suite on $(nproc) core(s) ..."
exec .venv/bin/python -m pytest -n auto --dist loadfile "$@"
