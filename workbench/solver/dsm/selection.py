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
from .modification import structural_modification

__all__ = ["select_modification"]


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
