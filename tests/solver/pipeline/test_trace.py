"""A cold solve followed through the code (``benchmarks/trace_solve.py``): every module is
entered at most twice."""

import importlib.util
from pathlib import Path

from workbench.solver.pipeline.solving import solve


def _trace_solve():
    path = Path(__file__).resolve().parents[3] / "benchmarks" / "trace_solve.py"
    spec = importlib.util.spec_from_file_location("trace_solve", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_cold_solve_enters_each_module_at_most_twice(paper_design):
    ts = _trace_solve()
    ts._import_all()
    res, view = ts.trace(solve, paper_design)
    f = ts.summary(view)
    assert res.success and res.redefinition.drive == "motion"
    entries = f["entries"]
    assert entries["solver/pipeline/solving"] == 1 and f["modules"] >= 20
    # every entry but the solve's own first is a stop from another module
    assert f["stops"] == sum(entries.values()) - 1
    assert f["max_entries"] <= 2 and not f["over_two"], {m: entries[m] for m in f["over_two"]}
    # the steady state asked by the redefinition (its prediction, the steady check's harmonics,
    # the figures' motion) and by the drive; the reference built, then sampled once
    assert 1 <= entries["solver/inverse/frequency"] <= 2
    assert entries["solver/model/reference"] == 2
