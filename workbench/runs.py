"""Runs: one record, one registry of run kinds and solve methods, one series schema.

Every way of making a run (the CLI, the dashboard's worker, a session's replay) goes through
this module:

* :class:`RunRecord` is what a run leaves behind: its kind and settings, status, message,
  timings, summary (the run's JSON document, ``reports``) and arrays (its series and design
  changes), ready for a session.  It is frozen; the sessions, the worker and the views read it.
* :data:`RUN_KINDS` is the registry of run kinds (``solve``, ``dsm``, ``study``,
  ``tradeoff``, ``robustness``, ``sweep``): per kind its label, its settings, how it is
  computed, how it is summarized, which designs' series it stores and how its progress reads.
  :data:`METHODS` names the solve methods (the paper's causal chain and the yardsticks).
* :func:`prepare` applies a run's settings to the design (the integrator override and the
  bound on the NMP floor), once for every caller.
* :func:`series_arrays` writes a run's time series in the one schema of :data:`SERIES_KEYS`,
  at full resolution (``solve --series``) or at the resolution the views need
  (:func:`decimate`, what runs and sessions store); full resolution is one
  ``workbench replay --recompute`` away.

``execute(design, kind, settings)`` runs a kind with single-threaded BLAS and returns its
:class:`RunRecord`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import FrozenInstanceError, dataclass, field, fields, replace

import numpy as np

from .forking import auto_spawn, fork_spawn, when_parent_idle
from .reports import conveying_rows, dsm_report, solve_report

__all__ = [
    "RunRecord",
    "RunKind",
    "RUN_KINDS",
    "METHODS",
    "DEFAULT_RATIOS",
    "SERIES_KEYS",
    "SERIES_POINTS",
    "execute",
    "prepare",
    "with_integrator",
    "check_settings",
    "make_record",
    "series_arrays",
    "decimate",
    "attach_conveying",
]

# bounds on the modified design's NMP floor (x the original's) of a trade-off
DEFAULT_RATIOS = (None, 4.0, 3.0, 2.0, 1.5)

METHODS = {
    "causal": "the paper's: output redefinition, then the causal inverse from rest",
    "periodic": "exact periodic inverse (a yardstick: not causal)",
    "uniform": "best-uniformity periodic forces (a yardstick)",
    "optimal": "least-squares forces from rest (a yardstick at the NMP floor)",
}
"""The solve methods (``solver.pipeline.METHODS``, in its order) and what each one is."""


# ------------------------------------------------------------------ the record
@dataclass(frozen=True)
class RunRecord:
    """What a run leaves behind, as a session stores it.

    ``kind`` one of :data:`RUN_KINDS`; ``settings`` the run settings it was made with (what a
    replay needs to recompute it); ``status`` ``"ok"`` or ``"failed"``; ``message`` one line;
    ``timings`` [s]; ``summary`` the run's JSON document (``reports``); ``arrays`` its series
    (:data:`SERIES_KEYS`, per design prefix) and design changes (``p``, ``z_f``).
    """

    kind: str
    settings: dict = field(default_factory=dict)
    status: str = "ok"
    message: str = ""
    timings: dict = field(default_factory=dict)
    summary: dict = field(default_factory=dict)
    arrays: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def as_dict(self) -> dict:
        """Plain values (what crosses the worker's queue: no objects of ours are pickled)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, doc: dict) -> RunRecord:
        return cls(**{f.name: doc[f.name] for f in fields(cls) if f.name in doc})


# ------------------------------------------------------------------ the series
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
``solver.metrics.tracking_metrics`` for Table 2 (never recomputed by a view); ``period_t``,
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
    """The result with its conveying figures (``solver.conveying``) computed once and kept
    (``res.conveying``, its time in ``res.timings["conveying_s"]``); the reports and the
    dashboard only read them.  A frozen result is copied (``dataclasses.replace``), so the
    caller keeps what this returns."""
    if res is None or getattr(res, "conveying", None) is not None or not res.success:
        return res
    from .solver.conveying import conveying_of_run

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


# --------------------------------------------------------------- the summaries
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
    n_failed = len(doc["failed"])
    return {
        "status": "ok",
        "message": f"{doc['samples']} samples"
        + (f", {n_failed} failed sample run(s)" if n_failed else ""),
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


# ---------------------------------------------------------------- computations
def _batches(callback, n):
    """A distributed run's ``progress(done, failed)`` as the run callback (k, share, failed)."""
    if callback is None:
        return None
    return lambda done, failed: callback(done, done / n, float(failed), None)


def run_cache(cache=None):
    """``cache``, or for a run without one (the CLI's, a replay's) a cache without warm starts:
    every search runs as a cold one, so the numbers are those of the run alone, but a design
    met twice in one run (the trade-off's original, once per bound) is searched once, and with
    ``WORKBENCH_CACHE_DIR`` set, once across runs and processes (``store``)."""
    if cache is not None:
        return cache
    from .solver.redefinition import RedefinitionCache
    from .store import default_store

    store = default_store()  # (an empty cache is falsy: tested against None)
    return store if store is not None else RedefinitionCache()


def compute_solve(design, settings, callback=None, cache=None, progress=None):
    from .solver.pipeline import solve

    # a lone solve may have the second core to itself: its redefinition's starts then run
    # two at a time (the outcome is the sequential one)
    return solve(
        design,
        method=settings.get("method", "causal"),
        cache=run_cache(cache),
        progress=progress,
        spawn=auto_spawn(),
    )


def compute_dsm(design, settings, callback=None, cache=None, progress=None):
    from .solver.modification import structural_modification

    return structural_modification(design, callback=callback)


def compute_study(design, settings, callback=None, cache=None, progress=None):
    from .solver.study import run_study

    methods = tuple(settings.get("methods", ("causal",)))
    return run_study(
        design,
        callback=callback,
        methods=methods,
        spawn=fork_spawn,
        cache=run_cache(cache),
        starts_spawn=when_parent_idle,
    )


def compute_tradeoff(design, settings, callback=None, cache=None, progress=None):
    from .solver.study import floor_tradeoff

    ratios = [None if r is None else float(r) for r in settings.get("ratios", DEFAULT_RATIOS)]
    t0 = time.perf_counter()

    def step(i, r, st):
        if callback is not None:
            callback(i, (i + 1) / len(ratios), st.dsm.cost_final, st.dsm.p)

    rows = floor_tradeoff(
        design,
        ratios,
        callback=step,
        spawn=fork_spawn,
        cache=run_cache(cache),
        starts_spawn=when_parent_idle,
    )
    return rows, time.perf_counter() - t0


def _need(kind, settings, key):
    from .solver.model.schema import DesignError

    if key not in settings:
        raise DesignError(
            f"settings.{key}",
            f"a {kind} run needs it (a run recorded without its settings cannot be recomputed)",
        )


def compute_robustness(design, settings, callback=None, cache=None, progress=None):
    """Serially in this process (the same batch functions as on a cluster)."""
    from .distributed import nominal_drives, robustness

    _need("robustness", settings, "tolerances")
    t0 = time.perf_counter()
    # the nominal study searched cold whatever cache the caller keeps (the dashboard worker's
    # warm-starts): a cold result already on disk is read (``store``), bitwise a cold search's,
    # so the record is what a replay recomputes
    drives = nominal_drives(
        design, tuple(settings.get("designs", ("original", "modified"))), cache=run_cache()
    )
    n = int(settings.get("samples", 100))
    doc, records = robustness(
        drives,
        settings["tolerances"],
        samples=n,
        seed=int(settings.get("seed", 0)),
        distribution=settings.get("distribution", "normal"),
        resolve=bool(settings.get("resolve", False)),
        progress=_batches(callback, n),
    )
    doc["name"] = design.name
    doc["seconds"] = time.perf_counter() - t0
    return doc, records


def compute_sweep(design, settings, callback=None, cache=None, progress=None):
    """Serially in this process (the same batch functions as on a cluster)."""
    from .distributed import sweep

    _need("sweep", settings, "vary")
    vary = [(str(n), float(lo), float(hi), int(k)) for n, lo, hi, k in settings["vary"]]
    n = int(np.prod([v[3] for v in vary]))
    return sweep(
        design,
        vary,
        run=settings.get("run", "solve"),
        method=settings.get("method", "causal"),
        progress=_batches(callback, n),
    )


# ------------------------------------------------------------------ the registry
def _homotopy_progress(k, lam, cost):
    return 0.05 + 0.45 * lam, f"homotopy step {k}: lambda {lam:.2f}, cost {cost:.6g}"


def _tradeoff_progress(k, lam, cost):
    return 0.05 + 0.9 * lam, f"trade-off: bound {k + 1} done, DSM cost {cost:.6g}"


def _batch_progress(name):
    return lambda k, lam, failed: (0.05 + 0.9 * lam, f"{name}: {k} done, {int(failed)} failed")


@dataclass(frozen=True)
class RunKind:
    """One kind of run: how it is computed, summarized, labelled and what series it stores.

    ``compute(design, settings, callback=, cache=, progress=)`` gives the solver's result for
    the prepared design (:func:`prepare`); ``summarize(design, result)`` the record's status,
    message, timings, summary and arrays; ``designs`` the prefixes of the designs whose series
    (:data:`SERIES_KEYS`) the record stores (``""`` a solve's design, ``"original_"`` and
    ``"modified_"`` a study's); ``progress(k, lam, cost)`` turns the run's callback into a
    (fraction, text) for the worker; ``button``: a Run button among the dashboard's controls
    (robustness and sweep have panels of their own)."""

    name: str
    label: str
    settings: tuple
    compute: Callable
    summarize: Callable
    designs: tuple = ()
    progress: Callable = _homotopy_progress
    button: bool = True

    def design_names(self) -> dict:
        """{design name: series prefix}: ``{"design": ""}`` or a study's ``original_`` and
        ``modified_``."""
        return {(p.rstrip("_") or "design"): p for p in self.designs}


RUN_KINDS = {
    k.name: k
    for k in (
        RunKind(
            "solve",
            "solve (inverse dynamics, simulated)",
            ("integrator", "method"),
            compute_solve,
            summarize_solve,
            designs=("",),
        ),
        RunKind(
            "dsm",
            "DSM (structural modification, Table 1)",
            ("max_floor_ratio",),
            compute_dsm,
            summarize_dsm,
        ),
        RunKind(
            "study",
            "study (DSM, then original against modified, Tables 1 and 2)",
            ("methods", "max_floor_ratio"),
            compute_study,
            summarize_study,
            designs=("original_", "modified_"),
        ),
        RunKind(
            "tradeoff",
            "trade-off (the study for several bounds on the NMP floor)",
            ("ratios",),
            compute_tradeoff,
            summarize_tradeoff,
            progress=_tradeoff_progress,
        ),
        RunKind(
            "robustness",
            "robustness (Monte Carlo over the plant's parameters)",
            ("samples", "tolerances", "seed", "distribution", "designs", "integrator", "resolve"),
            compute_robustness,
            summarize_robustness,
            progress=_batch_progress("robustness"),
            button=False,
        ),
        RunKind(
            "sweep",
            "sweep (a grid of settings or parameters)",
            ("vary", "run", "method"),
            compute_sweep,
            summarize_sweep,
            progress=_batch_progress("sweep"),
            button=False,
        ),
    )
}
"""The run kinds, by name, in the order the CLI and the dashboard list them."""


def check_settings(kind: str, settings: dict | None) -> dict:
    """``settings`` as a dict, refused (ValueError naming it) for an unknown kind or setting."""
    if kind not in RUN_KINDS:
        raise ValueError(f"run kind {kind!r}: one of {', '.join(RUN_KINDS)}")
    settings = dict(settings or {})
    unknown = set(settings) - set(RUN_KINDS[kind].settings)
    if unknown:
        raise ValueError(f"{kind} settings: unknown {', '.join(sorted(unknown))}")
    if settings.get("method", "causal") not in METHODS:
        raise ValueError(f"{kind} settings.method: one of {', '.join(METHODS)}")
    return settings


def with_integrator(design, integrator: str | None):
    """The design with ``simulation.integrator`` overridden (``None``: unchanged)."""
    if not integrator:
        return design
    return design.with_changes(simulation=replace(design.simulation, integrator=integrator))


def prepare(design, settings: dict):
    """The design a run with ``settings`` computes: the integrator override and the bound on
    the modified design's NMP floor applied (validated like the model file's keys)."""
    design = with_integrator(design, settings.get("integrator"))
    if settings.get("max_floor_ratio") is not None:
        design = design.with_floor_ratio(settings["max_floor_ratio"])
    return design


def make_record(kind: str, design, result, settings: dict | None = None) -> RunRecord:
    """The :class:`RunRecord` of ``result``, computed by ``kind`` on the prepared ``design``."""
    return RunRecord(
        kind=kind, settings=dict(settings or {}), **RUN_KINDS[kind].summarize(design, result)
    )


def execute(
    design, kind: str, settings: dict | None = None, callback=None, *, cache=None, progress=None
) -> RunRecord:
    """Run ``kind`` on ``design`` with ``settings``; never raises for a design that is valid.

    Single-threaded BLAS throughout: the matrices are small, and the same floating-point
    path wherever a run is made (CLI, worker, replay) keeps recomputations identical on one
    machine.  For a solve, ``cache`` (a ``solver.redefinition.RedefinitionCache``, kept by a
    caller that runs many jobs) reuses and warm-starts redefinitions and ``progress(event)``
    receives the redefinition's progress events (``event["fraction"]``, ``event["text"]``).
    ``callback(k, lam, cost, p)`` receives the homotopy's steps (dsm, study), the trade-off's
    bounds or the batches of a robustness run or a sweep (``RunKind.progress`` reads them).
    """
    from threadpoolctl import threadpool_limits

    settings = check_settings(kind, settings)
    with threadpool_limits(1):
        run_design = prepare(design, settings)
        result = RUN_KINDS[kind].compute(
            run_design, settings, callback=callback, cache=cache, progress=progress
        )
        return make_record(kind, run_design, result, settings)
