"""The yardstick methods, each verified like the causal chain (SPEC §5, §7).

* ``periodic``: the exact periodic inverse (``periodic.periodic_inverse_forces``, Eq. 1 in
  the frequency domain at s = j k w_F), ramped in from rest;
* ``uniform``: the best-uniformity forces (``periodic.best_uniformity_forces``), ramped in,
  with the trade-off of non-uniformity against force along the penalty mu;
* ``optimal``: the least-squares forces from rest (``optimal.optimal_forces``).

Each method makes forces on the run's grid; the forward simulation of Eq. 1 from rest then
verifies them, with the same metrics as the causal chain (``verification``).  ``METHODS``
maps each name to its forces; ``pipeline.solving`` is the entry point.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..inverse.inversion import Inversion
from ..inverse.simulation import SimulationResult, simulate
from ..model.assembly import MechanicalSystem
from ..model.design import FeederDesign
from ..model.reference import Reference
from ..yardsticks.optimal import optimal_forces, phasors_of_last_period
from ..yardsticks.periodic import (
    HarmonicForces,
    best_uniformity_forces,
    harmonics_for_tolerance,
    periodic_inverse_forces,
    ramp,
    synthesize,
    tradeoff_curve,
)
from .verification import (
    SolveResult,
    last_period_check,
    steady_from_errors,
    steady_state_figures,
    verified_figures,
)

__all__ = ["METHODS", "YardstickForces", "solve_yardstick"]


@dataclass(frozen=True)
class YardstickForces:
    """What a yardstick method hands the verification.

    ``f`` the forces from rest on the run's grid [len(t) x N_A], ``z_planned`` the motion they
    plan (None when they plan none), ``harmonic`` the periodic forces they ramp in (None for
    the optimal ones), ``message`` what was done, and ``steady(sim, desired)`` the last-period
    check and the steady figures of the verification run.
    """

    f: np.ndarray
    z_planned: np.ndarray | None
    harmonic: HarmonicForces | None
    message: str
    steady: Callable[[SimulationResult, dict], tuple[dict, dict]]


def _uniform_mu(system: MechanicalSystem, design: FeederDesign, ref: Reference, K: int) -> float:
    """The force penalty: the setting, or the smallest one that meets the force RMS bound."""
    ys = design.yardsticks
    if ys.force_rms_bound is None:
        return ys.force_penalty

    def peak(mu):
        hf = best_uniformity_forces(system, design, K, mu, ys.rotation_length, ref=ref)
        return float(hf.force_rms().max())

    if peak(ys.force_penalty) <= ys.force_rms_bound:
        return ys.force_penalty
    lo, hi = -30.0, -30.0
    while peak(10**hi) > ys.force_rms_bound:
        lo, hi = hi, hi + 2.0
        if hi > 10:
            raise ValueError("yardsticks.force_rms_bound: no force penalty meets it")
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if peak(10**mid) > ys.force_rms_bound else (lo, mid)
    return 10**hi


def _ramped(
    method: str,
    hf: HarmonicForces,
    system: MechanicalSystem,
    design: FeederDesign,
    ref: Reference,
    t: np.ndarray,
    K: int,
) -> YardstickForces:
    """Periodic forces ``hf`` from rest: the reference's own soft start ramps the motion, and
    the forces with it; without one, the forces of the periodic motion are ramped in over
    ``yardsticks.ramp_periods``."""
    ys = design.yardsticks
    env = ref.envelope(t)[0] if ref.soft_start > 0 else ramp(t, ys.ramp_periods * ref.period)
    f = env[:, None] * synthesize(hf, ref.omega, t)
    zplan = synthesize(replace(hf, f=hf.z), ref.omega, t)
    if ref.soft_start > 0:
        zplan = env[:, None] * zplan

    def steady(sim, desired):
        E = ref.phasors(design.outputs, hf.orders)
        last = last_period_check(
            system,
            design.outputs,
            ref,
            sim,
            desired,
            hf.orders,
            E - hf.z @ system.selection(design.outputs).T,
        )
        return last, steady_state_figures(system, design, ref, hf.orders, hf.z)

    ramp_in = design.reference.soft_start_periods if ref.soft_start > 0 else ys.ramp_periods
    message = (
        f"{method}: {K} harmonics (tail below {ys.tolerance:g}), ramp-in over {ramp_in:g} periods"
    )
    return YardstickForces(f, zplan, hf, message, steady)


def periodic_forces(system, design, ref, t, K) -> YardstickForces:
    """The exact periodic inverse over harmonics 0..K, ramped in from rest.

    Parameters
    ----------
    system : MechanicalSystem
        The assembly (Eq. 1).
    design : FeederDesign
        The design (outputs, ``yardsticks``).
    ref : Reference
        Its reference.
    t : ndarray
        The run's time grid [s].
    K : int
        The highest harmonic (``yardsticks.harmonics_for_tolerance``).

    Returns
    -------
    YardstickForces
    """
    hf = periodic_inverse_forces(system, design, K, ref=ref)
    return _ramped("periodic", hf, system, design, ref, t, K)


def uniform_forces(system, design, ref, t, K) -> YardstickForces:
    """The best-uniformity forces over harmonics 0..K (penalty ``_uniform_mu``), ramped in.

    Parameters
    ----------
    system : MechanicalSystem
        The assembly (Eq. 1).
    design : FeederDesign
        The design (coordinates of interest, ``yardsticks``).
    ref : Reference
        Its reference.
    t : ndarray
        The run's time grid [s].
    K : int
        The highest harmonic.

    Returns
    -------
    YardstickForces
        With the trade-off curve along mu in the steady figures.

    Raises
    ------
    ValueError
        No force penalty meets ``yardsticks.force_rms_bound``.
    """
    ys = design.yardsticks
    mu = _uniform_mu(system, design, ref, K)
    hf = best_uniformity_forces(system, design, K, mu, ys.rotation_length, ref=ref)
    ramped = _ramped("uniform", hf, system, design, ref, t, K)

    def steady(sim, desired):
        last, figures = ramped.steady(sim, desired)
        # the trade-off of non-uniformity against force RMS along the penalty mu [m^2/N^2]
        figures["tradeoff"] = tradeoff_curve(
            system,
            design,
            min(K, 60),
            [0.0, *np.logspace(-20, -10, 11)],
            ys.rotation_length,
            ref=ref,
        )
        return last, figures

    return replace(ramped, message=f"{ramped.message}, force penalty {hf.mu:.3g}", steady=steady)


def least_squares_forces(system, design, ref, t, K) -> YardstickForces:
    """The least-squares forces from rest (``optimal.optimal_forces``).

    Scaled by the periodic inverse's force RMS; not periodic, so the steady figures are the
    Fourier series of the last period's errors.

    Parameters
    ----------
    system : MechanicalSystem
        The assembly (Eq. 1).
    design : FeederDesign
        The design (outputs, ``yardsticks``, ``simulation.duration``).
    ref : Reference
        Its reference.
    t : ndarray
        The run's time grid [s].
    K : int
        The harmonics of the steady figures.

    Returns
    -------
    YardstickForces
    """
    ys = design.yardsticks
    sim = design.simulation
    periodic = periodic_inverse_forces(system, design, K, ref=ref)
    scale = float(np.sqrt(np.mean(periodic.force_rms() ** 2)))
    of = optimal_forces(
        system,
        design.outputs,
        lambda tt: ref.desired(design.outputs, tt)[0],
        sim.duration,
        ref.period,
        knot_spacing=ys.knot_spacing,
        force_weight=ys.optimal_force_weight,
        force_scale=scale,
        weights=None if ys.output_tolerances is None else 1.0 / np.asarray(ys.output_tolerances),
        force_bound=ys.force_bound,
    )

    def steady(simres, desired):
        orders = np.arange(K + 1)
        labs = list(dict.fromkeys(list(design.outputs) + list(design.interest)))
        err = np.stack([desired[lab] - simres.z[:, system.index(lab)] for lab in labs], axis=1)
        e_last = phasors_of_last_period(t, err, ref.omega, orders)
        last = last_period_check(
            system, design.outputs, ref, simres, desired, orders, e_last[:, : len(design.outputs)]
        )
        return last, steady_from_errors(design, labs, orders, e_last)

    message = (
        f"optimal: least-squares forces from rest on knots every {ys.knot_spacing:g} s over "
        f"{of.horizon:.4g} s, force weight {ys.optimal_force_weight:g}"
        + (
            ""
            if ys.force_bound is None
            else f", forces within {ys.force_bound:g} N ({of.on_bound} knot values on the bound)"
        )
        + (
            ""
            if ys.output_tolerances is None
            else ", output tolerances "
            + ", ".join(
                f"{o} {v:g}" for o, v in zip(design.outputs, ys.output_tolerances, strict=True)
            )
        )
    )
    return YardstickForces(of.at(t), None, None, message, steady)


METHODS = {
    "periodic": periodic_forces,
    "uniform": uniform_forces,
    "optimal": least_squares_forces,
}


def solve_yardstick(
    design: FeederDesign,
    system: MechanicalSystem,
    ref: Reference,
    method: str,
    integrator: str,
    *,
    started: float | None = None,
) -> SolveResult:
    """A yardstick's forces from rest, verified by the forward simulation of Eq. 1.

    Parameters
    ----------
    design : FeederDesign
        The design (outputs, coordinates of interest, ``yardsticks`` and ``simulation``).
    system : MechanicalSystem
        Its assembly (Eq. 1).
    ref : Reference
        Its reference eta_des (SPEC §2).
    method : str
        ``"periodic"``, ``"uniform"`` or ``"optimal"`` (``METHODS``).
    integrator : str
        The verification's integrator, ``"exact"`` or ``"rk4"``.

    started : float, optional
        ``time.perf_counter()`` when the solve began (the assembly counts in ``total_s``).

    Returns
    -------
    SolveResult
        The forces (``inversion``, no internal coordinates), the verification run, the
        Table-2 metrics, the floor, the last-period check and the steady figures (for the
        ramped-in ones the periodic forces in ``harmonic_forces``); ``success`` False with
        the reason when the forces cannot be made.
    """
    t0 = time.perf_counter() if started is None else started
    sim = design.simulation
    ys = design.yardsticks
    timings = {}
    K = harmonics_for_tolerance(ref, ys.tolerance)
    t = np.arange(sim.steps + 1) * sim.ts
    t1 = time.perf_counter()
    try:
        forces = METHODS[method](system, design, ref, t, K)
    except (np.linalg.LinAlgError, ValueError) as exc:
        return SolveResult(
            design=design,
            success=False,
            message=f"{method} forces: {exc}",
            system=system,
            reference=ref,
            timings=timings,
            method=method,
        )
    f = forces.f
    timings["inversion_s"] = time.perf_counter() - t1
    inversion = Inversion(t=t, f=f, q_U=None, q_A=None, z_planned=forces.z_planned)
    t2 = time.perf_counter()
    simres = simulate(system, f, sim.ts, integrator=integrator, hold=sim.hold)
    timings["simulation_s"] = time.perf_counter() - t2
    figures = verified_figures(design, system, ref, simres, f)
    last, steady = forces.steady(simres, figures["desired"])
    timings["total_s"] = time.perf_counter() - t0
    return SolveResult(
        design=design,
        success=bool(np.all(np.isfinite(f)) and np.all(np.isfinite(simres.z))),
        message=forces.message,
        system=system,
        reference=ref,
        inversion=inversion,
        simulation=simres,
        last_period=last,
        timings=timings,
        method=method,
        steady=steady,
        harmonic_forces=forces.harmonic,
        **figures,
    )
