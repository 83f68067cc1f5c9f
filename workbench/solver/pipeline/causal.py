"""The causal chain for one design (SPEC §3-4, Fig. 2 of the paper).

assembly (Eq. 1) -> QR partition (Eqs. 2-3) -> output map (Eq. 5) -> internal dynamics and
poles (Eq. 7) -> output redefinition (Eqs. 8-9, with its pole bound and fallbacks) -> causal
inversion (Eqs. 9, 6, 10) -> verification simulation (Eq. 1) -> metrics (Table 2,
``verification``) and the frequency-domain prediction of the steady state.

The plant (``alternatives.Plant``) is built once and passed down.  The redefinition takes the
first of its ways that succeeds (``alternatives.redefine``); when its verified run misses the
tolerances, every alternative (``alternatives.alternatives``) is verified once, and
``_pick`` keeps one, in this one place.

``solve_causal`` never raises for a design that is valid but cannot be inverted (singular
output map, unreachable margin, too long a step): it returns a result with ``success`` False
and the reason in ``message``.  ``solve.solve`` is its entry point.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ..inverse.frequency import harmonic_chain
from ..inverse.inversion import causal_inversion
from ..inverse.partition import SingularOutputError, partition_outputs
from ..inverse.redefinition import Redefinition, integrator_pole_bound
from ..inverse.simulation import simulate
from ..model.assembly import MechanicalSystem
from ..model.design import FeederDesign
from ..model.reference import Reference
from .alternatives import alternatives, redefine, run_relative
from .executor import Spawn
from .motion import motion_inversion
from .plant import Plant
from .verification import SolveResult, chain_figures, rk4_stable

__all__ = ["solve_causal"]


def _rk4_message(h: float, what: str, fastest: float, rho: float, hint: str = "") -> str:
    return (
        f"simulation.ts: {h:g} s is too long for {what}: its fastest pole is {fastest:.4g} "
        f"rad/s and RK4 is unstable there (growth {rho:.4g} per step); use ts <= "
        f"{2.5 / fastest:.3g} s{hint}"
    )


def _fallback_event(red: Redefinition) -> dict:
    return {
        "stage": "fallback",
        "fraction": 1.0,
        "evaluations": red.evaluations,
        "text": f"redefinition: {red.message}",
    }


def solve_causal(
    design: FeederDesign,
    system: MechanicalSystem,
    ref: Reference,
    integrator: str,
    *,
    redefinition: Redefinition | None = None,
    cache=None,
    progress=None,
    spawn: Spawn | None = None,
    started: float | None = None,
    series: bool = True,
) -> SolveResult:
    """The causal inverse dynamics of ``design``, verified by simulation (Eqs. 1-10).

    Parameters
    ----------
    design : FeederDesign
        The design: outputs (Eq. 5), redefinition and simulation settings.
    system : MechanicalSystem
        Its assembly (Eq. 1).
    ref : Reference
        Its reference eta_des (SPEC §2).
    integrator : str
        ``"exact"`` or ``"rk4"``, for the inversion (Eq. 9) and the verification (Eq. 1).
    redefinition : Redefinition, optional
        A computed redefinition to reuse.
    cache : RedefinitionCache, optional
        Returns the redefinition of a design already solved (the same result).
    progress : callable, optional
        ``progress(event)`` receives the redefinition's progress events.
    spawn : Spawn, optional
        ``spawn(fn, *args) -> Handle`` (``executor``) verifies the fallback's alternatives side
        by side; None runs them inline (the same result).

    started : float, optional
        ``time.perf_counter()`` when the solve began (the assembly counts in ``total_s``).
    series : bool
        The metrics' error series and histories kept (False: a run wanted for its figures
        alone, such as a robustness sample's re-solve).

    Returns
    -------
    SolveResult
        The partition (Eqs. 2-3), output map (Eq. 5), transmission zeros (Eq. 7),
        redefinition (Eqs. 8-9), inversion (Eqs. 9, 6, 10), verification run (Eq. 1), metrics
        (Table 2), floor, last-period check and steady-state figures; on a failure the parts
        computed so far and the reason.
    """
    timings = {}
    t0 = time.perf_counter() if started is None else started
    sim = design.simulation
    parts = {}

    def result(success: bool, message: str) -> SolveResult:
        return SolveResult(
            design=design,
            success=success,
            message=message,
            system=system,
            reference=ref,
            timings=timings,
            **parts,
        )

    try:
        part, actual = partition_outputs(system, system.selection(design.outputs))
    except SingularOutputError as exc:
        return result(False, str(exc))
    plant = Plant(design=design, system=system, ref=ref, part=part, actual=actual)
    parts.update(partition=part, output_map=actual, transmission_zeros=plant.zeros)
    rd = design.redefinition
    h = sim.ts
    t = plant.t

    def eta_fn(tt):
        return ref.desired(design.outputs, tt)

    A_sys = system.first_order[0]
    plant_fastest = plant.fastest
    if integrator == "rk4":
        # no redefinition can make RK4 follow the feeder itself: say so before the redefinition
        ok, rho = rk4_stable(A_sys, h)
        if not ok:
            return result(
                False,
                _rk4_message(
                    h,
                    "the feeder model (Eq. 1)",
                    plant_fastest,
                    rho,
                    " or simulation.integrator = 'exact'",
                ),
            )
    derived_bound = integrator_pole_bound(h, integrator, plant_fastest)
    max_pole = derived_bound if rd.max_pole is None else float(rd.max_pole)

    reused = redefinition is not None
    if redefinition is None:
        redefinition = redefine(
            plant,
            max_pole,
            derived_bound,
            plant_fastest,
            cache=cache,
            progress=progress,
        )
        if progress is not None and (
            redefinition.fallback or redefinition.bound.startswith("integrator (")
        ):
            progress(_fallback_event(redefinition))
    parts["redefinition"] = redefinition
    timings["redefinition_s"] = redefinition.seconds
    if not redefinition.success:
        return result(False, f"output redefinition: {redefinition.message}")

    # an assigned output's Eq. 9 is run mode by mode and exactly (``motion_inversion``):
    # RK4's region then bounds the feeder alone, checked above
    checks = []
    if redefinition.modes is None:
        A_int, _ = redefinition.internal.state_matrices()
        checks.append(("the stabilized internal dynamics (Eq. 9)", A_int))
    if integrator == "rk4":
        for what, A in checks:
            ok, rho = rk4_stable(A, h)
            if not ok:
                fastest = float(np.abs(np.linalg.eigvals(A)).max())
                return result(False, _rk4_message(h, what, fastest, rho))

    t1 = time.perf_counter()
    if redefinition.drive == "motion":
        # the fictitious output follows S~ z*(t): Eqs. 9, 6 and 10 with the fictitious map itself
        inv = motion_inversion(
            system,
            part,
            design,
            ref,
            actual,
            redefinition,
            t,
            integrator,
            ramp_periods=None if redefinition.fallback else rd.ramp_periods,
            plant=plant,
        )
    else:
        inv = causal_inversion(
            part, actual, redefinition.internal, eta_fn, t, integrator=integrator
        )
    t2 = time.perf_counter()
    timings["inversion_s"] = t2 - t1
    if not np.all(np.isfinite(inv.f)):
        return result(False, "the inversion produced non-finite forces")
    parts["inversion"] = inv
    simres = simulate(system, inv.f, h, integrator=integrator, hold=sim.hold, method="modal")
    t3 = time.perf_counter()
    timings["simulation_s"] = t3 - t2
    parts["simulation"] = simres
    if not np.all(np.isfinite(simres.z)):
        return result(False, "the verification simulation diverged")
    if not reused and rd.mode == "auto" and rd.fallback == "collocated":
        redefinition, inv, simres = _judge(
            Run(plant=plant, integrator=integrator),
            (redefinition, inv, simres),
            max(
                redefinition.max_pole if np.isfinite(redefinition.max_pole) else derived_bound,
                1.0001 * plant_fastest,
            ),
            progress,
            spawn,
        )
        parts.update(redefinition=redefinition, inversion=inv, simulation=simres)
        timings["simulation_s"] = time.perf_counter() - t2

    orders = np.asarray(redefinition.orders)
    if reused or redefinition.steady_z is None or len(redefinition.steady_z) != len(orders):
        # a redefinition given (its steady motion may be another design's): this chain's
        chain = harmonic_chain(
            system,
            part,
            actual,
            redefinition,
            ref.omega,
            orders,
            plant.E[orders] if orders.max() < len(plant.E) else ref.phasors(design.outputs, orders),
        )
        redefinition = replace(redefinition, steady_s=chain.s, steady_z=chain.z)
        parts["redefinition"] = redefinition
    parts.update(chain_figures(plant, simres, inv.f, redefinition, series=series))
    timings["metrics_s"] = time.perf_counter() - t3
    timings["total_s"] = time.perf_counter() - t0
    return result(True, redefinition.message)


def _pick(figures, steady_tolerance: float) -> int:
    """The verified run kept: among those that meet ``steady_tolerance`` over the last period
    (all, when none does), the least whole-run error; a tie keeps the earlier."""
    ranks = [(bool(f[0].max() > steady_tolerance), float(f[1].max())) for f in figures]
    return min(range(len(ranks)), key=ranks.__getitem__)


@dataclass(frozen=True)
class Run:
    """What a verification run is judged on: the plant (its grid ``t`` and the imposed
    outputs' desired motion ``eta_des``, columns ``out_idx`` of z) and the integrator."""

    plant: Plant
    integrator: str

    def figures(self, z) -> tuple[np.ndarray, np.ndarray]:
        """Relative error RMS of each imposed output over the last period and the run."""
        p = self.plant
        return run_relative(p.t, p.eta_des, z[:, p.out_idx], p.ref.period)


def _judge(run: Run, verified_first, bound: float, progress=None, spawn: Spawn | None = None):
    """The verification is the judge: an assigned output whose run misses steady_tolerance
    (last period) or run_tolerance (whole run), and any fallback, is compared with the other
    ways the chain can go (``alternatives``), each verified the same way: the assigned map
    driven by the exact periodic motion, and the collocated output; the one that meets
    steady_tolerance with the smallest whole-run error is kept.  With ``spawn`` the
    alternatives after the first are verified beside it (the same runs, so the same choice).
    Returns the redefinition, inversion and simulation kept."""
    plant = run.plant
    design, system, ref = plant.design, plant.system, plant.ref
    rd, sim = design.redefinition, design.simulation
    h = sim.ts
    redefinition, inv, simres = verified_first
    fig0 = run.figures(simres.z)
    # run_tolerance only under a soft start: without one the reference starts at full
    # amplitude and the motion drive's ramp-in is not the reference's (S z != eta_des
    # while it ramps), so the whole run is no fair comparison
    run_miss = ref.soft_start > 0 and fig0[1].max() > rd.run_tolerance
    if not (redefinition.fallback or fig0[0].max() > rd.steady_tolerance or run_miss):
        return verified_first

    def verified(alt):
        """(inversion, simulation, figures) of ``alt`` driven by the exact periodic motion,
        or None when its run is not finite."""
        inv_b = motion_inversion(
            system, plant.part, design, ref, plant.actual, alt, plant.t, run.integrator, plant=plant
        )
        if not np.all(np.isfinite(inv_b.f)):
            return None
        sim_b = simulate(
            system,
            inv_b.f,
            h,
            integrator=run.integrator,
            hold=sim.hold,
            method="modal",
        )
        if not np.all(np.isfinite(sim_b.z)):
            return None
        return inv_b, sim_b, run.figures(sim_b.z)

    alts = [
        alt
        for alt in alternatives(plant, redefinition, fig0, bound)
        if run.integrator != "rk4"
        or alt.modes is not None
        or rk4_stable(alt.internal.state_matrices()[0], h)[0]
    ]
    helpers = [spawn(verified, alt) for alt in alts[1:]] if spawn is not None else []
    try:
        runs = [verified(alt) for alt in alts[: 1 if helpers else len(alts)]]
    except BaseException:
        for hd in helpers:
            hd.cancel()  # reaps a child that would otherwise compute for nobody
        raise
    runs += [hd.result() for hd in helpers]
    # every way the chain can go, each verified once: the first run, then the alternatives
    candidates = [(redefinition, (inv, simres, fig0))]
    candidates += [(alt, r) for alt, r in zip(alts, runs, strict=True) if r is not None]
    k = _pick([fig for _, (_, _, fig) in candidates], rd.steady_tolerance)
    if k == 0:
        return verified_first
    first = redefinition
    alt, (inv, simres, fig) = candidates[k]
    against = "the collocated output" if first.drive == "motion" else "the assigned output"
    redefinition = replace(
        alt,
        message=f"{alt.message}; verified error {100 * fig[0].max():.3g} % over the last "
        f"period, {100 * fig[1].max():.3g} % over the run, against "
        f"{100 * fig0[0].max():.3g} % and {100 * fig0[1].max():.3g} % for {against}",
        evaluations=first.evaluations,
        seconds=first.seconds + alt.seconds,
        bound=first.bound,
    )
    if progress is not None:
        progress(_fallback_event(redefinition))
    return redefinition, inv, simres
