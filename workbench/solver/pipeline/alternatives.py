"""The alternatives of the causal chain (Eqs. 8-9): assigned, relaxed bound, collocated, motion.

The redefinition goes the first of these ways that succeeds (``redefine``): the zero
assignment under the pole bound, the assignment under the integrator's bound when a set
bound cannot be met, the collocated output; its predicted steady error is then checked
(``steady_check``).  After the verification run, ``alternatives`` lists the other stabilizing
outputs the verification compares it with (``causal``, where the pick is made).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..inverse.frequency import harmonic_chain
from ..inverse.internal import internal_dynamics
from ..inverse.partition import SingularOutputError, output_map
from ..inverse.redefinition import (
    Redefinition,
    collocated_redefinition,
    output_redefinition,
)
from .plant import Plant

__all__ = [
    "Plant",
    "alternatives",
    "collocated",
    "last_period_relative",
    "redefine",
    "run_relative",
    "steady_check",
]


def redefine(
    plant: Plant,
    max_pole: float,
    derived_bound: float,
    plant_fastest: float = 0.0,
    *,
    cache=None,
    progress=None,
) -> Redefinition:
    """The output redefinition with its pole bound and fallbacks.

    1. The zero assignment (``output_redefinition``) with ``max_pole`` (the set bound, or
       the integrator's, ``integrator_pole_bound``).
    2. A set bound below the integrator's that cannot be met: the assignment again with the
       integrator's bound; the result says that the set bound was exceeded and by how much.
    3. Still none (mode "auto", ``fallback = "collocated"``): the collocated output
       (``collocated_redefinition``), driven by the exact periodic motion, with the bound
       raised to the feeder's own fastest pole if need be (that output's poles are those of
       the structure held at its actuators, no faster than the feeder's; the integrator follows
       the feeder already, and the pipeline's RK4 check still applies).
    A refusal remains only when the collocated output is not stabilizing either.
    """
    system, part, actual, ref, design = (
        plant.system,
        plant.part,
        plant.actual,
        plant.ref,
        plant.design,
    )
    rd = design.redefinition
    # the steady check's harmonics predicted with the redefinition's own, in one steady state
    check = _check_harmonics(plant) if rd.mode == "auto" else None

    def search(bound):
        return output_redefinition(
            system,
            part,
            actual,
            ref.omega,
            plant.gains,
            plant.samples.coefficients,
            rd,
            max_pole=bound,
            cache=cache,
            progress=progress,
            exact=plant.exact,
            check_harmonics=check,
        )

    set_bound = rd.max_pole is not None
    first = replace(search(max_pole), max_pole=max_pole, bound="set" if set_bound else "integrator")
    if rd.mode != "auto":
        return first
    relax = set_bound and derived_bound > max_pole
    relaxed_note = f"integrator (the set bound {max_pole:g} rad/s could not be met)"

    def assigned(_failed):
        return first

    def relaxed(failed):
        again = search(derived_bound)
        if not again.success:
            return again
        fastest = float(np.abs(again.stabilized_poles).max())
        note = (
            f"the set bound max_pole = {max_pole:g} rad/s could not be met ({failed.message}); "
            "solved with the "
            f"integrator's bound {derived_bound:.4g} rad/s: fastest pole {fastest:.4g} rad/s, "
            f"{fastest / max_pole:.3g} x the set bound"
        )
        return replace(
            again, message=f"{again.message}; {note}", max_pole=derived_bound, bound=relaxed_note
        )

    def collocated_output(failed):
        fb = collocated(
            plant,
            max(derived_bound if relax else max_pole, max_pole, 1.0001 * plant_fastest),
            f"the zero assignment failed ({failed.message})",
        )
        return replace(
            fb,
            evaluations=failed.evaluations,
            seconds=fb.seconds + failed.seconds,
            bound=relaxed_note if relax else "set",
            zeros=failed.zeros,
        )

    # the ways, in order, each with the bound its steady check takes (None: none); a way is
    # built only when the ones before it failed, and the first that succeeds is the pick
    ways = [(assigned, max(max_pole, 1.0001 * plant_fastest))]
    if relax:
        ways.append((relaxed, max(derived_bound, 1.0001 * plant_fastest)))
    if rd.fallback == "collocated":
        ways.append((collocated_output, None))
    red = None
    for build, steady_bound in ways:
        red = build(red)
        if red.success:
            return red if steady_bound is None else steady_check(red, plant, steady_bound)
    return red


def collocated(plant: Plant, bound: float, reason: str) -> Redefinition:
    """``collocated_redefinition`` with the design's reference and redefinition settings."""
    design, ref = plant.design, plant.ref
    rd = design.redefinition
    return collocated_redefinition(
        plant.system,
        plant.part,
        plant.actual,
        ref.omega,
        plant.gains,
        plant.samples.coefficients[: rd.harmonics + 1],
        sigma=rd.sigma,
        max_pole=bound,
        harmonics=rd.harmonics,
        reason=reason,
        exact=plant.exact,
    )


def alternatives(plant: Plant, red: Redefinition, fig, bound: float) -> list[Redefinition]:
    """Other stabilizing fictitious outputs for the verification to compare with ``red``
    (whose run gave ``fig`` = last-period and whole-run relative errors), all driven by the
    exact periodic motion (``drive = "motion"``: exact in steady state for any stable map):
    the assigned map over every harmonic the yardsticks carry (when ``red`` follows fewer, or
    is driven by the outputs) and the collocated output."""
    system, part, actual, ref, design = (
        plant.system,
        plant.part,
        plant.actual,
        plant.ref,
        plant.design,
    )
    rd = design.redefinition
    out = []
    search_map = (
        red.S_tilde
        if red.drive == "outputs" or (red.drive_harmonics is not None and not red.fallback)
        else None
    )
    if search_map is not None:
        try:
            fmap = output_map(part, search_map, what="fictitious output")
            idyn = internal_dynamics(part, fmap)
        except (SingularOutputError, np.linalg.LinAlgError):
            idyn = None
        if (
            idyn is not None
            and idyn.regular
            and idyn.poles.size
            and idyn.poles.real.max() < 0
            and np.abs(idyn.poles).max() <= bound
        ):
            p = idyn.poles
            orders = np.arange(rd.harmonics + 1)
            cand = replace(
                red,
                S_tilde=np.asarray(search_map),
                fictitious_map=fmap,
                internal=idyn,
                drive="motion",
                drive_harmonics=None,
                orders=orders,
                fallback="the verification",
                message=(
                    "the assigned fictitious output driven by the exact periodic motion over "
                    "every harmonic the yardsticks carry (eta~_des = S~ z*(t)) after the "
                    "verification "
                    f"({100 * fig[0].max():.3g} % over the last period, "
                    f"{100 * fig[1].max():.3g} % over the run): max real part "
                    f"{p.real.max():.4g} 1/s (margin "
                    f"-{rd.sigma:g}), max |pole| {np.abs(p).max():.4g} rad/s"
                ),
            )
            chain = harmonic_chain(system, part, actual, cand, ref.omega, orders, plant.E[orders])
            out.append(
                replace(
                    cand,
                    predicted_error=chain.error,
                    predicted_rms=chain.rms,
                    steady_s=chain.s,
                    steady_z=chain.z,
                    check_harmonics=None,
                    check_rms=None,
                    seconds=0.0,
                )
            )
    if red.S_tilde.shape != system.B.T.shape or not np.array_equal(red.S_tilde, system.B.T):
        fb = collocated(
            plant,
            bound,
            f"the verification ({100 * fig[0].max():.3g} % over the last period, "
            f"{100 * fig[1].max():.3g} % over the run)",
        )
        if fb.success:
            out.append(fb)
    return out


def last_period_relative(t, desired, achieved, period: float) -> np.ndarray:
    """Error RMS over the last period of each column, relative to the desired RMS there."""
    # the grid ascends: the last period is a tail of rows, read in place
    i = int(np.searchsorted(t, t[-1] - period + 1e-12, side="left"))
    e = desired[i:] - achieved[i:]
    return np.sqrt(np.mean(e**2, axis=0)) / np.maximum(
        np.sqrt(np.mean(desired[i:] ** 2, axis=0)), 1e-300
    )


def run_relative(t, desired, achieved, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``last_period_relative`` of each column over the last ``period`` and over the run."""
    return (
        last_period_relative(t, desired, achieved, period),
        last_period_relative(t, desired, achieved, t[-1] + 1.0),
    )


def _check_harmonics(plant: Plant) -> int:
    """The harmonics of the steady check: all the yardsticks carry, at most 400."""
    return min(plant.samples.tolerance_harmonics, 400)


def steady_check(red: Redefinition, plant: Plant, bound: float) -> Redefinition:
    """``red``, or when ``red`` predicts a steady error RMS above
    ``redefinition.steady_tolerance`` of an imposed output's desired RMS: the same output
    driven by the exact motion over every harmonic the yardsticks carry (for an assigned
    output that follows fewer), else the collocated fallback (exact in steady state, when
    admissible)."""
    system, part, actual, ref, design = (
        plant.system,
        plant.part,
        plant.actual,
        plant.ref,
        plant.design,
    )
    rd = design.redefinition
    if red.drive == "motion" and red.drive_harmonics is None:
        return red
    if rd.fallback != "collocated" and red.drive != "motion":
        return red
    # the steady state over all the harmonics the yardsticks carry, not only the redefinition's
    # ``harmonics`` (the error of a candidate often sits in the higher ones)
    K = _check_harmonics(plant)
    orders = np.arange(K + 1)
    E = plant.E[orders]
    if red.check_harmonics == K and red.check_rms is not None:
        rms = red.check_rms  # predicted with the redefinition
    else:
        rms = harmonic_chain(system, part, actual, red, ref.omega, orders, E).rms
    kw = np.where(orders == 0, 1.0, 0.5)[:, None]
    desired_rms = np.sqrt(np.sum(kw * np.abs(E) ** 2, axis=0))
    rel = rms / np.maximum(desired_rms, 1e-300)
    if not np.all(np.isfinite(rel)) or rel.max() <= rd.steady_tolerance:
        return red
    worst = int(np.argmax(rel))
    why = (
        f"the assigned output predicts (over {len(orders) - 1} harmonics) a steady error RMS of "
        f"{100 * rel[worst]:.3g} % of {design.outputs[worst]}'s desired RMS "
        f"(steady_tolerance {100 * rd.steady_tolerance:g} %)"
    )
    if red.drive == "motion":
        # the prediction at ``orders`` stands (none beyond the old drive's), the old check not
        return replace(
            red,
            drive_harmonics=None,
            check_harmonics=None,
            check_rms=None,
            message=f"{red.message}; followed over all {len(orders) - 1} harmonics: {why} "
            f"with {red.drive_harmonics}",
        )
    fb = collocated(plant, bound, why)
    if not fb.success:
        return replace(
            red,
            message=f"{red.message}; {why}, and the collocated fallback is not admissible: "
            f"{fb.message}",
        )
    return replace(
        fb,
        evaluations=red.evaluations,
        seconds=fb.seconds + red.seconds,
        bound=red.bound,
        zeros=red.zeros,
    )
