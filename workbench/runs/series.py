"""The stored series schema: a run's time series, decimated for sessions, and its parts."""

from __future__ import annotations

from dataclasses import FrozenInstanceError, replace

import numpy as np

SERIES_KEYS = (
    "t",
    "f",
    "z",
    "errors",
    "error_labels",
    "e_eta",
    "e_yni",
    "e_phi",
    "e_yt",
    "period_t",
    "period_f",
)
"""One schema for a run's time series, wherever it is stored (runs, sessions, ``solve --series``):
``t`` [s]; ``f`` [len(t) x N_A] forces [N]; ``z`` [len(t) x N] the simulated motion (m, rad);
``errors`` [len(t) x len(error_labels)] e_i = desired - achieved (m; deg for rotations) and
the Fig. 10 histories ``e_eta``, ``e_yni``, ``e_yt`` [m], ``e_phi`` [deg], all as computed by
``solver.pipeline.metrics.tracking_metrics`` for Table 2 (never recomputed by a view); ``period_t``,
``period_f``: the last full period of the forces at the run's own step, whatever the
resolution of ``t`` (the steady drive that ``export-forces`` writes)."""

SERIES_POINTS = 2500
"""At most this many samples per stored series (:func:`decimate`), besides each column's peak."""


def _stride(n: int, points: int) -> int:
    """The smallest of 1, 2, 5, 10, 20, 50, ... that keeps ``n`` samples within ``points``."""
    need = max(1, -(-(n - 1) // max(points - 1, 1)))
    s = 1
    while s < need:
        s = s * 5 // 2 if str(s)[0] == "2" else s * 2
    return s


def decimate(arrays: dict, keys, points: int = SERIES_POINTS) -> dict:
    """``arrays`` with the series ``keys`` (one time grid: their first axis has one length)
    taken every k-th sample (k the smallest 1, 2, 5, 10, 20, ... that keeps them within
    ``points`` samples, the last sample kept) and at the peak |value| of every column of every
    one of them, so a figure's maximum is the run's (Table 2's MAX figures, the Fig. 10
    maxima).  One index for all ``keys``: the series stay aligned with their ``t``."""
    keys = [k for k in keys if k in arrays and np.ndim(arrays[k]) >= 1]
    if not keys:
        return arrays
    n = len(arrays[keys[0]])
    if n <= points:
        return arrays
    k = _stride(n, points)
    idx = [np.arange(0, n, k), [n - 1]]
    for key in keys:
        v = np.asarray(arrays[key])
        if v.dtype.kind == "f" and len(v) == n and v.size:
            cols = v.reshape(n, -1)
            idx.append(np.nanargmax(np.abs(np.nan_to_num(cols, nan=0.0)), axis=0))
    idx = np.unique(np.concatenate([np.asarray(i, int) for i in idx]))
    out = dict(arrays)
    for key in keys:
        if len(arrays[key]) == n:
            out[key] = np.asarray(arrays[key])[idx]
    return out


def series_arrays(res, prefix: str = "", dtype=np.float32) -> dict:
    """A run's series in the one schema of ``SERIES_KEYS`` (``prefix`` + key), at full
    resolution; {} without a simulation."""
    if res.simulation is None:
        return {}
    t = np.asarray(res.simulation.t, float)
    f = res.inversion.f
    out = {
        f"{prefix}t": t,
        f"{prefix}f": f.astype(dtype),
        f"{prefix}z": res.simulation.z.astype(dtype),
    }
    m = res.metrics
    if m is not None:
        out[f"{prefix}errors"] = np.asarray(m.error_series).astype(dtype)
        out[f"{prefix}error_labels"] = np.array(m.labels)
        for k, v in m.histories.items():
            out[f"{prefix}{k}"] = np.asarray(v).astype(dtype)
    period = 1.0 / res.design.reference.frequency_hz
    if t.size > 1 and t[-1] - t[0] >= period * (1 - 1e-9):
        i0 = max(0, int(np.searchsorted(t, t[-1] - period * (1 + 1e-9), "right")) - 1)
        out[f"{prefix}period_t"] = t[i0:]
        out[f"{prefix}period_f"] = f[i0:].astype(dtype)
    return out


def _stored_series(prefix: str, res) -> dict:
    """The series a run stores for one design (``series_arrays``) and its fictitious output."""
    out = series_arrays(res, prefix)
    if out and res.redefinition is not None:
        out[f"{prefix}S_tilde"] = res.redefinition.S_tilde
    return out


def _grid_keys(arrays: dict, prefixes, extra=()) -> list:
    """The keys of ``arrays`` on the designs' motion grid (``<prefix>t``), for :func:`decimate`."""
    keys = [
        p + k
        for p in prefixes
        for k in ("t", "f", "z", "errors", "e_eta", "e_yni", "e_phi", "e_yt")
    ]
    return [k for k in (*keys, *extra) if k in arrays]


def attach_conveying(res):
    """The result with its conveying figures (``solver.analysis.conveying``) computed once and kept
    (``res.conveying``, its time in ``res.timings["conveying_s"]``); the reports and the
    dashboard only read them.  A frozen result is copied (``dataclasses.replace``), so the
    caller keeps what this returns."""
    if res is None or getattr(res, "conveying", None) is not None or not res.success:
        return res
    from ..solver.analysis.conveying import conveying_of_run

    conv = conveying_of_run(res)
    if conv is None:
        return res
    timings = {**res.timings, "conveying_s": conv.seconds}
    try:
        res.conveying, res.timings = conv, timings
    except FrozenInstanceError:
        res = replace(res, conveying=conv, timings=timings)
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
    out = {
        f"{prefix}conveying_t": t[sl],
        f"{prefix}conveying_u": np.stack([p.u[sl] for p in c.parts], 1).astype(np.float32),
        f"{prefix}conveying_w": np.stack([p.w[sl] for p in c.parts], 1).astype(np.float32),
        f"{prefix}conveying_nodes": np.array([n.node for n in c.nodes]),
        f"{prefix}conveying_direction": np.array([c.direction]),
    }
    return decimate(out, [f"{prefix}conveying_{k}" for k in "tuw"])
