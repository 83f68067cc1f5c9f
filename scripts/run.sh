#!/usr/bin/env bash
# The README's first command: set up, then start the workbench on the paper's feeder.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
if [ $# -eq 0 ]; then
  set -- solve models/paper-feeder.toml
fi
exec .venv/bin/workbench "$@"
