#!/usr/bin/env bash
# Create .venv (once) and install the workbench with its test extras into it.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating the virtual environment .venv with $("$PY" --version) ..."
  "$PY" -m venv .venv
fi
# scripts/constraints.txt: the exact versions the suite and the shipped session were made with
# (the redefinition's search is sensitive to the last bit, workbench/fppath.py); pyproject.toml
# keeps the tested ranges for anyone installing the package elsewhere
stamp=.venv/.installed-$(cat pyproject.toml scripts/constraints.txt | sha1sum | cut -c1-12)
if [ ! -f "$stamp" ]; then
  echo "setup: installing the workbench and its dependencies into .venv (the first time takes a few minutes) ..."
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -c scripts/constraints.txt -e '.[test]'
  rm -f .venv/.installed-*
  touch "$stamp"
  echo "setup: done"
fi
