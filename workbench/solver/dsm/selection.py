"""The choice of the modification among candidates (Eqs. 21-23): by the steady non-uniformity."""

from __future__ import annotations

from dataclasses import dataclass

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
from .damped import DampedModel
from .homotopy import DSMResult, modified_design
from .modification import objective_optima, refined_modification, structural_modification

__all__ = ["SharedSelection", "select_modification", "select_shared", "shared_selection"]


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


@dataclass(frozen=True)
class SharedSelection:
    """What ``select_modification`` computes alike for designs that differ only in their NMP
    floor bound (a trade-off's): the original's assembly, reference and measures, each
    objective's optimum before the refinements (one homotopy) and the damped model."""

    key: str  # the content hash of the designs without their floor bound
    system: MechanicalSystem
    ref: Reference
    base: tuple  # the original's (periodic_nonuniformity, limit_nonuniformity)
    optima: dict
    model: DampedModel


def shared_selection(design: FeederDesign) -> SharedSelection:
    """The ``SharedSelection`` of ``design`` and of every design that differs from it only in
    ``dsm.max_floor_ratio``."""
    system, ref = assemble(design), Reference(design.reference)
    base = _uniformity_measures(design, system, ref)
    optima, model = objective_optima(design, [d.dsm.objective for d in _objective_designs(design)])
    return SharedSelection(
        content_hash(design.with_floor_ratio(None)), system, ref, base, optima, model
    )


def select_shared(shared: SharedSelection, design: FeederDesign) -> tuple[DSMResult, dict]:
    """``select_modification(design)``, the same numbers, from the ``shared_selection`` of a
    design that differs from it only in its floor bound: only the refinements and the
    candidates' measures are its own.

    Raises
    ------
    ValueError
        ``design`` differs from the shared one in more than the floor bound.
    """
    if content_hash(design.with_floor_ratio(None)) != shared.key:
        raise ValueError("design: it may differ from the shared one only in dsm.max_floor_ratio")
    designs = _objective_designs(design)
    outcomes = [
        _measured(refined_modification(d, shared.optima[d.dsm.objective], shared.model), shared.ref)
        for d in designs
    ]
    return _chosen(design, shared.system, designs, outcomes, shared.base)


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
    if cache is None:  # (an empty cache is falsy)
        return select_modification(design, callback=callback, spawn=spawn)
    key = content_hash(design)
    hit = cache.get_selection(key)
    if hit is None:
        hit = select_modification(design, callback=callback, spawn=spawn)
        cache.put_selection(key, hit)
    return hit
