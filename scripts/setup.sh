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
# (a replay compares at stated tolerances, workbench/fppath.py records the path); pyproject.toml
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
# the conveying kernel is compiled by numba on its first call and cached beside it: compile it
# once here, so that the processes started later (workers, CLI runs, tests) only load it
if ! ls workbench/solver/analysis/__pycache__/conveying_kernel.*.nbi >/dev/null 2>&1; then
  echo "setup: compiling the conveying kernel once (numba; cached in its __pycache__) ..."
  .venv/bin/python -c "import numpy as np; from workbench.solver.analysis.conveying import \
part_motion; t = np.linspace(0.0, 0.1, 1001); \
part_motion(t, 9.81 + 30 * np.sin(220 * t), 10 * np.cos(220 * t), mu_s=0.3, mu_k=0.3)"
fi
# the modal inversion's and the lifted scan's kernels (explicit signatures: compiled, or
# loaded, at import)
for kernel in modal_kernel scan_kernel; do
  if ! ls workbench/solver/inverse/__pycache__/$kernel.*.nbi >/dev/null 2>&1; then
    echo "setup: compiling workbench.solver.inverse.$kernel once (numba; cached in its __pycache__) ..."
    .venv/bin/python -c "import workbench.solver.inverse.$kernel"
  fi
done
