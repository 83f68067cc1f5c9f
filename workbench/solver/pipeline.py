"""The whole inverse-dynamics chain for one design (SPEC §3-4, Fig. 2 of the paper).

design -> assemble (Eq. 1) -> QR partition (Eqs. 2-3) -> output map (Eq. 5) -> internal
dynamics and poles (Eq. 7) -> output redefinition (Eqs. 8-9) -> causal inversion
(Eqs. 9, 6, 10) -> verification simulation (Eq. 1) -> metrics (Table 2) and the
frequency-domain prediction of the steady state.

``solve`` never raises for a design that is valid but cannot be inverted (singular output
map, unreachable margin, too long a step): it returns a result with ``success`` False and
the reason in ``message``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .assembly import MechanicalSystem, assemble
from .design import FeederDesign
from .frequency import exact_inverse, harmonic_s
from .internal import internal_dynamics, transmission_zeros
from .inversion import Inversion, causal_inversion
from .limits import NMPFloor, design_floor
from .metrics import Metrics, tracking_metrics
from .optimal import optimal_forces, phasors_of_last_period
from .partition import OutputMap, Partition, SingularOutputError, output_map, partition
from .redefinition import (
    Redefinition,
    collocated_redefinition,
    integrator_pole_bound,
    output_redefinition,
    steady_chain,
)
from .reference import Reference
from .simulation import SimulationResult, simulate
from .yardsticks import (
    best_uniformity_forces,
    harmonics_for_tolerance,
    periodic_inverse_forces,
    ramp,
    synthesize,
    tradeoff_curve,
    uniformity_weights,
)

__all__ = ["METHODS", "SolveResult", "YARDSTICKS", "rk4_stable", "solve"]

YARDSTICKS = ("periodic", "uniform", "optimal")
METHODS = ("causal", *YARDSTICKS)


@dataclass
class SolveResult:
    """Everything one inversion produced.  ``success`` False means ``message`` says why."""

    design: FeederDesign
    success: bool
    message: str
    system: MechanicalSystem | None = None
    partition: Partition | None = None
    output_map: OutputMap | None = None
    redefinition: Redefinition | None = None
    inversion: Inversion | None = None
    simulation: SimulationResult | None = None
    metrics: Metrics | None = None
    transmission_zeros: np.ndarray | None = None
    desired: dict = field(default_factory=dict)
    last_period: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    method: str = "causal"
    steady: dict = field(default_factory=dict)
    harmonic_forces: object = None
    floor: NMPFloor | None = None
    conveying: object = (
        None  # conveying.ConveyingResult, computed once per run by runs.attach_conveying
    )


def rk4_stable(A: np.ndarray, h: float) -> tuple[bool, float]:
    """Whether RK4 with step h is stable on x' = A x: max |R(h lambda)| <= 1."""
    z = h * np.linalg.eigvals(A)
    R = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
    rho = float(np.max(np.abs(R)))
    return rho <= 1.0 + 1e-12, rho


def solve(
    design: FeederDesign,
    *,
    method: str = "causal",
    integrator: str | None = None,
    redefinition: Redefinition | None = None,
    warm_start=None,
    cache=None,
    progress=None,
    parallel: bool | str = False,
) -> SolveResult:
    """Run the causal inverse dynamics of ``design`` and verify it by simulation.

    ``method``: ``"causal"`` (the paper's), or a yardstick: ``"periodic"`` (exact periodic
    inverse), ``"uniform"`` (best-uniformity forces) or ``"optimal"`` (least-squares forces
    from rest), see ``solve_yardstick``.
    ``redefinition`` reuses a computed one; ``warm_start`` (a fictitious output map, e.g. the
    original design's) seeds the automatic redefinition of a nearby design.
    ``cache`` (a ``redefinition.RedefinitionCache``) returns the redefinition of a design
    already solved and warm-starts the search of an edited one; ``progress(event)`` receives
    the redefinition's progress events (``output_redefinition``); ``parallel`` runs its
    starts two at a time (a forked helper; the same result; ``"auto"``: when a core is free).
    """
    if method in YARDSTICKS:
        return solve_yardstick(design, method, integrator=integrator)
    if method != "causal":
        raise ValueError(f"method: one of causal, {', '.join(YARDSTICKS)}; got {method!r}")
    timings = {}
    t0 = time.perf_counter()
    system = assemble(design)
    sim = design.simulation
    integrator = integrator or sim.integrator
    res = SolveResult(design=design, success=False, message="", system=system, timings=timings)
    try:
        part = partition(system)
        actual = output_map(part, system.selection(design.outputs), what="outputs")
    except SingularOutputError as exc:
        res.message = str(exc)
        return res
    res.partition, res.output_map = part, actual
    res.transmission_zeros = transmission_zeros(system, actual.S)
    ref = Reference(design.reference)
    rd = design.redefinition
    h = sim.ts
    n_steps = sim.steps
    t = np.arange(n_steps + 1) * h

    def eta_fn(tt):
        return ref.desired(design.outputs, tt)

    out_idx = [system.index(o) for o in design.outputs]
    eta_des = eta_fn(t)[0].T

    def time_domain_score(S_tilde, chain):
        """Mean square error of the imposed outputs over the simulated run from rest, and the
        mean square of the forces of that run."""
        fmap = output_map(part, S_tilde, what="fictitious output")
        inv = causal_inversion(
            part, actual, internal_dynamics(part, fmap), eta_fn, t, integrator="exact"
        )
        z = simulate(system, inv.f, h, integrator="exact", hold=sim.hold).z
        return float(np.mean((eta_des - z[:, out_idx]) ** 2)), float(np.mean(inv.f**2))

    A_sys, _ = system.state_space()
    plant_fastest = float(np.abs(np.linalg.eigvals(A_sys)).max())
    if integrator == "rk4":
        # no redefinition can make RK4 follow the feeder itself: say so before the search
        ok, rho = rk4_stable(A_sys, h)
        if not ok:
            res.message = (
                f"simulation.ts: {h:g} s is too long for the feeder model (Eq. 1): its fastest pole is "
                f"{plant_fastest:.4g} rad/s and RK4 is unstable there (growth {rho:.4g} per step); use "
                f"ts <= {2.5 / plant_fastest:.3g} s or simulation.integrator = 'exact'"
            )
            return res
    derived_bound = integrator_pole_bound(h, integrator, plant_fastest)
    max_pole = derived_bound if rd.max_pole is None else float(rd.max_pole)

    def search(bound):
        return output_redefinition(
            system,
            part,
            actual,
            ref.omega,
            ref.gains(design.outputs),
            ref.shape_coefficients(rd.harmonics),
            rd,
            max_pole=bound,
            duration=sim.duration,
            select=time_domain_score,
            initial=warm_start,
            cache=cache,
            cache_context=(design.reference, design.outputs, h, n_steps, sim.hold),
            progress=progress,
            spawn=_fork_spawn(parallel),
        )

    reused = redefinition is not None
    if redefinition is None:
        redefinition = _redefine(
            search, system, part, actual, ref, design, max_pole, derived_bound, plant_fastest
        )
        if progress is not None and (
            redefinition.fallback or redefinition.bound.startswith("integrator (")
        ):
            progress(
                {
                    "stage": "fallback",
                    "fraction": 1.0,
                    "evaluations": redefinition.evaluations,
                    "text": f"redefinition: {redefinition.message}",
                }
            )
    res.redefinition = redefinition
    timings["redefinition_s"] = redefinition.seconds
    if not redefinition.success:
        res.message = f"output redefinition: {redefinition.message}"
        return res

    A_int, _ = redefinition.internal.state_matrices()
    if integrator == "rk4":
        for what, A in (
            ("the stabilized internal dynamics (Eq. 9)", A_int),
            ("the feeder model (Eq. 1)", A_sys),
        ):
            ok, rho = rk4_stable(A, h)
            if not ok:
                fastest = float(np.abs(np.linalg.eigvals(A)).max())
                res.message = (
                    f"simulation.ts: {h:g} s is too long for {what}: its fastest pole is {fastest:.4g} rad/s "
                    f"and RK4 is unstable there (growth {rho:.4g} per step); use ts <= {2.5 / fastest:.3g} s"
                )
                return res

    t1 = time.perf_counter()
    if redefinition.drive == "motion":
        # the fictitious output follows S~ z*(t): Eqs. 9, 6 and 10 with the fictitious map itself
        drive = motion_drive(system, design, ref, actual, redefinition.S_tilde)
        inv = causal_inversion(
            part,
            redefinition.fictitious_map,
            redefinition.internal,
            drive,
            t,
            integrator=integrator,
        )
    else:
        inv = causal_inversion(
            part, actual, redefinition.internal, eta_fn, t, integrator=integrator
        )
    t2 = time.perf_counter()
    timings["inversion_s"] = t2 - t1
    if not np.all(np.isfinite(inv.f)):
        res.message = "the inversion produced non-finite forces"
        return res
    res.inversion = inv
    simres = simulate(system, inv.f, h, integrator=integrator, hold=sim.hold)
    t3 = time.perf_counter()
    timings["simulation_s"] = t3 - t2
    res.simulation = simres
    if not np.all(np.isfinite(simres.z)):
        res.message = "the verification simulation diverged"
        return res
    if not reused and rd.mode == "auto" and rd.fallback == "collocated":
        # the verification is the judge: a search candidate whose run misses steady_tolerance
        # (last period) or run_tolerance (whole run), and any fallback, is compared with the
        # other ways the chain can go, each verified the same way: the search's map driven by
        # the exact periodic motion, and the collocated output; the one that meets
        # steady_tolerance with the smallest whole-run error is kept
        def figures(z):
            return (
                _last_period_relative(t, eta_des, z[:, out_idx], ref.period),
                _last_period_relative(t, eta_des, z[:, out_idx], t[-1] + 1.0),
            )

        def rank(fig):
            return (bool(fig[0].max() > rd.steady_tolerance), float(fig[1].max()))

        fig0 = figures(simres.z)
        # run_tolerance only under a soft start: without one the reference starts at full
        # amplitude and the motion drive's ramp-in is not the reference's (S z != eta_des
        # while it ramps), so the whole run is no fair comparison
        run_miss = ref.soft_start > 0 and fig0[1].max() > rd.run_tolerance
        if redefinition.drive == "motion" or fig0[0].max() > rd.steady_tolerance or run_miss:
            best = (rank(fig0), redefinition, inv, simres, fig0)
            first = redefinition
            for alt in _alternatives(
                system,
                part,
                actual,
                ref,
                design,
                redefinition,
                fig0,
                max(
                    redefinition.max_pole if np.isfinite(redefinition.max_pole) else derived_bound,
                    1.0001 * plant_fastest,
                ),
            ):
                if integrator == "rk4" and not rk4_stable(alt.internal.state_matrices()[0], h)[0]:
                    continue
                drive = motion_drive(system, design, ref, actual, alt.S_tilde)
                inv_b = causal_inversion(
                    part, alt.fictitious_map, alt.internal, drive, t, integrator=integrator
                )
                if not np.all(np.isfinite(inv_b.f)):
                    continue
                sim_b = simulate(system, inv_b.f, h, integrator=integrator, hold=sim.hold)
                if not np.all(np.isfinite(sim_b.z)):
                    continue
                fig = figures(sim_b.z)
                if rank(fig) < best[0]:
                    best = (rank(fig), alt, inv_b, sim_b, fig)
            if best[1] is not first:
                _, alt, inv, simres, fig = best
                redefinition = replace(
                    alt,
                    message=f"{alt.message}; verified error {100 * fig[0].max():.3g} % over the last "
                    f"period, {100 * fig[1].max():.3g} % over the run, against "
                    f"{100 * fig0[0].max():.3g} % and {100 * fig0[1].max():.3g} % for "
                    f"{'the collocated output' if first.drive == 'motion' else 'the search' + chr(39) + 's candidate'}",
                    evaluations=first.evaluations,
                    seconds=first.seconds + alt.seconds,
                    bound=first.bound,
                    candidates=first.candidates,
                    candidate_maps=first.candidate_maps,
                    chosen=first.chosen,
                    warm_starts=first.warm_starts,
                )
                res.redefinition, res.inversion, res.simulation = redefinition, inv, simres
                if progress is not None:
                    progress(
                        {
                            "stage": "fallback",
                            "fraction": 1.0,
                            "evaluations": redefinition.evaluations,
                            "text": f"redefinition: {redefinition.message}",
                        }
                    )
        timings["simulation_s"] = time.perf_counter() - t2

    labels = tuple(
        dict.fromkeys(
            list(design.outputs)
            + list(design.interest)
            + [lab for lab in system.labels if lab[0] in "yp"]
        )
    )
    dz, _, _ = ref.desired(labels, t)
    desired = {lab: dz[i] for i, lab in enumerate(labels)}
    res.desired = desired
    res.metrics = tracking_metrics(
        t,
        simres.z,
        system.labels,
        desired,
        design.outputs,
        design.interest,
        inv.f,
        system.forces,
        ref.period,
    )
    res.floor = design_floor(system, design)
    res.last_period = last_period_check(res, ref)
    chain = steady_chain(
        system,
        part,
        actual,
        redefinition,
        harmonic_s(ref.omega, redefinition.orders),
        ref.phasors(design.outputs, redefinition.orders),
    )
    res.steady = steady_state_figures(system, design, redefinition.orders, chain.z)
    timings["metrics_s"] = time.perf_counter() - t3
    timings["total_s"] = time.perf_counter() - t0
    res.success = True
    res.message = redefinition.message
    return res


def _fork_spawn(parallel):
    """``parallel`` as the redefinition's ``spawn``: a forked helper (``forking.Forked``)
    for True, or for "auto" while a second core looks free; None (inline) otherwise.
    (Until ``workbench.forking.fork_spawn`` replaces it.)"""
    from .forking import Forked, can_fork, free_core

    if not (parallel is True or (parallel == "auto" and free_core())) or not can_fork():
        return None

    class _Handle:
        def __init__(self, fn, *args):
            self._forked = Forked(fn, *args)

        def result(self):
            out = self._forked.result()
            if out is None:
                raise RuntimeError("the forked helper failed")
            return out

        def cancel(self):
            self._forked.cancel()

    return _Handle


def _redefine(
    search,
    system,
    part,
    actual,
    ref: Reference,
    design: FeederDesign,
    max_pole: float,
    derived_bound: float,
    plant_fastest: float = 0.0,
) -> Redefinition:
    """The output redefinition with its pole bound and fallbacks (issue 18).

    1. The automatic search (``output_redefinition``) with ``max_pole`` (the set bound, or
       the integrator's, ``integrator_pole_bound``).
    2. A set bound below the integrator's that no candidate meets: the search again with the
       integrator's bound; the result says that the set bound was exceeded and by how much.
    3. Still none (mode "auto", ``fallback = "collocated"``): the collocated output
       (``collocated_redefinition``), driven by the exact periodic motion, with the bound
       raised to the feeder's own fastest pole if need be (that output's poles are those of
       the structure held at its actuators, no faster than the feeder's; the integrator follows
       the feeder already, and the pipeline's RK4 check still applies).
    A refusal remains only when the collocated output is not stabilizing either.
    """
    rd = design.redefinition
    set_bound = rd.max_pole is not None
    red = replace(search(max_pole), max_pole=max_pole, bound="set" if set_bound else "integrator")
    if rd.mode != "auto":
        return red
    if red.success:
        return _steady_check(
            red, system, part, actual, ref, design, max(max_pole, 1.0001 * plant_fastest)
        )
    first = red
    bound = max_pole
    if set_bound and derived_bound > max_pole:
        bound = derived_bound
        again = search(derived_bound)
        if again.success:
            fastest = float(np.abs(again.stabilized_poles).max())
            note = (
                f"the set bound max_pole = {max_pole:g} rad/s could not be met ({first.message}); solved with the "
                f"integrator's bound {derived_bound:.4g} rad/s: fastest pole {fastest:.4g} rad/s, "
                f"{fastest / max_pole:.3g} x the set bound"
            )
            return _steady_check(
                replace(
                    again,
                    message=f"{again.message}; {note}",
                    max_pole=derived_bound,
                    bound=f"integrator (the set bound {max_pole:g} rad/s could not be met)",
                ),
                system,
                part,
                actual,
                ref,
                design,
                max(derived_bound, 1.0001 * plant_fastest),
            )
        red = again
    if rd.fallback != "collocated":
        return red
    fb = collocated_redefinition(
        system,
        part,
        actual,
        ref.omega,
        ref.gains(design.outputs),
        ref.shape_coefficients(rd.harmonics),
        sigma=rd.sigma,
        max_pole=max(bound, max_pole, 1.0001 * plant_fastest),
        harmonics=rd.harmonics,
        reason=f"the search failed ({red.message})",
    )
    bound_note = (
        "set"
        if not set_bound or bound == max_pole
        else f"integrator (the set bound {max_pole:g} rad/s could not be met)"
    )
    # the failed search's best map stays with the result (the verification tries it too)
    best = () if red.fictitious_map is None else (np.array(red.S_tilde),)
    return replace(
        fb,
        evaluations=red.evaluations,
        seconds=fb.seconds + red.seconds,
        bound=bound_note,
        warm_starts=red.warm_starts,
        candidate_maps=best,
        candidates=[{"admissible": False, "search_best": True}] if best else [],
        chosen=-1,
    )


def _alternatives(
    system, part, actual, ref: Reference, design: FeederDesign, red: Redefinition, fig, bound: float
):
    """Other stabilizing fictitious outputs for the verification to compare with ``red``
    (whose run gave ``fig`` = last-period and whole-run relative errors), all driven by the
    exact periodic motion (``drive = "motion"``: exact in steady state for any stable map):
    the search's map (its chosen candidate, or its best one when none was admissible) and the
    collocated output."""
    rd = design.redefinition
    out = []
    maps = list(red.candidate_maps)
    search_map = None
    if red.drive == "outputs":
        search_map = red.S_tilde
    elif maps:
        search_map = maps[red.chosen] if 0 <= red.chosen < len(maps) else maps[0]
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
                orders=orders,
                fallback="the verification",
                message=(
                    "the search's fictitious output driven by the exact periodic motion (eta~_des = S~ z*(t), exact in "
                    f"steady state) after the verification ({100 * fig[0].max():.3g} % over the last period, "
                    f"{100 * fig[1].max():.3g} % over the run): max real part {p.real.max():.4g} 1/s (margin "
                    f"-{rd.sigma:g}), max |pole| {np.abs(p).max():.4g} rad/s"
                ),
            )
            chain = steady_chain(
                system,
                part,
                actual,
                cand,
                harmonic_s(ref.omega, orders),
                ref.phasors(design.outputs, orders),
            )
            out.append(
                replace(
                    cand, predicted_error=chain.error, predicted_rms=chain.error_rms(), seconds=0.0
                )
            )
    if (
        red.drive == "outputs"
        or red.S_tilde.shape != system.B.T.shape
        or not np.array_equal(red.S_tilde, system.B.T)
    ):
        fb = collocated_redefinition(
            system,
            part,
            actual,
            ref.omega,
            ref.gains(design.outputs),
            ref.shape_coefficients(rd.harmonics),
            sigma=rd.sigma,
            max_pole=bound,
            harmonics=rd.harmonics,
            reason=f"the verification ({100 * fig[0].max():.3g} % over the last period, "
            f"{100 * fig[1].max():.3g} % over the run)",
        )
        if fb.success:
            out.append(fb)
    return out


def _last_period_relative(t, desired, achieved, period: float) -> np.ndarray:
    """Error RMS over the last period of each column, relative to the desired RMS there."""
    last = t >= t[-1] - period + 1e-12
    e = desired[last] - achieved[last]
    return np.sqrt(np.mean(e**2, axis=0)) / np.maximum(
        np.sqrt(np.mean(desired[last] ** 2, axis=0)), 1e-300
    )


def _steady_check(
    red: Redefinition, system, part, actual, ref: Reference, design: FeederDesign, bound: float
) -> Redefinition:
    """``red``, or the collocated fallback when ``red`` predicts a steady error RMS above
    ``redefinition.steady_tolerance`` of an imposed output's desired RMS (and the fallback,
    exact in steady state, is admissible)."""
    rd = design.redefinition
    if rd.fallback != "collocated" or red.drive == "motion":
        return red
    # the steady state over all the harmonics the yardsticks carry, not only the search's
    # ``harmonics`` (the error of a candidate often sits in the higher ones)
    orders = np.arange(min(harmonics_for_tolerance(ref, design.yardsticks.tolerance), 400) + 1)
    E = ref.phasors(design.outputs, orders)
    chain = steady_chain(system, part, actual, red, harmonic_s(ref.omega, orders), E)
    kw = np.where(orders == 0, 1.0, 0.5)[:, None]
    desired_rms = np.sqrt(np.sum(kw * np.abs(E) ** 2, axis=0))
    rel = chain.error_rms() / np.maximum(desired_rms, 1e-300)
    if not np.all(np.isfinite(rel)) or rel.max() <= rd.steady_tolerance:
        return red
    worst = int(np.argmax(rel))
    why = (
        f"the search's best predicts (over {len(orders) - 1} harmonics) a steady error RMS of {100 * rel[worst]:.3g} % of {design.outputs[worst]}'s desired RMS "
        f"(steady_tolerance {100 * rd.steady_tolerance:g} %)"
    )
    fb = collocated_redefinition(
        system,
        part,
        actual,
        ref.omega,
        ref.gains(design.outputs),
        ref.shape_coefficients(rd.harmonics),
        sigma=rd.sigma,
        max_pole=bound,
        harmonics=rd.harmonics,
        reason=why,
    )
    if not fb.success:
        return replace(
            red,
            message=f"{red.message}; {why}, and the collocated fallback is not admissible: {fb.message}",
        )
    return replace(
        fb,
        evaluations=red.evaluations,
        seconds=fb.seconds + red.seconds,
        bound=red.bound,
        candidates=red.candidates,
        candidate_maps=red.candidate_maps,
        chosen=red.chosen,
        warm_starts=red.warm_starts,
    )


# d^j z*/ds^j, j = 1..ENVELOPE_TERMS, in the soft start's motion (``motion_drive``).  Measured on
# generated feeders 0 and 5 (worst output's whole-run error over its desired RMS): 0 terms
# 9.1 % / 9.1 %, 1 term 1.4 % / 1.2 %, 2 terms 6.2 % / 3.1 %, 3 terms 9.0 % / 5.2 % (the higher
# envelope derivatives jump at both ends of the quintic ramp, and their finite differences are
# rougher): one term
ENVELOPE_TERMS = 1


def motion_drive(
    system: MechanicalSystem,
    design: FeederDesign,
    ref: Reference,
    actual: OutputMap,
    S_tilde: np.ndarray,
    terms: int = ENVELOPE_TERMS,
):
    """eta~_des(t) = S~ z(t) and its two derivatives: what the collocated fallback follows.

    z*(s) = P(s)^-1 B (S P(s)^-1 B)^-1 E is the exact motion for output phasors E at s
    (``frequency.exact_inverse``; Eq. 1 in the frequency domain), over the harmonics the
    yardsticks use (``yardsticks.tolerance``).  Under the soft start the outputs are
    w(t) p(t), w the quintic envelope; for a polynomial envelope the exact particular motion is

        z(t) = Re sum_k sum_j w^(j)(t) / j! d^j z*/ds^j (s_k) e^(s_k t)

    (the response of a rational H(s) to w(t) e^(st) is sum_j w^(j) H^(j)(s) e^(st) / j!), and
    since S z*(s) = E for every s, S d^j z*/ds^j = 0 for j >= 1: S z(t) = w(t) p(t) exactly.
    The terms j = 1..``terms`` (finite differences of z* along the imaginary axis, at most 3)
    make the start-up follow the envelope instead of lagging it; j = 0 alone is
    w(t) z*_p(t).  The series stops at ``terms``: the rest is the start-up error, which the
    stable internal dynamics then settles (see ``ENVELOPE_TERMS``).  With
    eta_des analytic in place of its truncated series, eta~ = eta_des + (S~ - S) z.  Once
    w = 1 the chain settles on z* exactly.  Without a soft start the envelope is the
    yardsticks' ramp-in.  Returns ``eta_fn(t) -> (eta~, eta~', eta~'')``.
    """
    K = min(harmonics_for_tolerance(ref, design.yardsticks.tolerance), 400)
    orders = np.arange(K + 1)
    s = harmonic_s(ref.omega, orders)
    E = ref.phasors(design.outputs, orders)
    D = np.asarray(S_tilde) - actual.S
    dw_ = min(1.0, 5e-3 * ref.omega)  # finite-difference step along the imaginary axis [rad/s]
    zs = [exact_inverse(system, actual.S, s + 1j * m * dw_, E)[1] for m in (-2, -1, 0, 1, 2)]
    # d^j/ds^j = (-i)^j d^j/domega^j, five-point stencils
    d1 = (zs[0] - 8 * zs[1] + 8 * zs[3] - zs[4]) / (12 * dw_)
    d2 = (-zs[0] + 16 * zs[1] - 30 * zs[2] + 16 * zs[3] - zs[4]) / (12 * dw_**2)
    d3 = (-zs[0] + 2 * zs[1] - 2 * zs[3] + zs[4]) / (2 * dw_**3)
    derivs = [zs[2], -1j * d1, -d2, 1j * d3][: terms + 1]
    fact = [1.0, 1.0, 2.0, 6.0]
    P = [(Z @ D.T) / fact[j] for j, Z in enumerate(derivs)]  # [K+1 x N_A] each
    Ts = ref.soft_start if ref.soft_start > 0 else design.yardsticks.ramp_periods * ref.period
    # the quintic 10u^3 - 15u^4 + 6u^5 and its derivatives in u
    qd = [np.polynomial.Polynomial([0, 0, 0, 10, -15, 6]).deriv(m) for m in range(6)]

    def envelope(t, m):
        """d^m w / dt^m (w = 1 after the ramp, 0 before)."""
        u = np.clip(t / Ts, 0.0, 1.0)
        if m == 0:
            return qd[0](u)
        return np.where((t > 0) & (t < Ts), qd[m](u) / Ts**m, 0.0)

    def fn(t):
        t = np.asarray(t, float)
        na = D.shape[0]
        g = np.empty((len(P), 3, na, len(t)))  # g_j and its first two derivatives
        for a in range(0, len(t), 4096):  # chunks: no [len(t) x K] matrix over the whole run
            ex = np.exp(np.multiply.outer(t[a : a + 4096], s))
            for j, Pj in enumerate(P):
                for r in range(3):
                    g[j, r, :, a : a + 4096] = np.real(ex @ ((s**r)[:, None] * Pj)).T
        w = [envelope(t, m) for m in range(len(P) + 2)]
        e, de, dde = ref.desired(design.outputs, t)
        for j in range(len(P)):
            e = e + w[j] * g[j, 0]
            de = de + w[j + 1] * g[j, 0] + w[j] * g[j, 1]
            dde = dde + w[j + 2] * g[j, 0] + 2 * w[j + 1] * g[j, 1] + w[j] * g[j, 2]
        return e, de, dde

    return fn


def last_period_check(res: SolveResult, ref: Reference, orders=None, predicted_error=None) -> dict:
    """Error RMS of each imposed output over the last simulated period, simulated and predicted.

    The prediction is the frequency-domain steady state (by default the causal chain's,
    ``redefinition.predicted_error``), evaluated on the same time samples.
    """
    t = res.simulation.t
    T = ref.period
    sel = t >= t[-1] - T + 1e-12
    if t[-1] < T:
        return {}
    if predicted_error is None:
        orders, predicted_error = res.redefinition.orders, res.redefinition.predicted_error
    s = harmonic_s(ref.omega, orders)
    tt = t[sel]
    # e(t) = Re(sum_k e_k exp(s_k t)) with the k = 0 phasor counted once
    pred = np.real(np.exp(np.multiply.outer(tt, s)) @ predicted_error)
    out = {}
    for j, lab in enumerate(res.design.outputs):
        sim_e = res.desired[lab][sel] - res.simulation.z[sel, res.system.index(lab)]
        out[lab] = {
            "simulated_rms": float(np.sqrt(np.mean(sim_e**2))),
            "predicted_rms": float(np.sqrt(np.mean(pred[:, j] ** 2))),
            "max_difference": float(np.max(np.abs(sim_e - pred[:, j]))),
        }
    return out


def steady_state_figures(system: MechanicalSystem, design: FeederDesign, orders, z) -> dict:
    """Steady-state error RMS of every output and coordinate of interest, and the weighted
    non-uniformity RMS [m] over the coordinates of interest, from motion phasors ``z``."""
    ref = Reference(design.reference)
    labels = list(dict.fromkeys(list(design.outputs) + list(design.interest)))
    orders = np.asarray(orders)
    Zd = ref.phasors(labels, orders)
    return _steady_from_errors(
        design, labels, orders, Zd - z[:, [system.index(lab) for lab in labels]]
    )


def _steady_from_errors(design: FeederDesign, labels, orders, e) -> dict:
    """``steady_state_figures`` from the error phasors ``e`` = desired - achieved [orders x labels].

    Besides the error RMS of each coordinate: its ``static_offset`` (the steady error's mean,
    the order-0 phasor) and ``vibration_rms`` (the RMS of the steady error with its mean
    removed, orders >= 1), in m, or deg for rotations (SPEC §2, §7).
    """
    orders = np.asarray(orders)
    kw = np.where(orders == 0, 1.0, 0.5)[:, None]
    ms = np.sum(kw * np.abs(e) ** 2, axis=0)
    ms_vib = np.sum(np.where(orders == 0, 0.0, 0.5)[:, None] * np.abs(e) ** 2, axis=0)
    mean = np.real(e[orders == 0].sum(axis=0)) if np.any(orders == 0) else np.zeros(len(labels))
    deg = np.array([np.degrees(1.0) if lab.startswith("phi") else 1.0 for lab in labels])
    labs, w = uniformity_weights(design, design.yardsticks.rotation_length)
    nonu = float(np.sqrt(sum(wi * ms[labels.index(lab)] for lab, wi in zip(labs, w, strict=True))))
    return {
        "errors_rms": {
            lab: float(np.sqrt(m) * d) for lab, m, d in zip(labels, ms, deg, strict=True)
        },
        "static_offset": {lab: float(v * d) for lab, v, d in zip(labels, mean, deg, strict=True)},
        "vibration_rms": {
            lab: float(np.sqrt(m) * d) for lab, m, d in zip(labels, ms_vib, deg, strict=True)
        },
        "nonuniformity_rms": nonu,
    }


def _uniform_mu(system, design, K):
    """The force penalty: the setting, or the smallest one that meets the force RMS bound."""
    ys = design.yardsticks
    if ys.force_rms_bound is None:
        return ys.force_penalty

    def peak(mu):
        return float(
            best_uniformity_forces(system, design, K, mu, ys.rotation_length).force_rms().max()
        )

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


def solve_yardstick(
    design: FeederDesign, method: str, *, integrator: str | None = None
) -> SolveResult:
    """The exact periodic inverse (``periodic``) or best-uniformity forces (``uniform``),
    ramped in from rest, or the least-squares forces from rest (``optimal``, ``optimal.py``);
    each verified by the same forward simulation and metrics."""
    t0 = time.perf_counter()
    system = assemble(design)
    sim = design.simulation
    ys = design.yardsticks
    res = SolveResult(
        design=design, success=False, message="", system=system, timings={}, method=method
    )
    ref = Reference(design.reference)
    K = harmonics_for_tolerance(ref, ys.tolerance)
    t = np.arange(sim.steps + 1) * sim.ts
    t1 = time.perf_counter()
    try:
        if method == "periodic":
            hf = periodic_inverse_forces(system, design, K)
        elif method == "uniform":
            hf = best_uniformity_forces(
                system, design, K, _uniform_mu(system, design, K), ys.rotation_length
            )
        else:
            scale = float(
                np.sqrt(np.mean(periodic_inverse_forces(system, design, K).force_rms() ** 2))
            )
            of = optimal_forces(
                system,
                design.outputs,
                lambda tt: ref.desired(design.outputs, tt)[0],
                sim.duration,
                ref.period,
                knot_spacing=ys.knot_spacing,
                force_weight=ys.optimal_force_weight,
                force_scale=scale,
                weights=None
                if ys.output_tolerances is None
                else 1.0 / np.asarray(ys.output_tolerances),
                force_bound=ys.force_bound,
            )
    except (np.linalg.LinAlgError, ValueError) as exc:
        res.message = f"{method} forces: {exc}"
        return res
    if method == "optimal":
        f = of.at(t)
        zplan = None
    else:
        # the reference's own soft start ramps the motion, and the forces with it; without
        # one, the forces of the periodic motion are ramped in over ramp_periods
        env = ref.envelope(t)[0] if ref.soft_start > 0 else ramp(t, ys.ramp_periods * ref.period)
        f = env[:, None] * synthesize(hf, ref.omega, t)
        zplan = synthesize(replace(hf, f=hf.z), ref.omega, t)
        if ref.soft_start > 0:
            zplan = env[:, None] * zplan
    res.timings["inversion_s"] = time.perf_counter() - t1
    res.inversion = Inversion(t=t, f=f, q_U=None, q_A=None, z_planned=zplan)
    t2 = time.perf_counter()
    res.simulation = simulate(
        system, f, sim.ts, integrator=integrator or sim.integrator, hold=sim.hold
    )
    res.timings["simulation_s"] = time.perf_counter() - t2
    labels = tuple(
        dict.fromkeys(
            list(design.outputs)
            + list(design.interest)
            + [lab for lab in system.labels if lab[0] in "yp"]
        )
    )
    dz, _, _ = ref.desired(labels, t)
    res.desired = {lab: dz[i] for i, lab in enumerate(labels)}
    res.metrics = tracking_metrics(
        t,
        res.simulation.z,
        system.labels,
        res.desired,
        design.outputs,
        design.interest,
        f,
        system.forces,
        ref.period,
    )
    res.floor = design_floor(system, design)
    if method == "optimal":
        # not periodic: the steady figures are the Fourier series of the last period's errors
        orders = np.arange(K + 1)
        labs = list(dict.fromkeys(list(design.outputs) + list(design.interest)))
        err = np.stack(
            [res.desired[lab] - res.simulation.z[:, system.index(lab)] for lab in labs], axis=1
        )
        e_last = phasors_of_last_period(t, err, ref.omega, orders)
        res.last_period = last_period_check(res, ref, orders, e_last[:, : len(design.outputs)])
        res.steady = _steady_from_errors(design, labs, orders, e_last)
    else:
        res.harmonic_forces = hf
        E = ref.phasors(design.outputs, hf.orders)
        res.last_period = last_period_check(
            res, ref, hf.orders, E - hf.z @ system.selection(design.outputs).T
        )
        res.steady = steady_state_figures(system, design, hf.orders, hf.z)
    if method == "uniform":
        # the trade-off of non-uniformity against force RMS along the penalty mu [m^2/N^2]
        res.steady["tradeoff"] = tradeoff_curve(
            system, design, min(K, 60), [0.0, *np.logspace(-20, -10, 11)], ys.rotation_length
        )
    res.timings["total_s"] = time.perf_counter() - t0
    res.success = bool(np.all(np.isfinite(f)) and np.all(np.isfinite(res.simulation.z)))
    if method == "optimal":
        res.message = (
            f"optimal: least-squares forces from rest on knots every {ys.knot_spacing:g} s over {of.horizon:.4g} s, "
            f"force weight {ys.optimal_force_weight:g}"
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
    else:
        ramp_in = design.reference.soft_start_periods if ref.soft_start > 0 else ys.ramp_periods
        res.message = (
            f"{method}: {K} harmonics (tail below {ys.tolerance:g}), ramp-in over {ramp_in:g} periods"
            + (f", force penalty {hf.mu:.3g}" if method == "uniform" else "")
        )
    return res
