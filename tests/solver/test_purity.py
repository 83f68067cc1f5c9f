"""The solver package is pure numerics: numpy and scipy only (shared/DESIGN.md, lesson 1)."""

import subprocess
import sys


def test_solver_imports_no_ui_or_io_modules():
    code = (
        "import sys, workbench.solver, workbench.solver.pipeline.solving\n"
        "bad = [m for m in sys.modules"
        " if m.split('.')[0] in ('panel', 'bokeh', 'param', 'viser', 'rerun')"
        " or m in ('workbench.cli', 'workbench.modelfile')]\n"
        "print(','.join(bad))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == ""


def test_solver_has_no_process_or_blas_policy():
    """Process and BLAS policy live outside the solver (``workbench.forking``, ``runs``): no
    module of workbench/solver imports threadpoolctl, multiprocessing or forks, and importing
    the solver loads neither."""
    import ast
    from pathlib import Path

    import workbench.solver

    root = Path(workbench.solver.__file__).parent
    found = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""] if node.level == 0 else []
                names += [a.name for a in node.names if node.module == "os"]
            elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                if node.value.id == "os" and node.attr in ("fork", "forkpty", "register_at_fork"):
                    names = [f"os.{node.attr}"]
            for n in names:
                top = n.split(".")[0]
                if top in ("threadpoolctl", "multiprocessing", "concurrent") or n in (
                    "fork",
                    "forkpty",
                    "os.fork",
                    "os.forkpty",
                    "os.register_at_fork",
                ):
                    found.append(f"{path.relative_to(root)}: {n}")
    assert found == []
    code = (
        "import sys, workbench.solver.pipeline.solving, workbench.solver.dsm.study\n"
        "print(','.join(m for m in ('threadpoolctl', 'multiprocessing') if m in sys.modules))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == ""
