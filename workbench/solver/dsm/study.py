"""Original against modified design (the paper's Table 1 and Table 2, SPEC §4-§6).

``run_study`` solves the DSM (Eqs. 11-23), then runs the whole inverse-dynamics chain
(SPEC §3) on the original and on the modified design, and tabulates every row of the paper's
Table 2 (plus the forces) with the variation in percent.  For the paper's feeder the paper's
own figures stand beside ours.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace

import numpy as np

from ..model.content import content_hash
from ..model.design import FeederDesign
from ..model.schema import DesignError
from ..pipeline.executor import Handle, Spawn
from ..pipeline.solving import METHODS, SolveResult, solve
from .homotopy import DSMResult
from .selection import cached_selection, limit_nonuniformity, select_shared, shared_selection
from .tables import distance_rows, table1, table2

__all__ = ["StudyResult", "floor_tradeoff", "run_study"]


@dataclass
class StudyResult:
    """Both designs through the chain, the DSM and the two tables.

    ``others[method] = (original, modified)`` for the yardstick methods asked for and
    ``tables[method]`` their Table-2 rows (the same rows as the causal ``table2``);
    ``distance`` the "distance to the limit" rows: for every method and design the
    steady-state non-uniformity over the coordinates of interest against the best-uniformity
    forces' (the limit the mechanics leave to any forces).  ``selection`` how the modified
    design was chosen among the DSM's candidates (``select_modification``) and whether the
    causal chain confirms it.
    """

    dsm: DSMResult
    original: SolveResult
    modified: SolveResult
    table1: list
    table2: list
    seconds: float
    methods: tuple = ("causal",)
    others: dict = None
    distance: list = None
    tables: dict = None
    selection: dict = None

    @property
    def success(self) -> bool:
        return bool(self.original.success and self.modified.success)


def _half(
    design: FeederDesign,
    methods=(),
    limit: float | None = None,
    cache=None,
    starts: Spawn | None = None,
):
    """One design's causal inversion, uniformity limit (``limit`` when the DSM's selection
    already measured it) and yardstick runs (the modified design's half may run beside the
    original's, ``run_study``'s ``spawn``).  ``cache``: the redefinition's
    (``redefinition.RedefinitionCache``); ``starts``: the redefinition's ``spawn``."""
    return (
        solve(design, cache=cache, spawn=starts),
        limit_nonuniformity(design) if limit is None else limit,
        {m: solve(design, method=m) for m in methods if m != "causal"},
    )


def _cached_half(cache, design, methods, limit, starts: Spawn | None = None):
    """``_half`` with ``cache``, run through ``spawn``: also the cache entries it added, which
    the parent stores (a forked child's cache is a copy)."""
    held = cache.keys()
    return _half(design, methods, limit, cache=cache, starts=starts), cache.entries(exclude=held)


def _with_cache(cache) -> dict:
    """``_half``'s cache keyword, only when there is a cache."""
    return {} if cache is None else {"cache": cache}


def _figures(res: SolveResult) -> SolveResult:
    """``res`` with its figures (metrics, steady state, floor) but not its series: what a
    trade-off's rows read (a solve's series are some 20 MB, a helper's cross a pipe)."""
    m = res.metrics
    if m is not None:
        m = replace(m, t=np.zeros(0), error_series=np.zeros((0, len(m.labels))), histories={})
    return replace(res, reference=None, inversion=None, simulation=None, desired={}, metrics=m)


def _remember(cache, design: FeederDesign, res: SolveResult) -> SolveResult:
    """``_figures(res)``, kept with ``cache`` (``RedefinitionCache.put_solved``) for
    ``_recall``: a solve is a function of its design."""
    res = _figures(res)
    if cache is not None:
        cache.put_solved(content_hash(design), res)
    return res


def _recall(cache, design: FeederDesign) -> SolveResult | None:
    """The figures of ``design``'s causal solve kept with ``cache`` (``_remember``), or None."""
    return cache.get_solved(content_hash(design)) if cache is not None else None


def run_study(
    design: FeederDesign,
    *,
    callback=None,
    methods=("causal",),
    spawn: Spawn | None = None,
    cache=None,
    modification=None,
    starts_spawn: Spawn | None = None,
) -> StudyResult:
    """DSM, then the causal inverse dynamics of the original and the modified design, and
    the yardstick ``methods`` beside it, each with its own Table 2 (SPEC §4-§6).

    Parameters
    ----------
    design : FeederDesign
        The original design.
    callback : callable, optional
        ``callback(step, lam, cost, p)`` after every homotopy step of the DSM (Eq. 23).
    methods : sequence of str
        Among ``"causal"``, ``"periodic"``, ``"uniform"`` and ``"optimal"``
        (``pipeline.METHODS``); the causal chain always runs.
    spawn : Spawn, optional
        ``spawn(fn, *args) -> Handle`` (``pipeline.executor``): the two designs are
        independent once the DSM is done, and the modified design's half runs through it
        while this process solves the original (same code, same inputs, so the same numbers
        as the sequential run; a test checks it).  None: one after the other.
    cache : RedefinitionCache, optional
        Serves and keeps both designs' redefinitions (a study seen again re-solves neither);
        each design warm-starts from its own previous one (the last study's original or
        modified), so the sequential and the spawned runs stay the same.
    starts_spawn : Spawn, optional
        The modified design's ``spawn`` in the helper (e.g. ``forking.when_parent_idle``); the
        helper's handle is told when this process has solved the original
        (``handle.parent_idle()``).
    modification : tuple, optional
        ``select_modification(design)``'s ``(dsm, record)`` when the caller has it already
        (``floor_tradeoff`` computes the next bound's beside this one's).

    Returns
    -------
    StudyResult
        The DSM (Eqs. 11-23) and its selection, both designs through the chain, Table 1 and
        Table 2 (and one per yardstick) and the distance-to-the-limit rows.

    Raises
    ------
    DesignError
        An unknown method, before any work.

    Examples
    --------
    >>> import dataclasses
    >>> from workbench.modelfile import load_model
    >>> d = load_model("models/paper-feeder.toml")
    >>> d = dataclasses.replace(d, simulation=dataclasses.replace(d.simulation, duration=0.15))
    >>> st = run_study(d)
    >>> st.original.success, st.modified.success
    (True, True)
    >>> rows = {r["key"]: r for r in st.table2}
    >>> round(rows["max_e_yt"]["variation_pct"])  # Table 2: the tray more uniform
    -43
    """
    bad = set(methods) - set(METHODS)
    if bad:
        raise DesignError(
            "study.methods", f"unknown method(s) {', '.join(sorted(bad))}: use {', '.join(METHODS)}"
        )
    t0 = time.perf_counter()
    if modification is None:
        modification = cached_selection(design, cache, callback, spawn)
    dsm, selection = modification[0], dict(modification[1])  # (a copy: the run adds to it)
    lim_o, lim_m = _limits(selection)
    cache_o = cache_m = cache
    helper: Handle | None = None
    if spawn is not None:
        helper = (
            spawn(_half, dsm.design, methods, lim_m, None, starts_spawn)
            if cache is None
            else spawn(_cached_half, cache_m, dsm.design, methods, lim_m, starts_spawn)
        )
    try:
        original, limit_o, others_o = _half(design, methods, lim_o, **_with_cache(cache_o))
    except BaseException:
        if helper is not None:
            helper.cancel()  # reaps a child that would otherwise compute for nobody
        raise
    if helper is not None:
        helper.parent_idle()  # this process only waits now: its core is the helper's
    if helper is None:
        half = _half(dsm.design, methods, lim_m, **_with_cache(cache_m))
    elif cache is None:
        half = helper.result()
    else:
        half, added = helper.result()
        cache_m.absorb(added)
    if cache is not None:
        _remember(cache, design, original)
        _remember(cache, dsm.design, half[0])
    return _tabulate(design, dsm, selection, (original, limit_o, others_o), half, methods, t0)


def _limits(selection: dict) -> tuple[float, float]:
    """The original's and the chosen modification's uniformity limits, as the DSM's selection
    measured them."""
    lim_o = selection["original_limit"]
    if selection["kept_original"]:
        return lim_o, lim_o
    win = selection["winner"]
    return lim_o, next(c["limit"] for c in selection["candidates"] if c["objective"] == win)


def _tabulate(design, dsm, selection, half_o, half_m, methods, t0) -> StudyResult:
    """The study of ``design`` from its DSM, selection and both designs' halves (``_half``)."""
    original, limit_o, others_o = half_o
    modified, limit_m, others_m = half_m
    t1 = table1(design, dsm)
    t2 = table2(original, modified) if original.success and modified.success else []
    others = {m: (others_o[m], others_m[m]) for m in others_o}
    tables = {m: table2(o, mo) for m, (o, mo) in others.items() if o.success and mo.success}
    limits = {"original": limit_o, "modified": limit_m}
    distance = distance_rows({"causal": (original, modified), **others}, limits)
    # the run's own check: the causal chain's steady non-uniformity, modified against original
    if original.success and modified.success:
        o, m = original.steady["nonuniformity_rms"], modified.steady["nonuniformity_rms"]
        selection["causal_steady"] = {
            "original": o,
            "modified": m,
            "variation_pct": 100.0 * (m / o - 1.0),
        }
        selection["worse"] = bool(m > o * (1 + 1e-9))
        if selection["worse"]:
            selection["message"] += (
                "; WARNING: with the causal chain the modified design is less uniform in steady "
                "state "
                f"({o:.4g} -> {m:.4g} m)"
            )
    return StudyResult(
        dsm=dsm,
        original=original,
        modified=modified,
        table1=t1,
        table2=t2,
        seconds=time.perf_counter() - t0,
        methods=tuple(dict.fromkeys(("causal", *methods))),
        others=others,
        distance=distance,
        tables=tables,
        selection=selection,
    )


TRADEOFF_KEYS = (
    "max_e_yt",
    "max_e_yni",
    "max_e_phi",
    "last_max_e_yt",
    "last_max_e_yni",
    "last_max_e_phi",
    "rms_e_eta",
    "floor_e_eta",
    "avg_rms_f",
)


class _Claims:
    """Indices handed out once each, in the given order, to this process and to a helper
    forked after it was made: two bytes each in a pipe whose write end is closed at once, so
    a read never waits (an empty pipe reads as its end) and no index is read twice."""

    MAX = 4096  # two bytes each, well within a pipe's buffer (written before anyone reads)

    def __init__(self, order):
        self.fd, w = os.pipe()
        try:
            os.write(w, b"".join(int(i).to_bytes(2, "big") for i in order))
        finally:
            os.close(w)

    def __iter__(self):
        while len(got := os.read(self.fd, 2)) == 2:
            yield int.from_bytes(got, "big")

    def close(self) -> None:
        os.close(self.fd)


def _bounds_work(cache, design, items, claims, starts: Spawn | None = None, shared=None):
    """One process's share of a trade-off of ``design``: for each index it claims of
    ``items`` (``(design, selection)``), the selection (when it is None, ``select_shared``
    from ``shared``, computed here on the first need: each process computes its own beside
    the other) and the figures of the modified design's causal solve (``_recall``'s when
    kept); also the cache entries they added (a forked helper's cache is a copy: the parent
    stores them) and ``shared``."""
    held = cache.keys() if cache is not None else ()
    out = []
    for i in claims:
        d, sel = items[i]
        if sel is None:
            shared = shared if shared is not None else shared_selection(design)
            sel = select_shared(shared, d)
        res = _recall(cache, sel[0].design)
        if res is None:
            res = _figures(solve(sel[0].design, spawn=starts, **_with_cache(cache)))
        out.append((i, sel, res))
    return out, (cache.entries(exclude=held) if cache is not None else []), shared


def floor_tradeoff(
    design: FeederDesign,
    ratios,
    *,
    callback=None,
    spawn: Spawn | None = None,
    cache=None,
    starts_spawn: Spawn | None = None,
) -> list:
    """The study for each bound on the modified design's NMP floor (``dsm.max_floor_ratio``).

    What the tray's uniformity gains against what the imposed outputs lose (``limits``): per
    bound, the floor ratio reached, the DSM cost (Eq. 21), the percent variation of the Table-2
    rows in ``TRADEOFF_KEYS`` and the modified design's imposed error RMS per output.

    Parameters
    ----------
    design : FeederDesign
        The original design.
    ratios : sequence of float or None
        The bounds; ``None`` is the unbounded objective.  Every bound is checked before the
        first study.
    callback : callable, optional
        ``callback(i, ratio, study)`` once every bound is done, one study after the other
        (its solves carry their figures, not their series).
    spawn, starts_spawn : Spawn, optional
        ``spawn`` forks a helper that takes bounds (each one's DSM, then its modified design's
        solve), heaviest first, as this process does, whichever is free first
        (``starts_spawn`` is the helper's solves' ``spawn``, as in ``run_study``); the same
        numbers as one after the other.
    cache : RedefinitionCache, optional
        The redefinitions' and the DSM selections' (``run_study``).  What the bounds share is
        computed once: the original design's solve (a bound changes only its DSM settings,
        which a solve never reads), and the DSM's homotopy, the objectives' optima and the
        original's measures (``selection.shared_selection``).

    Returns
    -------
    list of dict
        One row per bound.
    """
    t0 = time.perf_counter()
    # every bound checked before the first study
    bounded = [design.with_floor_ratio(r) for r in ratios]
    if not bounded:
        return []
    kept = cache is not None  # (an empty cache is falsy)
    keys = [content_hash(d) for d in bounded]
    distinct = dict(zip(keys, bounded, strict=True))  # a bound given twice is computed once
    known = {k: cache.get_selection(k) if kept else None for k in distinct}
    items = [(d, known[k]) for k, d in distinct.items()]
    # each bound's DSM and modified design in one process: this one (which solves the original
    # first: the same design for every bound, a solve never reads the DSM settings) or a helper
    # beside it; what the bounds' DSMs share is computed once in each (``shared_selection``)
    original = _recall(cache, design)

    def weight(sel):
        return 5.0 if sel is None else (0.0 if _recall(cache, sel[0].design) else 1.0)

    # the heaviest first (a DSM to compute, then a solve, then what is kept), each claimed by
    # whichever of this process and the helper is free first
    order = sorted(range(len(items)), key=lambda i: -weight(items[i][1]))
    work = [i for i in order if weight(items[i][1]) > 0]
    claims = _Claims(order if len(order) <= _Claims.MAX else [])
    helper: Handle | None = None
    try:
        if spawn is not None and (len(work) > 1 or (work and original is None)):
            helper = spawn(_bounds_work, cache, design, items, claims, starts_spawn)
        if original is None:
            original = _figures(solve(design, **_with_cache(cache)))
        got, _, shared = _bounds_work(cache, design, items, claims)
        if helper is not None:
            helper.parent_idle()
            more, added, _ = helper.result()
            if cache is not None:
                cache.absorb(added)
            got += more
    except BaseException:
        if helper is not None:
            helper.cancel()
        raise
    finally:
        claims.close()
    # what a helper claimed and did not give back (it died), or beyond the claims: done here
    missing = sorted(set(range(len(items))) - {i for i, _, _ in got})
    got += _bounds_work(cache, design, items, missing, shared=shared)[0]
    _remember(cache, design, original)
    done = {}
    for i, chosen, res in got:
        d, sel = items[i]
        done[content_hash(d)] = (chosen, _remember(cache, chosen[0].design, res))
        if kept and sel is None:
            cache.put_selection(content_hash(d), chosen)
    rows = []
    for i, (r, d, k) in enumerate(zip(ratios, bounded, keys, strict=True)):
        (dsm, selection), modified = done[k]
        lim_o, lim_m = _limits(selection)
        half_o = (replace(original, design=d), lim_o, {})
        st = _tabulate(d, dsm, dict(selection), half_o, (modified, lim_m, {}), (), t0)
        if callback is not None:
            callback(i, r, st)
        if not st.success:
            rows.append(
                {
                    "max_floor_ratio": r,
                    "success": False,
                    "message": st.original.message
                    if not st.original.success
                    else st.modified.message,
                }
            )
            continue
        t2 = {row["key"]: row for row in st.table2}
        rows.append(
            {
                "max_floor_ratio": r,
                "success": True,
                # None: the original has no floor (0) for the modified one to be a multiple of
                "floor_ratio": _ratio(t2["floor_e_eta"]["modified"], t2["floor_e_eta"]["original"]),
                "dsm_cost": st.dsm.cost_final,
                "variation_pct": {k: t2[k]["variation_pct"] for k in TRADEOFF_KEYS},
                "imposed_rms": {o: st.modified.metrics.errors[o]["rms"] for o in design.outputs},
                "p": {n: float(v) for n, v in zip(st.dsm.names, st.dsm.p, strict=True)},
                "seconds": st.seconds,
            }
        )
    return rows


def _ratio(modified: float, original: float) -> float | None:
    """``modified / original``, or None when the original's floor is 0."""
    return modified / original if original > 0.0 else None
