"""Each run kind's summary: the run's JSON document and its arrays, ready for a session."""

from __future__ import annotations

import numpy as np

from ..reports import conveying_rows, dsm_report, solve_report
from .series import _grid_keys, _stored_series, attach_conveying, conveying_arrays, decimate


def summarize_solve(design, res) -> dict:
    """The record of a :class:`SolveResult`: its document and its series (decimated)."""
    res = attach_conveying(res)
    arrays = _stored_series("", res)
    return {
        "status": "ok" if res.success else "failed",
        "message": res.message,
        "timings": dict(res.timings),
        "summary": solve_report(res),
        "arrays": {**decimate(arrays, _grid_keys(arrays, [""])), **conveying_arrays("", res)},
    }


def summarize_dsm(design, d) -> dict:
    """The record of a :class:`DSMResult`."""
    return {
        "status": "ok" if d.converged else "failed",
        "message": d.message,
        "timings": {"dsm_s": d.seconds},
        "summary": dsm_report(design, d),
        "arrays": {"p": d.p, "z_f": d.z_f},
    }


def summarize_study(design, st) -> dict:
    """The record of a :class:`StudyResult`: Table 1 and 2, both designs' documents and
    series, and the yardsticks' forces on the same (decimated) time grid."""
    orig, mod = attach_conveying(st.original), attach_conveying(st.modified)
    others = {m: tuple(attach_conveying(r) for r in pair) for m, pair in (st.others or {}).items()}
    every = (orig, mod, *[r for pair in others.values() for r in pair])
    summary = dsm_report(design, st.dsm)
    summary["original"] = solve_report(orig)
    summary["modified"] = solve_report(mod)
    summary["table2"] = list(st.table2) + (conveying_rows(orig, mod) if st.table2 else [])
    summary["distance_to_limit"] = st.distance
    summary["selection"] = st.selection
    for m, (o, mo) in others.items():
        summary[f"{m}_original"] = solve_report(o)
        summary[f"{m}_modified"] = solve_report(mo)
        if m in (st.tables or {}):
            summary[f"{m}_table2"] = list(st.tables[m]) + conveying_rows(o, mo)
    arrays = {
        "p": st.dsm.p,
        "z_f": st.dsm.z_f,
        **_stored_series("original_", orig),
        **_stored_series("modified_", mod),
    }
    yard = []
    for m, pair in others.items():  # the yardsticks' forces (same time grid), for the figures
        for which, res in zip(("original", "modified"), pair, strict=True):
            if res.success and res.inversion is not None:
                arrays[f"{m}_{which}_f"] = res.inversion.f.astype(np.float32)
                yard.append(f"{m}_{which}_f")
    # one grid for both designs and the yardsticks: the figures draw them on the same axes
    arrays = decimate(arrays, _grid_keys(arrays, ("original_", "modified_"), yard))
    arrays.update({**conveying_arrays("original_", orig), **conveying_arrays("modified_", mod)})
    timings = {"study_s": st.seconds, "dsm_s": st.dsm.seconds}
    conv = [r.conveying.seconds for r in every if getattr(r, "conveying", None) is not None]
    if conv:
        timings["conveying_s"] = float(sum(conv))
    return {
        "status": "ok" if st.success else "failed",
        "message": f"original: {orig.message} | modified: {mod.message}",
        "timings": timings,
        "summary": summary,
        "arrays": arrays,
    }


def summarize_tradeoff(design, result) -> dict:
    """The record of a floor trade-off (``study.floor_tradeoff``): ``result`` (rows, seconds)."""
    rows, seconds = result
    bad = [r for r in rows if not r["success"]]
    message = (
        f"{len(rows)} bounds on the NMP floor"
        if not bad
        else f"{len(bad)} of {len(rows)} bounds failed: "
        + "; ".join(str(r.get("message", "")) for r in bad)
    )
    return {
        "status": "ok" if not bad else "failed",
        "message": message,
        "timings": {"tradeoff_s": seconds},
        "summary": {"name": design.name, "tradeoff": rows},
        "arrays": {},
    }


ROBUSTNESS_TIMINGS = ("seconds", "sample_seconds", "workers", "batches")


def failed_runs(doc) -> str:
    """``"398 of 400 sample runs failed (200 samples x 2 designs)"``: a failure is one design
    on one sample, so the count is set against the runs, not the samples."""
    designs = [w for w in ("original", "modified") if isinstance(doc.get(w), dict)]
    runs = doc["samples"] * max(len(designs), 1)
    return (
        f"{len(doc['failed'])} of {runs} sample runs failed ({doc['samples']} samples x "
        f"{len(designs)} design{'s' if len(designs) != 1 else ''})"
    )


def summarize_robustness(design, result) -> dict:
    """The record of a robustness run (``distributed.robustness``): ``result`` (document,
    records).  The summary is the document without its timings; the arrays per design the
    figures of every sample (NaN where it failed) beside the sampled relative deviations.
    The columns follow the summary: ``deviations`` the order of ``summary["tolerances"]``,
    ``<design>_figures`` that of ``summary[<design>]["nominal"]``.  Failed samples are data
    (listed in the summary): the run is ok."""
    doc, records = result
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
    return {
        "status": "ok",
        "message": f"{doc['samples']} samples" + (f", {failed_runs(doc)}" if doc["failed"] else ""),
        "timings": {
            "robustness_s": doc["seconds"],
            "samples_s": doc["sample_seconds"],
            "workers": doc["workers"],
        },
        "summary": {k: v for k, v in doc.items() if k not in ROBUSTNESS_TIMINGS},
        "arrays": arrays,
    }


def summarize_sweep(design, doc) -> dict:
    """The record of a sweep (``distributed.sweep``): the points without their timings, and
    the grid's values (columns in the order of ``summary["vary"]``) as arrays."""
    summary = {k: v for k, v in doc.items() if k not in ("seconds", "point_seconds", "workers")}
    summary["points"] = [{k: v for k, v in p.items() if k != "seconds"} for p in doc["points"]]
    names = [v["name"] for v in doc["vary"]]
    bad = [p for p in doc["points"] if not p["success"]]
    return {
        "status": "ok" if len(bad) < len(doc["points"]) else "failed",
        "message": f"{len(doc['points'])} points" + (f", {len(bad)} failed" if bad else ""),
        "timings": {
            "sweep_s": doc["seconds"],
            "points_s": doc["point_seconds"],
            "workers": doc["workers"],
        },
        "summary": summary,
        "arrays": {
            "values": np.array([[p["values"][n] for n in names] for p in doc["points"]], float),
            "success": np.array([p["success"] for p in doc["points"]], bool),
        },
    }
