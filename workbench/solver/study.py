"""Original against modified design (the paper's Table 1 and Table 2, SPEC §4-§6).

``run_study`` solves the DSM (Eqs. 11-23), then runs the whole inverse-dynamics chain
(SPEC §3) on the original and on the modified design, and tabulates every row of the paper's
Table 2 (plus the forces) with the variation in percent.  For the paper's feeder the paper's
own figures stand beside ours.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .dsm import DSMResult, modified_design
from .metrics import variation
from .model.assembly import MechanicalSystem, assemble
from .model.design import FeederDesign
from .model.reference import Reference
from .model.schema import DesignError
from .modification import structural_modification
from .pipeline import METHODS, SolveResult, solve
from .verification import steady_state_figures
from .yardsticks import best_uniformity_forces, harmonics_for_tolerance, periodic_inverse_forces

__all__ = ["StudyResult", "floor_tradeoff", "run_study", "select_modification", "table1", "table2"]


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


def table1(design: FeederDesign, dsm: DSMResult) -> list:
    """Rows of the paper's Table 1: the DSM's design variables before and after (Eq. 22).

    Parameters
    ----------
    design : FeederDesign
        The original design.
    dsm : DSMResult
        Its structural modification.

    Returns
    -------
    list of dict
        Per variable: name, kind, original value, bounds (absolute), modified value, change,
        the paper's modified value (when the model file gives it) and the active bound.
    """
    rows = []
    for v, p in zip(design.dsm.variables, dsm.p, strict=True):
        base = design.parameter_value(v)
        rows.append(
            {
                "name": v.name,
                "kind": v.kind,
                "original": base,
                "lower": base + v.lower,
                "upper": base + v.upper,
                "modified": base + float(p),
                "change": float(p),
                "paper_modified": None if v.paper is None else base + v.paper,
                "active": dsm.active.get(v.name),
            }
        )
    return rows


def _rows(res: SolveResult):
    """(key, label, unit, value) of one design's Table-2 figures."""
    d = res.design
    m = res.metrics
    out = [
        ("max_e_yt", "max e_yt RMS", "m", m.summary["max_e_yt"]),
        ("max_e_eta", "max e_eta RMS", "m", m.summary["max_e_eta"]),
        ("max_e_yni", "max e_yni RMS", "m", m.summary["max_e_yni"]),
        ("max_e_phi", "max e_phi RMS", "deg", m.summary["max_e_phi"]),
    ]
    imposed = list(d.outputs)
    others = [lab for lab in m.labels if lab.startswith("y") and lab not in imposed]
    for kind in ("rms", "max"):
        out += [
            (
                f"{kind}_{lab}",
                f"e_{lab} {kind.upper()} (imposed)",
                "deg" if lab.startswith("phi") else "m",
                m.errors[lab][kind],
            )
            for lab in imposed
        ]
    for kind in ("rms", "max"):
        out += [
            (f"{kind}_{lab}", f"e_{lab} {kind.upper()}", "m", m.errors[lab][kind]) for lab in others
        ]
    for kind in ("rms", "max"):
        out += [(f"{kind}_{f}", f"{f} {kind.upper()}", "N", v[kind]) for f, v in m.forces.items()]
    out.append(("avg_rms_f", "average force RMS", "N", m.average_force_rms))
    # beside the paper: the running feeder (last period, free of the start-up) and the
    # imposed outputs against the least error any causal forces from rest can leave
    for key, label in (
        ("e_yt", "max e_yt RMS, last period"),
        ("e_yni", "max e_yni RMS, last period"),
        ("e_phi", "max e_phi RMS, last period"),
    ):
        if f"last_max_{key}" in m.summary:
            out.append(
                (
                    f"last_max_{key}",
                    label,
                    "deg" if key == "e_phi" else "m",
                    m.summary[f"last_max_{key}"],
                )
            )
    # the static part (SPEC §2): the largest steady static offset of the tray's vertical motion
    offs = res.steady.get("static_offset", {}) if res.steady else {}
    tray = [abs(v) for lab, v in offs.items() if lab.startswith("y")]
    if tray:
        out.append(("static_offset_yt", "max static offset y, steady", "m", max(tray)))
    out.append(("rms_e_eta", "e_eta RMS over the run", "m", m.summary["rms_e_eta"]))
    if res.floor is not None:
        out.append(("floor_e_eta", "e_eta RMS floor (RHP zero)", "m", res.floor.rms))
    return out


def _finite_or_none(x: float):
    return x if math.isfinite(x) else None


def table2(original: SolveResult, modified: SolveResult, published=None) -> list:
    """Rows of the paper's Table 2 (and the forces) for two solves (SPEC §4).

    Parameters
    ----------
    original, modified : SolveResult
        The two designs' solves by the same method.
    published : dict, optional
        key -> (original, modified): a publication's figures for the rows it has; by default
        the design's ``published_table2`` from its model file.

    Returns
    -------
    list of dict
        Per row: key, label, unit, original, modified, variation [%] and the publication's
        figures.
    """
    paper = original.design.published_table2 if published is None else published
    a, b = _rows(original), _rows(modified)
    rows = []
    for (key, label, unit, va), (_, _, _, vb) in zip(a, b, strict=True):
        pa = paper.get(key)
        rows.append(
            {
                "key": key,
                "label": label,
                "unit": unit,
                "original": va,
                "modified": vb,
                "variation_pct": _finite_or_none(variation(va, vb)),
                "paper_original": pa[0] if pa else None,
                "paper_modified": pa[1] if pa else None,
                "paper_variation_pct": variation(*pa) if pa else None,
            }
        )
    return rows


def limit_nonuniformity(
    design: FeederDesign, system: MechanicalSystem | None = None, ref: Reference | None = None
) -> float:
    """Steady-state non-uniformity [m] of the best-uniformity forces (no force penalty).

    Parameters
    ----------
    design : FeederDesign
        The design.
    system, ref : MechanicalSystem, Reference, optional
        Its assembly (Eq. 1) and reference, when already built.

    Returns
    -------
    float
        ``nonuniformity_rms`` of ``steady_state_figures`` for ``best_uniformity_forces`` with
        mu = 0 over the harmonics ``yardsticks.tolerance`` asks for: the limit the mechanics
        leave to any forces.
    """
    system = assemble(design) if system is None else system
    ref = Reference(design.reference) if ref is None else ref
    ys = design.yardsticks
    K = harmonics_for_tolerance(ref, ys.tolerance)
    hf = best_uniformity_forces(system, design, K, 0.0, ys.rotation_length, ref=ref)
    return steady_state_figures(system, design, ref, hf.orders, hf.z)["nonuniformity_rms"]


def periodic_nonuniformity(
    design: FeederDesign, system: MechanicalSystem | None = None, ref: Reference | None = None
) -> float:
    """Steady-state non-uniformity [m] of the exact periodic inverse: what the causal chain
    settles on when its imposed outputs track (the measure that ranks DSM candidates).

    Parameters
    ----------
    design : FeederDesign
        The design.
    system, ref : MechanicalSystem, Reference, optional
        Its assembly (Eq. 1) and reference, when already built.

    Returns
    -------
    float
        ``nonuniformity_rms`` of ``steady_state_figures`` for ``periodic_inverse_forces``.
    """
    system = assemble(design) if system is None else system
    ref = Reference(design.reference) if ref is None else ref
    K = harmonics_for_tolerance(ref, design.yardsticks.tolerance)
    hf = periodic_inverse_forces(system, design, K, ref=ref)
    return steady_state_figures(system, design, ref, hf.orders, hf.z)["nonuniformity_rms"]


def _uniformity_measures(design: FeederDesign, system: MechanicalSystem, ref: Reference):
    """``periodic_nonuniformity`` and ``limit_nonuniformity`` of ``design``."""
    return periodic_nonuniformity(design, system, ref), limit_nonuniformity(design, system, ref)


def _candidate(design: FeederDesign, ref: Reference, callback=None):
    """One objective's modification and the uniformity it gives (``select_modification``)."""
    res = structural_modification(design, callback=callback)
    # the modified design: its own assembly, the same reference settings
    measure, limit = _uniformity_measures(res.design, assemble(res.design), ref)
    return res, measure, limit


def select_modification(
    design: FeederDesign, *, callback=None, spawn=None
) -> tuple[DSMResult, dict]:
    """The DSM's candidates, measured by the steady uniformity they give, the best one kept.

    Eq. 21 is a proxy: it sees the undamped harmonic residuals, not the tray's motion, and on a
    feeder other than the paper's its optimum can leave the tray less uniform.  So the study
    tries the objectives it has (the model's own, then the other of "eq21" and "uniformity"),
    measures each candidate and the original by the steady non-uniformity of the exact periodic
    inverse (``periodic_nonuniformity``; beside it the best-uniformity limit,
    ``limit_nonuniformity``) and keeps the best.  If none beats the original, the original is
    kept (p = 0) and the record says so.

    Parameters
    ----------
    design : FeederDesign
        The original design.
    callback : callable, optional
        ``callback(step, lam, cost, p)`` after every homotopy step of the first objective.
    spawn : callable, optional
        ``spawn(fn, *args) -> handle``: the other objectives run through it while this process
        runs the first (independent; the same numbers as one after the other).

    Returns
    -------
    dsm : DSMResult
        The chosen modification (Eqs. 21-23).
    record : dict
        The measures of the original and of every candidate, the winner and why.
    """
    from dataclasses import replace

    own = design.dsm.objective
    objectives = (own, *[o for o in ("eq21", "uniformity") if o != own])
    system, ref = assemble(design), Reference(design.reference)
    base_measure, base_limit = _uniformity_measures(design, system, ref)
    candidates, results = [], []
    designs = [
        design if obj == own else replace(design, dsm=replace(design.dsm, objective=obj))
        for obj in objectives
    ]
    helpers = [spawn(_candidate, d, ref) for d in designs[1:]] if spawn is not None else []
    try:
        first = _candidate(designs[0], ref, callback)
    except BaseException:
        for h in helpers:
            if hasattr(h, "cancel"):
                h.cancel()
        raise
    outcomes = [first] + [h.result() for h in helpers]
    for i, obj in enumerate(objectives):
        res, measure, limit = (
            outcomes[i] if i < len(outcomes) else _candidate(designs[i], ref, None)
        )
        results.append(res)
        candidates.append(
            {
                "objective": obj,
                "nonuniformity_rms": measure,
                "limit": limit,
                "cost_final": res.cost_final,
                "converged": res.converged,
            }
        )
    best = min(range(len(candidates)), key=lambda k: candidates[k]["nonuniformity_rms"])
    gain = 100.0 * (candidates[best]["nonuniformity_rms"] / base_measure - 1.0)
    record = {
        "measure": "steady non-uniformity RMS of the exact periodic inverse [m]",
        "original": base_measure,
        "original_limit": base_limit,
        "candidates": candidates,
        "winner": candidates[best]["objective"],
        "variation_pct": gain,
        "kept_original": False,
    }
    chosen = results[best]
    if candidates[best]["nonuniformity_rms"] >= base_measure:
        zero = np.zeros(len(chosen.p))
        chosen = replace(
            chosen,
            p=zero,
            cost_final=chosen.cost_initial,
            active={},
            **modified_design(design, system, zero),
            message="no DSM candidate makes the tray more uniform than the original: the original "
            "is kept",
        )
        record.update(winner="original", variation_pct=0.0, kept_original=True)
        record["message"] = (
            f"no candidate beats the original ({base_measure:.4g} m; best "
            f"{candidates[best]['objective']} "
            f"{candidates[best]['nonuniformity_rms']:.4g} m): the original design is kept"
        )
    else:
        others = ", ".join(f"{c['objective']} {c['nonuniformity_rms']:.4g} m" for c in candidates)
        record["message"] = (
            f"{candidates[best]['objective']} wins: steady non-uniformity {base_measure:.4g} -> "
            f"{candidates[best]['nonuniformity_rms']:.4g} m ({gain:+.1f} %; candidates: {others})"
        )
    return chosen, record


def distance_rows(results: dict, limits: dict) -> list:
    """Each method's steady non-uniformity and non-imposed errors against the limit.

    Parameters
    ----------
    results : dict
        method -> (original, modified) :class:`SolveResult`.
    limits : dict
        ``"original"`` and ``"modified"`` -> ``limit_nonuniformity`` [m].

    Returns
    -------
    list of dict
        Per successful solve: method, design, non-uniformity, limit, their ratio and the
        non-imposed coordinates' steady error RMS.
    """
    rows = []
    for method, pair in results.items():
        for which, res in zip(("original", "modified"), pair, strict=True):
            if not res.success:
                continue
            st = res.steady
            rows.append(
                {
                    "method": method,
                    "design": which,
                    "nonuniformity_rms": st["nonuniformity_rms"],
                    "limit": limits[which],
                    "ratio_to_limit": st["nonuniformity_rms"] / limits[which],
                    "non_imposed_rms": {
                        k: v for k, v in st["errors_rms"].items() if k not in res.design.outputs
                    },
                }
            )
    return rows


def _half(design: FeederDesign, methods=(), limit: float | None = None, cache=None, starts=None):
    """One design's causal inversion, uniformity limit (``limit`` when the DSM's selection
    already measured it) and yardstick runs (the modified design's half may run beside the
    original's, ``run_study``'s ``spawn``).  ``cache``: the redefinition's
    (``redefinition.RedefinitionCache``); ``starts``: the redefinition's ``spawn``."""
    return (
        solve(design, cache=cache, spawn=starts),
        limit_nonuniformity(design) if limit is None else limit,
        {m: solve(design, method=m) for m in methods if m != "causal"},
    )


def _cached_half(cache, design, methods, limit, starts=None):
    """``_half`` with ``cache``, run through ``spawn``: also the cache entries it added, which
    the parent stores (a forked child's cache is a copy)."""
    held = cache.keys()
    return _half(design, methods, limit, cache=cache, starts=starts), cache.entries(exclude=held)


def _with_cache(cache) -> dict:
    """``_half``'s cache keyword, only when there is a cache."""
    return {} if cache is None else {"cache": cache}


def run_study(
    design: FeederDesign,
    *,
    callback=None,
    methods=("causal",),
    spawn=None,
    cache=None,
    modification=None,
    starts_spawn=None,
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
    spawn : callable, optional
        ``spawn(fn, *args) -> handle``, ``handle.result()`` returning ``fn(*args)``: the two
        designs are independent once the DSM is done, and the modified design's half runs
        through it while this process solves the original (same code, same inputs, so the
        same numbers as the sequential run; a test checks it).  None: one after the other.
    cache : RedefinitionCache, optional
        Serves and keeps both designs' redefinitions (a study seen again re-solves neither);
        each design warm-starts from its own previous one (the last study's original or
        modified), so the sequential and the spawned runs stay the same.
    starts_spawn : callable, optional
        The modified design's redefinition ``spawn`` in the helper (its starts two at a time,
        e.g. ``forking.when_parent_idle``); the helper's handle is told when this process has
        solved the original (``handle.parent_idle()``, when it has one).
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
    >>> from workbench.modelfile import load_model
    >>> st = run_study(load_model("models/paper-feeder.toml"))
    >>> rows = {r["key"]: r for r in st.table2}
    >>> bool(rows["max_e_yt"]["variation_pct"] < -40)  # Table 2: the tray more uniform
    True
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
    lim_o = selection["original_limit"]
    lim_m = (
        lim_o
        if selection["kept_original"]
        else next(
            c["limit"] for c in selection["candidates"] if c["objective"] == selection["winner"]
        )
    )
    cache_o = cache_m = cache
    helper = None
    if spawn is not None:
        helper = (
            spawn(_half, dsm.design, methods, lim_m, None, starts_spawn)
            if cache is None
            else spawn(_cached_half, cache_m, dsm.design, methods, lim_m, starts_spawn)
        )
    try:
        original, limit_o, others_o = _half(design, methods, lim_o, **_with_cache(cache_o))
    except BaseException:
        if helper is not None and hasattr(helper, "cancel"):
            helper.cancel()  # reaps a child that would otherwise compute for nobody
        raise
    if helper is not None and hasattr(helper, "parent_idle"):
        helper.parent_idle()  # this process only waits now: its core is the helper's
    if helper is None:
        half = _half(dsm.design, methods, lim_m, **_with_cache(cache_m))
    elif cache is None:
        half = helper.result()
    else:
        half, added = helper.result()
        cache_m.absorb(added)
    modified, limit_m, others_m = half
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


def _design_key(design: FeederDesign) -> str:
    """Content hash of a design (its dataclasses' repr: every float exactly)."""
    import hashlib

    return hashlib.sha256(repr(design).encode()).hexdigest()


def cached_selection(design: FeederDesign, cache=None, callback=None, spawn=None):
    """``select_modification(design)``, kept in ``cache`` (a ``RedefinitionCache``'s
    ``get_selection``/``put_selection``, by the design's content; a ``RedefinitionStore`` keeps
    them on disk too): the DSM has no warm start, so a design seen again (a study run twice,
    the trade-off's unbounded row after the study, another process) has the same modification
    without computing it again."""
    if not hasattr(cache, "get_selection"):
        return select_modification(design, callback=callback, spawn=spawn)
    key = _design_key(design)
    hit = cache.get_selection(key)
    if hit is None:
        hit = select_modification(design, callback=callback, spawn=spawn)
        cache.put_selection(key, hit)
    return hit


def _select_pair(designs, i, chosen, spawn, cache=None) -> None:
    """``chosen[i]`` and, through ``spawn`` beside it, ``chosen[i + 1]``: the DSM of each
    bound depends on its design alone (not on the redefinitions' cache), so the next one can
    run on the other core; the same code on the same inputs, so the sequential numbers."""
    kept = hasattr(cache, "get_selection")

    def seen(d):
        return kept and cache.has_selection(_design_key(d))

    helper = None
    if spawn and i + 1 < len(designs) and not seen(designs[i + 1]) and not seen(designs[i]):
        helper = spawn(select_modification, designs[i + 1])
    try:
        chosen[i] = cached_selection(designs[i], cache)
    except BaseException:
        if helper is not None and hasattr(helper, "cancel"):
            helper.cancel()
        raise
    if helper is not None:
        chosen[i + 1] = helper.result()
        if kept:
            cache.put_selection(_design_key(designs[i + 1]), chosen[i + 1])


def floor_tradeoff(
    design: FeederDesign, ratios, *, callback=None, spawn=None, cache=None, starts_spawn=None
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
        ``callback(i, ratio, study)`` after each study.
    spawn, starts_spawn : callable, optional
        Passed to ``run_study``; ``spawn`` also computes the next bound's DSM beside this one's.
    cache : RedefinitionCache, optional
        The redefinitions' (``run_study``); the original design is the same for every bound,
        so it is solved once.

    Returns
    -------
    list of dict
        One row per bound.
    """
    bounded = [
        design.with_floor_ratio(r) for r in ratios
    ]  # every bound checked before the first study
    rows = []
    chosen = [None] * len(bounded)  # select_modification of each bound, two at a time
    for i, (r, d) in enumerate(zip(ratios, bounded, strict=True)):
        if chosen[i] is None:
            _select_pair(bounded, i, chosen, spawn, cache)
        st = run_study(
            d, spawn=spawn, cache=cache, modification=chosen[i], starts_spawn=starts_spawn
        )
        chosen[i] = None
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
                "floor_ratio": t2["floor_e_eta"]["modified"] / t2["floor_e_eta"]["original"],
                "dsm_cost": st.dsm.cost_final,
                "variation_pct": {k: t2[k]["variation_pct"] for k in TRADEOFF_KEYS},
                "imposed_rms": {o: st.modified.metrics.errors[o]["rms"] for o in design.outputs},
                "p": {n: float(v) for n, v in zip(st.dsm.names, st.dsm.p, strict=True)},
                "seconds": st.seconds,
            }
        )
    return rows
