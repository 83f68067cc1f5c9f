#!/usr/bin/env bash
# The README's first command: set up, then start the dashboard on http://127.0.0.1:5006
# with the paper's feeder loaded.  Other CLI commands can follow: scripts/run.sh solve MODEL
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
if [ $# -eq 0 ]; then
  set -- serve
fi
exec .venv/bin/workbench "$@"
