"""A cold solve followed through the code (``benchmarks/trace_solve.py``): every module is
entered at most twice, but the three whose work the chain asks for at distinct stages."""

import importlib.util
from pathlib import Path

from workbench.solver.pipeline.solving import solve

# entered more than twice, and at most: the frequency-domain steady state at four stages (the
# redefinition's prediction, the steady check over the yardsticks' harmonics, the kept
# redefinition's figures, the drive's exact motion); the zeros at three (the exact output's,
# the assigned w before the kernel is built, the assigned pairs after it); the reference built,
# sampled once for the chain and sampled on the floor's quadrature grid
BUSY = {
    "solver/inverse/frequency": 4,
    "solver/inverse/redefinition/zeros": 3,
    "solver/model/reference": 3,
}


def _trace_solve():
    path = Path(__file__).resolve().parents[3] / "benchmarks" / "trace_solve.py"
    spec = importlib.util.spec_from_file_location("trace_solve", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_cold_solve_enters_each_module_at_most_twice_but_three_named(paper_design):
    ts = _trace_solve()
    ts._import_all()
    res, view = ts.trace(solve, paper_design)
    f = ts.summary(view)
    assert res.success and res.redefinition.drive == "motion"
    entries = f["entries"]
    assert entries["solver/pipeline/solving"] == 1 and f["modules"] >= 20
    # every entry but the solve's own first is a stop from another module
    assert f["stops"] == sum(entries.values()) - 1
    over = {m: n for m, n in entries.items() if n > 2}
    assert set(over) <= set(BUSY) and all(n <= BUSY[m] for m, n in over.items()), over
