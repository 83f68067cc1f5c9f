"""The choice of the modification among candidates (Eqs. 21-23): by the steady non-uniformity."""

from __future__ import annotations

import numpy as np

from ..model.assembly import MechanicalSystem, assemble
from ..model.content import content_hash
from ..model.design import FeederDesign
from ..model.reference import Reference
from ..pipeline.executor import Spawn
from ..pipeline.verification import steady_state_figures
from ..yardsticks.periodic import (
    best_uniformity_forces,
    harmonics_for_tolerance,
    periodic_inverse_forces,
)
from .homotopy import DSMResult, modified_design
from .modification import objective_optima, refined_modification, structural_modification

__all__ = ["select_modification", "select_modifications"]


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
    return _measured(structural_modification(design, callback=callback), ref)


def _measured(res: DSMResult, ref: Reference):
    """``res``, the uniformity its modified design gives and that design's limit."""
    # the modified design: its own assembly, the same reference settings
    measure, limit = _uniformity_measures(res.design, assemble(res.design), ref)
    return res, measure, limit


def _objective_designs(design: FeederDesign) -> list:
    """``design`` for each objective the selection tries: its own, then the other of "eq21"
    and "uniformity"."""
    from dataclasses import replace

    own = design.dsm.objective
    return [design] + [
        replace(design, dsm=replace(design.dsm, objective=o))
        for o in ("eq21", "uniformity")
        if o != own
    ]


def select_modification(
    design: FeederDesign, *, callback=None, spawn: Spawn | None = None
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
    spawn : Spawn, optional
        ``spawn(fn, *args) -> Handle`` (``pipeline.executor``): the other objectives run
        through it while this process runs the first (independent; the same numbers as one
        after the other).

    Returns
    -------
    dsm : DSMResult
        The chosen modification (Eqs. 21-23).
    record : dict
        The measures of the original and of every candidate, the winner and why.
    """
    system, ref = assemble(design), Reference(design.reference)
    base = _uniformity_measures(design, system, ref)
    designs = _objective_designs(design)
    helpers = [spawn(_candidate, d, ref) for d in designs[1:]] if spawn is not None else []
    try:
        first = _candidate(designs[0], ref, callback)
    except BaseException:
        for h in helpers:
            h.cancel()
        raise
    outcomes = [first] + [h.result() for h in helpers]
    outcomes += [_candidate(d, ref, None) for d in designs[len(outcomes) :]]
    return _chosen(design, system, designs, outcomes, base)


def _refined_tasks(optima, model, ref, tasks):
    """Each objective design of ``tasks`` refined from the shared optima and measured."""
    return [_measured(refined_modification(d, optima[d.dsm.objective], model), ref) for d in tasks]


def select_modifications(designs, *, spawn: Spawn | None = None) -> list:
    """``[select_modification(d) for d in designs]`` (the same numbers) for designs that differ
    only in their NMP floor bound (``dsm.max_floor_ratio``), as a trade-off's: the original's
    measures and each objective's optimum before the refinements (one homotopy) are shared,
    and through ``spawn`` half of the refinements run beside the other half.

    Raises
    ------
    ValueError
        ``designs`` differ in more than the floor bound.
    """
    if not designs:
        return []
    key = content_hash(designs[0].with_floor_ratio(None))
    if any(content_hash(d.with_floor_ratio(None)) != key for d in designs[1:]):
        raise ValueError("designs: they may differ only in dsm.max_floor_ratio")
    system, ref = assemble(designs[0]), Reference(designs[0].reference)
    base = _uniformity_measures(designs[0], system, ref)
    per_design = [_objective_designs(d) for d in designs]
    n_obj = len(per_design[0])
    optima, model = objective_optima(designs[0], [d.dsm.objective for d in per_design[0]])
    # objective by objective: the floor-bounded uniformity refinements, which weigh most, are
    # dealt in turn to the two processes
    order = [(i, k) for k in range(n_obj) for i in range(len(designs))]
    mine, theirs = order[0::2], order[1::2]
    helper = None
    if spawn is not None and theirs:
        helper = spawn(_refined_tasks, optima, model, ref, [per_design[i][k] for i, k in theirs])
    try:
        done = _refined_tasks(optima, model, ref, [per_design[i][k] for i, k in mine])
    except BaseException:
        if helper is not None:
            helper.cancel()
        raise
    if helper is not None:
        helper.parent_idle()
        done += helper.result()
    else:
        done += _refined_tasks(optima, model, ref, [per_design[i][k] for i, k in theirs])
    outcome = dict(zip(mine + theirs, done, strict=True))
    return [
        _chosen(d, system, ds, [outcome[(i, k)] for k in range(n_obj)], base)
        for i, (d, ds) in enumerate(zip(designs, per_design, strict=True))
    ]


def _chosen(design, system, designs, outcomes, base) -> tuple[DSMResult, dict]:
    """The best of the candidates ``outcomes`` (one per objective design in ``designs``)
    against the original's measures ``base``: ``select_modification``'s (dsm, record)."""
    from dataclasses import replace

    base_measure, base_limit = base
    candidates, results = [], []
    for d, (res, measure, limit) in zip(designs, outcomes, strict=True):
        results.append(res)
        candidates.append(
            {
                "objective": d.dsm.objective,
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


def cached_selection(design: FeederDesign, cache=None, callback=None, spawn: Spawn | None = None):
    """``select_modification(design)``, kept in ``cache`` (a ``RedefinitionCache``'s
    ``get_selection``/``put_selection``, by the design's content; a ``RedefinitionStore`` keeps
    them on disk too): the DSM has no warm start, so a design seen again (a study run twice,
    the trade-off's unbounded row after the study, another process) has the same modification
    without computing it again."""
    if not hasattr(cache, "get_selection"):
        return select_modification(design, callback=callback, spawn=spawn)
    key = content_hash(design)
    hit = cache.get_selection(key)
    if hit is None:
        hit = select_modification(design, callback=callback, spawn=spawn)
        cache.put_selection(key, hit)
    return hit
