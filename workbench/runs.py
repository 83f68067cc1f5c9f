"""One entry point for every kind of run, as the CLI, sessions and (later) the worker need it.

``execute(design, kind, settings)`` runs ``solve``, ``dsm`` or ``study`` and returns
``(status, message, timings, summary, arrays)``: the summary is the run's JSON document
(``reports``), the arrays its time series and design changes, ready for a session.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from .reports import conveying_rows, dsm_report, solve_report

__all__ = [
    "execute",
    "series_arrays",
    "SERIES_KEYS",
    "summarize_solve",
    "summarize_dsm",
    "summarize_study",
    "summarize_tradeoff",
    "summarize_robustness_run",
    "summarize_sweep_run",
    "RUN_SETTINGS",
    "DEFAULT_RATIOS",
]

RUN_SETTINGS = {
    "solve": ("integrator", "method"),
    "dsm": ("max_floor_ratio",),
    "study": ("methods", "max_floor_ratio"),
    "tradeoff": ("ratios",),
}
RUN_SETTINGS["robustness"] = (
    "samples",
    "tolerances",
    "seed",
    "distribution",
    "designs",
    "integrator",
    "resolve",
)
RUN_SETTINGS["sweep"] = ("vary", "run", "method")
DEFAULT_RATIOS = (
    None,
    4.0,
    3.0,
    2.0,
    1.5,
)  # bounds on the modified design's NMP floor (x the original's)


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


def attach_conveying(res):
    """Compute the run's conveying figures once (``solver.conveying``) and keep them on the
    result (``res.conveying``); the reports and the dashboard only read them."""
    if res is not None and getattr(res, "conveying", None) is None and res.success:
        from .solver.conveying import conveying_of_run

        res.conveying = conveying_of_run(res)
        if res.conveying is not None:
            res.timings["conveying_s"] = res.conveying.seconds
    return res


def conveying_arrays(prefix: str, res, step: float = 1e-4) -> dict:
    """The parts' motion relative to the tray (``res.conveying``), every ``step`` [s] or so,
    for the 3D view and the rerun recording: ``conveying_t`` [s], ``conveying_u`` (travel along
    the conveying direction) and ``conveying_w`` (height above the surface) [m], one column per
    node of ``conveying_nodes``, and ``conveying_direction`` (+1/-1 along x_t)."""
    c = getattr(res, "conveying", None)
    if c is None or not c.parts:
        return {}
    t = c.parts[0].t
    stride = max(1, int(round(step / max(t[1] - t[0], 1e-300)))) if t.size > 1 else 1
    sl = slice(None, None, stride)
    return {
        f"{prefix}conveying_t": t[sl],
        f"{prefix}conveying_u": np.stack([p.u[sl] for p in c.parts], 1).astype(np.float32),
        f"{prefix}conveying_w": np.stack([p.w[sl] for p in c.parts], 1).astype(np.float32),
        f"{prefix}conveying_nodes": np.array([n.node for n in c.nodes]),
        f"{prefix}conveying_direction": np.array([c.direction]),
    }


def summarize_solve(res):
    """The session record of a :class:`SolveResult`."""
    attach_conveying(res)
    return (
        ("ok" if res.success else "failed"),
        res.message,
        dict(res.timings),
        solve_report(res),
        {**_series("", res), **conveying_arrays("", res)},
    )


def summarize_dsm(design, d):
    """The session record of a :class:`DSMResult`."""
    return (
        ("ok" if d.converged else "failed"),
        d.message,
        {"dsm_s": d.seconds},
        dsm_report(design, d),
        {"p": d.p, "z_f": d.z_f},
    )


def summarize_study(design, st):
    """The session record of a :class:`StudyResult`."""
    for res in (
        st.original,
        st.modified,
        *[r for pair in (st.others or {}).values() for r in pair],
    ):
        attach_conveying(res)
    summary = dsm_report(design, st.dsm)
    summary["original"] = solve_report(st.original)
    summary["modified"] = solve_report(st.modified)
    summary["table2"] = list(st.table2) + (
        conveying_rows(st.original, st.modified) if st.table2 else []
    )
    summary["distance_to_limit"] = st.distance
    summary["selection"] = st.selection
    for m, (o, mo) in (st.others or {}).items():
        summary[f"{m}_original"] = solve_report(o)
        summary[f"{m}_modified"] = solve_report(mo)
        if m in (st.tables or {}):
            summary[f"{m}_table2"] = list(st.tables[m]) + conveying_rows(o, mo)
    arrays = {
        "p": st.dsm.p,
        "z_f": st.dsm.z_f,
        **_series("original_", st.original),
        **_series("modified_", st.modified),
    }
    arrays.update(
        {**conveying_arrays("original_", st.original), **conveying_arrays("modified_", st.modified)}
    )
    for m, pair in (
        st.others or {}
    ).items():  # the yardsticks' forces (on the same time grid), for the figures
        for which, res in zip(("original", "modified"), pair, strict=True):
            if res.success and res.inversion is not None:
                arrays[f"{m}_{which}_f"] = res.inversion.f.astype(np.float32)
    message = "original: " + st.original.message + " | modified: " + st.modified.message
    timings = {"study_s": st.seconds, "dsm_s": st.dsm.seconds}
    conv = [
        r.conveying.seconds
        for r in (
            st.original,
            st.modified,
            *[r for pair in (st.others or {}).values() for r in pair],
        )
        if getattr(r, "conveying", None) is not None
    ]
    if conv:
        timings["conveying_s"] = float(sum(conv))
    return ("ok" if st.success else "failed"), message, timings, summary, arrays


def summarize_tradeoff(design, rows, seconds: float):
    """The session record of a floor trade-off (``study.floor_tradeoff``)."""
    bad = [r for r in rows if not r["success"]]
    message = (
        f"{len(rows)} bounds on the NMP floor"
        if not bad
        else f"{len(bad)} of {len(rows)} bounds failed: "
        + "; ".join(str(r.get("message", "")) for r in bad)
    )
    return (
        ("ok" if not bad else "failed"),
        message,
        {"tradeoff_s": seconds},
        {"name": design.name, "tradeoff": rows},
        {},
    )


ROBUSTNESS_TIMINGS = ("seconds", "sample_seconds", "workers", "batches")


def summarize_robustness_run(doc: dict, records: list):
    """The session record of a robustness run (``distributed.robustness``): the document
    without its timings, and per design the figures of every sample (NaN where it failed)
    beside the sampled relative deviations, for the distributions.  The columns follow the
    summary: ``deviations`` the order of ``summary["tolerances"]``, ``<design>_figures``
    that of ``summary[<design>]["nominal"]``."""
    summary = {k: v for k, v in doc.items() if k not in ROBUSTNESS_TIMINGS}
    timings = {
        "robustness_s": doc["seconds"],
        "samples_s": doc["sample_seconds"],
        "workers": doc["workers"],
    }
    names = list(doc["tolerances"])
    arrays = {
        "sample": np.array([r["sample"] for r in records]),
        "deviations": np.array(
            [[r["deviations"][n] for n in names] for r in records], float
        ).reshape(len(records), len(names)),
    }
    for which in ("original", "modified"):
        if which not in doc:
            continue
        keys = list(doc[which]["nominal"])
        arrays[f"{which}_figures"] = np.array(
            [
                [
                    r["designs"][which]["figures"][k] if r["designs"][which]["ok"] else np.nan
                    for k in keys
                ]
                for r in records
            ],
            float,
        ).reshape(len(records), len(keys))
    n_failed = len(doc["failed"])
    message = f"{doc['samples']} samples" + (
        f", {n_failed} failed sample run(s)" if n_failed else ""
    )
    return (
        "ok",
        message,
        timings,
        summary,
        arrays,
    )  # failed samples are data (listed in the summary)


def summarize_sweep_run(doc: dict):
    """The session record of a sweep (``distributed.sweep``): the points without their
    timings, and the grid's values (columns in the order of ``summary["vary"]``) as arrays."""
    summary = {k: v for k, v in doc.items() if k not in ("seconds", "point_seconds", "workers")}
    summary["points"] = [{k: v for k, v in p.items() if k != "seconds"} for p in doc["points"]]
    names = [v["name"] for v in doc["vary"]]
    arrays = {
        "values": np.array([[p["values"][n] for n in names] for p in doc["points"]], float),
        "success": np.array([p["success"] for p in doc["points"]], bool),
    }
    bad = [p for p in doc["points"] if not p["success"]]
    message = f"{len(doc['points'])} points" + (f", {len(bad)} failed" if bad else "")
    timings = {
        "sweep_s": doc["seconds"],
        "points_s": doc["point_seconds"],
        "workers": doc["workers"],
    }
    return ("ok" if len(bad) < len(doc["points"]) else "failed"), message, timings, summary, arrays


def _execute_distributed(design, kind: str, settings: dict, callback=None):
    """A robustness or sweep run, serially in this process (the same batch functions as on a cluster)."""
    from .distributed import nominal_drives, robustness, sweep
    from .solver.design import DesignError

    need = "vary" if kind == "sweep" else "tolerances"
    if need not in settings:
        raise DesignError(
            f"settings.{need}",
            f"a {kind} run needs it (a run recorded without its settings cannot be recomputed)",
        )
    if kind == "sweep":
        vary = [(str(n), float(lo), float(hi), int(k)) for n, lo, hi, k in settings["vary"]]
        n = 1
        for v in vary:
            n *= v[3]
        progress = (
            None
            if callback is None
            else (lambda done, failed: callback(done, done / n, float(failed), None))
        )
        return summarize_sweep_run(
            sweep(
                design,
                vary,
                run=settings.get("run", "solve"),
                method=settings.get("method", "causal"),
                progress=progress,
            )
        )
    t0 = time.perf_counter()
    if settings.get("integrator"):
        design = design.with_changes(
            simulation=replace(design.simulation, integrator=settings["integrator"])
        )
    drives = nominal_drives(design, tuple(settings.get("designs", ("original", "modified"))))
    n = int(settings.get("samples", 100))
    progress = (
        None
        if callback is None
        else (lambda done, failed: callback(done, done / n, float(failed), None))
    )
    doc, records = robustness(
        drives,
        settings["tolerances"],
        samples=n,
        seed=int(settings.get("seed", 0)),
        distribution=settings.get("distribution", "normal"),
        resolve=bool(settings.get("resolve", False)),
        progress=progress,
    )
    doc["name"] = design.name
    doc["seconds"] = time.perf_counter() - t0
    return summarize_robustness_run(doc, records)


def execute(
    design, kind: str, settings: dict | None = None, callback=None, *, cache=None, progress=None
):
    """Run ``kind`` on ``design`` with ``settings``; never raises for a design that is valid.

    Single-threaded BLAS throughout: the matrices are small, and the same floating-point
    path wherever a run is made (CLI, worker, replay) keeps recomputations identical.
    For a solve, ``cache`` (a ``solver.redefinition.RedefinitionCache``, kept by a caller
    that runs many jobs) reuses and warm-starts redefinitions and ``progress(event)``
    receives the redefinition's progress events (``event["fraction"]``, ``event["text"]``).
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return _execute(design, kind, settings, callback, cache=cache, progress=progress)


def _execute(
    design, kind: str, settings: dict | None = None, callback=None, *, cache=None, progress=None
):
    settings = dict(settings or {})
    if kind not in RUN_SETTINGS:
        raise ValueError(f"run kind {kind!r}: one of {', '.join(RUN_SETTINGS)}")
    unknown = set(settings) - set(RUN_SETTINGS[kind])
    if unknown:
        raise ValueError(f"{kind} settings: unknown {', '.join(sorted(unknown))}")
    if kind in ("robustness", "sweep"):
        return _execute_distributed(design, kind, settings, callback)
    if kind == "solve":
        from .solver.pipeline import solve

        if settings.get("integrator"):
            design = design.with_changes(
                simulation=replace(design.simulation, integrator=settings["integrator"])
            )
        # a lone solve may have the second core to itself: its redefinition's starts then run two at a time
        return summarize_solve(
            solve(
                design,
                method=settings.get("method", "causal"),
                cache=cache,
                progress=progress,
                parallel="auto",
            )
        )
    if kind == "tradeoff":
        from .solver.study import floor_tradeoff

        ratios = [None if r is None else float(r) for r in settings.get("ratios", DEFAULT_RATIOS)]
        t0 = time.perf_counter()

        def step(i, r, st):
            if callback is not None:
                callback(i, (i + 1) / len(ratios), st.dsm.cost_final, st.dsm.p)

        rows = floor_tradeoff(design, ratios, callback=step, cache=cache)
        return summarize_tradeoff(design, rows, time.perf_counter() - t0)
    if settings.get("max_floor_ratio") is not None:
        design = design.with_floor_ratio(settings["max_floor_ratio"])
    if kind == "dsm":
        from .solver.dsm import structural_modification

        return summarize_dsm(design, structural_modification(design, callback=callback))
    from .solver.study import run_study

    return summarize_study(
        design,
        run_study(
            design,
            callback=callback,
            methods=tuple(settings.get("methods", ("causal",))),
            cache=cache,
        ),
    )
