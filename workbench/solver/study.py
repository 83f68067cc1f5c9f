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
from threadpoolctl import threadpool_limits

from .assembly import assemble
from .design import DesignError, FeederDesign
from .dsm import DSMResult, structural_modification
from .forking import Forked, can_fork
from .metrics import variation
from .pipeline import METHODS, SolveResult, solve, steady_state_figures
from .reference import Reference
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
    """Rows of Table 1: parameter, original value, bounds (absolute), modified, the paper's."""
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
    """Rows of Table 2 (and forces): original, modified, variation [%], and a publication's
    figures for the rows it has (``published``: key -> (original, modified); by default the
    design's ``published_table2`` from its model file)."""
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


def limit_nonuniformity(design: FeederDesign) -> float:
    """Steady-state non-uniformity [m] of the best-uniformity forces (no force penalty)."""
    system = assemble(design)
    ys = design.yardsticks
    K = harmonics_for_tolerance(Reference(design.reference), ys.tolerance)
    hf = best_uniformity_forces(system, design, K, 0.0, ys.rotation_length)
    return steady_state_figures(system, design, hf.orders, hf.z)["nonuniformity_rms"]


def periodic_nonuniformity(design: FeederDesign) -> float:
    """Steady-state non-uniformity [m] of the exact periodic inverse: what the causal chain
    settles on when its imposed outputs track (the measure that ranks DSM candidates)."""
    system = assemble(design)
    K = harmonics_for_tolerance(Reference(design.reference), design.yardsticks.tolerance)
    hf = periodic_inverse_forces(system, design, K)
    return steady_state_figures(system, design, hf.orders, hf.z)["nonuniformity_rms"]


def select_modification(design: FeederDesign, *, callback=None) -> tuple[DSMResult, dict]:
    """The DSM's candidates, measured by the steady uniformity they give, the best one kept.

    Eq. 21 is a proxy: it sees the undamped harmonic residuals, not the tray's motion, and
    on a feeder other than the paper's its optimum can leave the tray less uniform.  So the
    study tries the objectives it has (the model's own, then the other of "eq21" and
    "uniformity"), measures each candidate and the original by the steady non-uniformity of
    the exact periodic inverse (``periodic_nonuniformity``; beside it the best-uniformity
    limit, ``limit_nonuniformity``) and keeps the best.  If none beats the original, the
    original is kept (p = 0) and the record says so.
    """
    from dataclasses import replace

    from .dsm import _modified

    own = design.dsm.objective
    objectives = (own, *[o for o in ("eq21", "uniformity") if o != own])
    base_measure, base_limit = periodic_nonuniformity(design), limit_nonuniformity(design)
    candidates, results = [], []
    for i, obj in enumerate(objectives):
        d = design if obj == own else replace(design, dsm=replace(design.dsm, objective=obj))
        res = structural_modification(d, callback=callback if i == 0 else None)
        results.append(res)
        candidates.append(
            {
                "objective": obj,
                "nonuniformity_rms": periodic_nonuniformity(res.design),
                "limit": limit_nonuniformity(res.design),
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
            **_modified(design, zero),
            message="no DSM candidate makes the tray more uniform than the original: the original is kept",
        )
        record.update(winner="original", variation_pct=0.0, kept_original=True)
        record["message"] = (
            f"no candidate beats the original ({base_measure:.4g} m; best {candidates[best]['objective']} "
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
    """Each method's steady non-uniformity and non-imposed errors against the limit."""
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


def _half(design: FeederDesign, methods=(), limit: float | None = None, cache=None):
    """One design's causal inversion, uniformity limit (``limit`` when the DSM's selection
    already measured it) and yardstick runs (the modified design's half runs in a forked
    process).  ``cache``: the redefinition's (``redefinition.RedefinitionCache``)."""
    return (
        solve(design, cache=cache),
        limit_nonuniformity(design) if limit is None else limit,
        {m: solve(design, method=m) for m in methods if m != "causal"},
    )


def _cached_half(cache, *args):
    """``_half`` with ``cache`` in a forked helper: also the cache entries it added, which
    the parent stores (the child's cache is a copy)."""
    held = cache.keys()
    return _half(*args, cache=cache), cache.entries(exclude=held)


def _with_cache(cache) -> dict:
    """``_half``'s cache keyword, only when there is a cache."""
    return {} if cache is None else {"cache": cache}


def run_study(
    design: FeederDesign,
    *,
    callback=None,
    methods=("causal",),
    parallel: bool = True,
    cache=None,
) -> StudyResult:
    """DSM, then the causal inverse dynamics of the original and the modified design, and
    the yardstick ``methods`` ("periodic", "uniform", "optimal") beside it, each with its
    own Table 2.

    The two designs are independent once the DSM is done: with ``parallel`` the modified one
    is solved in a forked process while this one solves the original (same code, same
    inputs, so the same numbers as the sequential run; a test checks it).
    ``cache`` (a ``redefinition.RedefinitionCache``) serves and keeps both designs'
    redefinitions (a study seen again re-solves neither).
    """
    bad = set(methods) - set(METHODS)
    if bad:
        raise DesignError(
            "study.methods", f"unknown method(s) {', '.join(sorted(bad))}: use {', '.join(METHODS)}"
        )
    t0 = time.perf_counter()
    dsm, selection = select_modification(design, callback=callback)
    # two processes each with a multithreaded BLAS on two cores spin against each other
    # (measured: the study took 21.6 s instead of 1.1 s); these matrices gain nothing from
    # it, and one BLAS setting keeps the parallel and the sequential numbers the same
    # each design warm-starts from its own previous one (the last study's original or
    # modified), so the sequential and the parallel run stay the same
    cache_o = None if cache is None else cache.view("study original")
    cache_m = None if cache is None else cache.view("study modified")
    with threadpool_limits(1):
        lim_o = selection["original_limit"]
        lim_m = (
            lim_o
            if selection["kept_original"]
            else next(
                c["limit"] for c in selection["candidates"] if c["objective"] == selection["winner"]
            )
        )
        helper = None
        if parallel and can_fork():
            helper = (
                Forked(_half, dsm.design, methods, lim_m)
                if cache is None
                else Forked(_cached_half, cache_m, dsm.design, methods, lim_m)
            )
        try:
            original, limit_o, others_o = _half(design, methods, lim_o, **_with_cache(cache_o))
        finally:
            half = helper.result() if helper is not None else None  # always reaps the child
        if half is not None and cache is not None:
            half, added = half
            cache_m.absorb(added)
        # no helper, or it died (killed, out of memory) or failed: solve the modified design here
        modified, limit_m, others_m = (
            half if half is not None else _half(dsm.design, methods, lim_m, **_with_cache(cache_m))
        )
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
                f"; WARNING: with the causal chain the modified design is less uniform in steady state "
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


def floor_tradeoff(design: FeederDesign, ratios, *, callback=None, cache=None) -> list:
    """The study for each bound on the modified design's NMP floor (``dsm.max_floor_ratio``;
    ``None`` is the unbounded objective): what the tray's uniformity gains against what the
    imposed outputs lose.  Per bound: the floor ratio reached, the DSM cost, the percent
    variation of the Table-2 rows in ``TRADEOFF_KEYS`` and the modified design's imposed
    error RMS per output.  ``cache``: the redefinitions' (``run_study``); the original
    design is the same for every bound, so it is solved once."""
    bounded = [
        design.with_floor_ratio(r) for r in ratios
    ]  # every bound checked before the first study
    rows = []
    for i, (r, d) in enumerate(zip(ratios, bounded, strict=True)):
        st = run_study(d, cache=cache)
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
