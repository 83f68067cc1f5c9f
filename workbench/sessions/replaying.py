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

    Every figure is a continuous function of the design (the output redefinition is a closed
    form), so other CPUs and BLAS kernels move it by round-off, compared at the stated
    tolerances (``sessions.TOLERANCES``); the DSM's figures on its flat valley (the actuator
    masses, ``dsm.comparison.forces.before``) are compared at the valley's own span."""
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
