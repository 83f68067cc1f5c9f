"""The solver package is pure numerics: numpy and scipy only (shared/DESIGN.md, lesson 1)."""

import subprocess
import sys


def test_solver_imports_no_ui_or_io_modules():
    code = (
        "import sys, workbench.solver, workbench.solver.pipeline\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('panel', 'bokeh', 'param', 'viser', "
        "'rerun')"
        " or m in ('workbench.cli', 'workbench.modelfile')]\n"
        "print(','.join(bad))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == ""
