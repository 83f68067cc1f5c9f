"""Replaying a session: each run's record, and the differences of a fresh computation."""

from __future__ import annotations

from .comparing import RTOL, SPAN_TOL, _spans, compare_arrays, compare_summaries
from .objects import Session
from .paths import _fp_path


def replay(session: Session, recompute: bool = False, rtol: float = RTOL, span_tol=SPAN_TOL):
    """Each run's saved record, and with ``recompute`` the differences of a fresh computation
    (``runs.execute`` with the run's own design and settings) beyond the tolerances
    (:data:`TOLERANCES`):

    * figures (costs, every homotopy step's cost, metrics, Table 2, poles) within ``rtol``
      (1e-6) relative, 1e-12 absolute;
    * DSM parameters (Table 1's modified values and changes, the homotopy steps' ``p``, the
      ``p`` array) within ``span_tol`` (5e-3) x each design variable's bound span
      (upper - lower): the objective is nearly flat along some directions, and the
      parameters move along them with another CPU's rounding while the costs agree;
    * arrays as a run stores them (the series decimated the same way, ``runs.decimate``)
      within ``rtol`` of their peak, compared on the saved and the recomputed series' common
      samples (a peak kept one sample apart adds a sample to one grid, not a difference).

    ``entry["fp_path"]`` is this process's floating-point path (``fppath.describe``), to set
    beside the run's own (``run.fp_path``, empty for a run saved before it was recorded).

    Measured: the v1-dsm fixture (made on another CPU) recomputed here with three OpenBLAS
    kernels (``OPENBLAS_CORETYPE=Haswell``, ``Sandybridge``, ``Prescott``) keeps every
    homotopy step's cost within 1.3e-14 and moves the actuator masses by up to 1.3e-3 of their
    span.  A solve's output redefinition is a non-convex search: on another CPU (or kernel)
    it can settle on another fictitious output, and then every figure downstream differs
    (the paper's study: Table 2's max e_eta of the modified design 2.8e-5 m on one kernel,
    5.9e-5 m on another); such differences are reported, not hidden.  So is the DSM's force
    measure at the homotopy's own optimum (``dsm.comparison.forces.before``), a figure
    evaluated on the flat valley (3e-4 relative), while the reduced one (``after``) agrees."""
    from ..runs import execute
    from ..solver.inverse.redefinition import RedefinitionCache

    # recomputed here, never read from a redefinition store (WORKBENCH_CACHE_DIR): every search
    # cold, a design met twice in the session searched once
    cache = RedefinitionCache()
    results = []
    designs: dict = {}  # model text -> design: each run recomputed with its own design
    here = _fp_path() if recompute else ""
    for run in session.runs:
        entry = {"run": run, "differences": None, "fp_path": here}
        if recompute:
            text = run.model_text or session.model_text
            if text not in designs:
                designs[text] = run.design() if run.model_text else session.design()
            design = designs[text]
            spans = _spans(design)
            order = [v.name for v in design.dsm.variables] if design.dsm else []
            rec = execute(design, run.kind, run.settings, cache=cache)
            diffs = compare_summaries(
                run.summary, rec.summary, rtol=rtol, spans=spans, span_tol=span_tol
            )
            diffs += compare_arrays(run.arrays, rec.arrays, rtol, order, spans, span_tol)
            if rec.status != run.status:
                diffs.insert(
                    0, f"status: saved {run.status}, recomputed {rec.status} ({rec.message})"
                )
            entry["differences"] = diffs
        results.append(entry)
    return results
