"""One entry point for every kind of run, as the CLI, sessions and (later) the worker need it.

``execute(design, kind, settings)`` runs ``solve``, ``dsm`` or ``study`` and returns
``(status, message, timings, summary, arrays)``: the summary is the run's JSON document
(``reports``), the arrays its time series and design changes, ready for a session.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from .reports import dsm_report, solve_report

__all__ = ["execute", "series_arrays", "SERIES_KEYS", "summarize_solve", "summarize_dsm", "summarize_study", "summarize_tradeoff", "RUN_SETTINGS", "DEFAULT_RATIOS"]

RUN_SETTINGS = {"solve": ("integrator", "method"), "dsm": ("max_floor_ratio",), "study": ("methods", "max_floor_ratio"),
                "tradeoff": ("ratios",)}
DEFAULT_RATIOS = (None, 4.0, 3.0, 2.0, 1.5)  # bounds on the modified design's NMP floor (x the original's)


SERIES_KEYS = ("t", "f", "z", "errors", "error_labels", "e_eta", "e_yni", "e_phi", "e_yt")
"""One schema for a run's time series, wherever it is stored (runs, sessions, ``solve --series``):
``t`` [s]; ``f`` [len(t) x N_A] forces [N]; ``z`` [len(t) x N] the simulated motion (m, rad);
``errors`` [len(t) x len(error_labels)] e_i = desired - achieved (m; deg for rotations) and
the Fig. 10 histories ``e_eta``, ``e_yni``, ``e_yt`` [m], ``e_phi`` [deg], all as computed by
``solver.metrics.tracking_metrics`` for Table 2 (never recomputed by a view)."""


def series_arrays(res, prefix: str = "", dtype=np.float32) -> dict:
    """A run's series in the one schema of ``SERIES_KEYS`` (``prefix`` + key); {} without a simulation."""
    if res.simulation is None:
        return {}
    out = {
        f"{prefix}t": np.asarray(res.simulation.t, float),
        f"{prefix}f": res.inversion.f.astype(dtype),
        f"{prefix}z": res.simulation.z.astype(dtype),
    }
    m = res.metrics
    if m is not None:
        out[f"{prefix}errors"] = np.asarray(m.error_series).astype(dtype)
        out[f"{prefix}error_labels"] = np.array(m.labels)
        for k, v in m.histories.items():
            out[f"{prefix}{k}"] = np.asarray(v).astype(dtype)
    return out


def _series(prefix: str, res) -> dict:
    out = series_arrays(res, prefix)
    if out and res.redefinition is not None:
        out[f"{prefix}S_tilde"] = res.redefinition.S_tilde
    return out


def summarize_solve(res):
    """The session record of a :class:`SolveResult`."""
    return ("ok" if res.success else "failed"), res.message, dict(res.timings), solve_report(res), _series("", res)


def summarize_dsm(design, d):
    """The session record of a :class:`DSMResult`."""
    return ("ok" if d.converged else "failed"), d.message, {"dsm_s": d.seconds}, dsm_report(design, d), {"p": d.p, "z_f": d.z_f}


def summarize_study(design, st):
    """The session record of a :class:`StudyResult`."""
    summary = dsm_report(design, st.dsm)
    summary["original"] = solve_report(st.original)
    summary["modified"] = solve_report(st.modified)
    summary["table2"] = st.table2
    summary["distance_to_limit"] = st.distance
    for m, (o, mo) in (st.others or {}).items():
        summary[f"{m}_original"] = solve_report(o)
        summary[f"{m}_modified"] = solve_report(mo)
        if m in (st.tables or {}):
            summary[f"{m}_table2"] = st.tables[m]
    arrays = {"p": st.dsm.p, "z_f": st.dsm.z_f, **_series("original_", st.original), **_series("modified_", st.modified)}
    for m, pair in (st.others or {}).items():  # the yardsticks' forces (on the same time grid), for the figures
        for which, res in zip(("original", "modified"), pair, strict=True):
            if res.success and res.inversion is not None:
                arrays[f"{m}_{which}_f"] = res.inversion.f.astype(np.float32)
    message = "original: " + st.original.message + " | modified: " + st.modified.message
    timings = {"study_s": st.seconds, "dsm_s": st.dsm.seconds}
    return ("ok" if st.success else "failed"), message, timings, summary, arrays


def summarize_tradeoff(design, rows, seconds: float):
    """The session record of a floor trade-off (``study.floor_tradeoff``)."""
    bad = [r for r in rows if not r["success"]]
    message = (f"{len(rows)} bounds on the NMP floor" if not bad
               else f"{len(bad)} of {len(rows)} bounds failed: " + "; ".join(str(r.get("message", "")) for r in bad))
    return ("ok" if not bad else "failed"), message, {"tradeoff_s": seconds}, {"name": design.name, "tradeoff": rows}, {}


def execute(design, kind: str, settings: dict | None = None, callback=None):
    """Run ``kind`` on ``design`` with ``settings``; never raises for a design that is valid.

    Single-threaded BLAS throughout: the matrices are small, and the same floating-point
    path wherever a run is made (CLI, worker, replay) keeps recomputations identical.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return _execute(design, kind, settings, callback)


def _execute(design, kind: str, settings: dict | None = None, callback=None):
    settings = dict(settings or {})
    if kind not in RUN_SETTINGS:
        raise ValueError(f"run kind {kind!r}: one of {', '.join(RUN_SETTINGS)}")
    unknown = set(settings) - set(RUN_SETTINGS[kind])
    if unknown:
        raise ValueError(f"{kind} settings: unknown {', '.join(sorted(unknown))}")
    if kind == "solve":
        from .solver.pipeline import solve

        if settings.get("integrator"):
            design = design.with_changes(simulation=replace(design.simulation, integrator=settings["integrator"]))
        return summarize_solve(solve(design, method=settings.get("method", "causal")))
    if kind == "tradeoff":
        from .solver.study import floor_tradeoff

        ratios = [None if r is None else float(r) for r in settings.get("ratios", DEFAULT_RATIOS)]
        t0 = time.perf_counter()

        def step(i, r, st):
            if callback is not None:
                callback(i, (i + 1) / len(ratios), st.dsm.cost_final, st.dsm.p)

        rows = floor_tradeoff(design, ratios, callback=step)
        return summarize_tradeoff(design, rows, time.perf_counter() - t0)
    if settings.get("max_floor_ratio") is not None:
        design = design.with_floor_ratio(settings["max_floor_ratio"])
    if kind == "dsm":
        from .solver.dsm import structural_modification

        return summarize_dsm(design, structural_modification(design, callback=callback))
    from .solver.study import run_study

    return summarize_study(design, run_study(design, callback=callback, methods=tuple(settings.get("methods", ("causal",)))))
