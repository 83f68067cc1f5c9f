"""The causal chain for one design (SPEC §3-4, Fig. 2 of the paper).

assembly (Eq. 1) -> QR partition (Eqs. 2-3) -> output map (Eq. 5) -> internal dynamics and
poles (Eq. 7) -> output redefinition (Eqs. 8-9, with its pole bound and fallbacks) -> causal
inversion (Eqs. 9, 6, 10) -> verification simulation (Eq. 1) -> metrics (Table 2,
``verification``) and the frequency-domain prediction of the steady state.

``solve_causal`` never raises for a design that is valid but cannot be inverted (singular
output map, unreachable margin, too long a step): it returns a result with ``success`` False
and the reason in ``message``.  ``pipeline.solve`` is its entry point.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from .frequency import exact_inverse, harmonic_s
from .internal import internal_dynamics, transmission_zeros
from .inversion import causal_inversion
from .model.assembly import MechanicalSystem
from .model.design import FeederDesign
from .model.reference import Reference
from .partition import OutputMap, SingularOutputError, output_map, partition
from .redefinition import (
    Redefinition,
    collocated_redefinition,
    integrator_pole_bound,
    output_redefinition,
    rayleigh,
    steady_chain,
)
from .simulation import simulate
from .verification import (
    SolveResult,
    last_period_check,
    rk4_stable,
    steady_state_figures,
    verified_figures,
)
from .yardsticks import harmonics_for_tolerance

__all__ = ["ENVELOPE_TERMS", "motion_drive", "solve_causal"]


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
    spawn=None,
    started: float | None = None,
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
    spawn : callable, optional
        ``spawn(fn, *args) -> handle`` (``handle.result()`` returns ``fn(*args)``) verifies
        the fallback's alternatives side by side; None runs them inline (the same result).

    started : float, optional
        ``time.perf_counter()`` when the solve began (the assembly counts in ``total_s``).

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
        part = partition(system)
        actual = output_map(part, system.selection(design.outputs), what="outputs")
    except SingularOutputError as exc:
        return result(False, str(exc))
    parts.update(
        partition=part,
        output_map=actual,
        transmission_zeros=transmission_zeros(system, actual.S),
    )
    rd = design.redefinition
    h = sim.ts
    n_steps = sim.steps
    t = np.arange(n_steps + 1) * h

    def eta_fn(tt):
        return ref.desired(design.outputs, tt)

    out_idx = [system.index(o) for o in design.outputs]
    eta_des = eta_fn(t)[0].T

    A_sys, _ = system.state_space()
    plant_fastest = float(np.abs(np.linalg.eigvals(A_sys)).max())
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
        redefinition = _redefine(
            system,
            part,
            actual,
            ref,
            design,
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
    # RK4's region then bounds the feeder alone
    checks = [("the feeder model (Eq. 1)", A_sys)]
    if redefinition.modes is None:
        A_int, _ = redefinition.internal.state_matrices()
        checks.insert(0, ("the stabilized internal dynamics (Eq. 9)", A_int))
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
    simres = simulate(
        system, inv.f, h, integrator=integrator, hold=sim.hold, method=_sim_method(system)
    )
    t3 = time.perf_counter()
    timings["simulation_s"] = t3 - t2
    parts["simulation"] = simres
    if not np.all(np.isfinite(simres.z)):
        return result(False, "the verification simulation diverged")
    if not reused and rd.mode == "auto" and rd.fallback == "collocated":
        redefinition, inv, simres = _judge(
            system,
            part,
            actual,
            ref,
            design,
            integrator,
            t,
            eta_des,
            out_idx,
            redefinition,
            inv,
            simres,
            max(
                redefinition.max_pole if np.isfinite(redefinition.max_pole) else derived_bound,
                1.0001 * plant_fastest,
            ),
            progress,
            spawn,
        )
        parts.update(redefinition=redefinition, inversion=inv, simulation=simres)
        timings["simulation_s"] = time.perf_counter() - t2

    parts.update(verified_figures(design, system, ref, simres, inv.f))
    parts["last_period"] = last_period_check(
        system,
        design.outputs,
        ref,
        simres,
        parts["desired"],
        redefinition.orders,
        redefinition.predicted_error,
    )
    chain = steady_chain(
        system,
        part,
        actual,
        redefinition,
        harmonic_s(ref.omega, redefinition.orders),
        ref.phasors(design.outputs, redefinition.orders),
    )
    parts["steady"] = steady_state_figures(system, design, ref, redefinition.orders, chain.z)
    timings["metrics_s"] = time.perf_counter() - t3
    timings["total_s"] = time.perf_counter() - t0
    return result(True, redefinition.message)


def _judge(
    system,
    part,
    actual,
    ref: Reference,
    design: FeederDesign,
    integrator: str,
    t,
    eta_des,
    out_idx,
    redefinition: Redefinition,
    inv,
    simres,
    bound: float,
    progress=None,
    spawn=None,
):
    """The verification is the judge: an assigned output whose run misses steady_tolerance
    (last period) or run_tolerance (whole run), and any fallback, is compared with the other
    ways the chain can go (``_alternatives``), each verified the same way: the assigned map
    driven by the exact periodic motion, and the collocated output; the one that meets
    steady_tolerance with the smallest whole-run error is kept.  With ``spawn`` the
    alternatives after the first are verified beside it (the same runs, so the same choice).
    Returns the redefinition, inversion and simulation kept."""
    rd = design.redefinition
    sim = design.simulation
    h = sim.ts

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
    if not (redefinition.fallback or fig0[0].max() > rd.steady_tolerance or run_miss):
        return redefinition, inv, simres
    best = (rank(fig0), redefinition, inv, simres, fig0)
    first = redefinition

    def verified(alt):
        """(inversion, simulation, figures) of ``alt`` driven by the exact periodic motion,
        or None when its run is not finite."""
        inv_b = motion_inversion(system, part, design, ref, actual, alt, t, integrator)
        if not np.all(np.isfinite(inv_b.f)):
            return None
        sim_b = simulate(
            system, inv_b.f, h, integrator=integrator, hold=sim.hold, method=_sim_method(system)
        )
        if not np.all(np.isfinite(sim_b.z)):
            return None
        return inv_b, sim_b, figures(sim_b.z)

    alts = [
        alt
        for alt in _alternatives(system, part, actual, ref, design, redefinition, fig0, bound)
        if integrator != "rk4"
        or alt.modes is not None
        or rk4_stable(alt.internal.state_matrices()[0], h)[0]
    ]
    helpers = [spawn(verified, alt) for alt in alts[1:]] if spawn is not None else []
    try:
        runs = [verified(alt) for alt in alts[: 1 if helpers else len(alts)]]
    except BaseException:
        for hd in helpers:
            if hasattr(hd, "cancel"):
                hd.cancel()  # reaps a child that would otherwise compute for nobody
        raise
    runs += [hd.result() for hd in helpers]
    for alt, run in zip(alts, runs, strict=True):
        if run is None:
            continue
        inv_b, sim_b, fig = run
        if rank(fig) < best[0]:
            best = (rank(fig), alt, inv_b, sim_b, fig)
    if best[1] is first:
        return redefinition, inv, simres
    _, alt, inv, simres, fig = best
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


def _redefine(
    system,
    part,
    actual,
    ref: Reference,
    design: FeederDesign,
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
    rd = design.redefinition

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
            cache=cache,
            progress=progress,
        )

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
                f"the set bound max_pole = {max_pole:g} rad/s could not be met ({first.message}); "
                "solved with the "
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
    fb = _collocated(
        system,
        part,
        actual,
        ref,
        design,
        max(bound, max_pole, 1.0001 * plant_fastest),
        f"the zero assignment failed ({red.message})",
    )
    bound_note = (
        "set"
        if not set_bound or bound == max_pole
        else f"integrator (the set bound {max_pole:g} rad/s could not be met)"
    )
    return replace(
        fb,
        evaluations=red.evaluations,
        seconds=fb.seconds + red.seconds,
        bound=bound_note,
        zeros=red.zeros,
    )


def _collocated(system, part, actual, ref: Reference, design: FeederDesign, bound, reason):
    """``collocated_redefinition`` with the design's reference and redefinition settings."""
    rd = design.redefinition
    return collocated_redefinition(
        system,
        part,
        actual,
        ref.omega,
        ref.gains(design.outputs),
        ref.shape_coefficients(rd.harmonics),
        sigma=rd.sigma,
        max_pole=bound,
        harmonics=rd.harmonics,
        reason=reason,
    )


def _alternatives(
    system, part, actual, ref: Reference, design: FeederDesign, red: Redefinition, fig, bound: float
):
    """Other stabilizing fictitious outputs for the verification to compare with ``red``
    (whose run gave ``fig`` = last-period and whole-run relative errors), all driven by the
    exact periodic motion (``drive = "motion"``: exact in steady state for any stable map):
    the assigned map over every harmonic the yardsticks carry (when ``red`` follows fewer, or
    is driven by the outputs) and the collocated output."""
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
    if red.S_tilde.shape != system.B.T.shape or not np.array_equal(red.S_tilde, system.B.T):
        fb = _collocated(
            system,
            part,
            actual,
            ref,
            design,
            bound,
            f"the verification ({100 * fig[0].max():.3g} % over the last period, "
            f"{100 * fig[1].max():.3g} % over the run)",
        )
        if fb.success:
            out.append(fb)
    return out


def motion_inversion(
    system: MechanicalSystem,
    part,
    design: FeederDesign,
    ref: Reference,
    actual: OutputMap,
    red: Redefinition,
    t: np.ndarray,
    integrator: str,
    ramp_periods: float | None = None,
):
    """The causal inversion (Eqs. 9, 6, 10) of a redefinition driven by the exact periodic
    motion, by superposition: the ramped exact motion z_d(t) (``motion_drive`` with D = I),
    whose forces B_A^-1 Q_A^T (M z_d'' + C z_d' + K z_d) (Eq. 10) are analytic, plus the
    deviation integrated from rest through Eq. 9 with the fictitious map, driven by what z_d
    leaves of eta_des (eta_des - S z_d: the harmonics beyond the drive's and the ramp) and by
    what z_d leaves of the unactuated rows of Eq. 3 while it ramps in.  The same chain as
    integrating the whole drive, but the time integration carries only the deviation, so an
    ill-conditioned Eq. 9 (a stiff, non-normal companion form) costs its relative accuracy
    on that small part alone."""
    kw = dict(harmonics=red.drive_harmonics, ramp_periods=ramp_periods)
    n = system.n
    series = motion_drive(system, design, ref, actual, None, D=np.eye(n), with_desired=False, **kw)
    seen = {}

    def zd_fn(tt):
        # each grid (the steps, RK4's half steps) is asked for twice: computed once
        key = (len(tt), float(tt[0]), float(tt[-1]))
        if key not in seen:
            seen[key] = series(tt)
        return seen[key]

    S = actual.S

    def rest(tt):
        """eta_des - S z_d (and its derivatives)."""
        e, de, dde = ref.desired(design.outputs, tt)
        zz, dzz, ddzz = zd_fn(tt)
        return e - S @ zz, de - S @ dzz, dde - S @ ddzz

    na = part.n_a
    QA, QU = part.Q[:, :na], part.Q[:, na:]
    PU = [QU.T @ system.M, QU.T @ system.C, QU.T @ system.K]

    ramp_end = ramp_seconds(design, ref, ramp_periods)

    def residual(tt):
        """Q_U^T (M z_d'' + C z_d' + K z_d): z* meets the unactuated rows, so only the ramp
        leaves a residual (computed there alone)."""
        zz, dzz, ddzz = zd_fn(tt)
        out = np.zeros((PU[0].shape[0], len(tt)))
        on = tt < ramp_end * (1 + 1e-12)
        out[:, on] = PU[0] @ ddzz[:, on] + PU[1] @ dzz[:, on] + PU[2] @ zz[:, on]
        return out

    ab = rayleigh(system) if red.modes is not None else None
    if ab is not None:
        dev = _modal_deviation(system, part, red, rest, residual, t, *ab)
    else:
        dev = causal_inversion(
            part,
            red.fictitious_map,
            red.internal,
            rest,
            t,
            integrator=integrator,
            unactuated=residual,
        )
    z, dz, ddz = zd_fn(t)
    F = [np.linalg.solve(part.B_A, QA.T @ X) for X in (system.M, system.C, system.K)]
    fd = F[0] @ ddz + F[1] @ dz + F[2] @ z  # Eq. 10 on z_d, rows of the actuated part only
    zp = dev.z_planned + z.T
    return replace(dev, f=dev.f + fd.T, z_planned=zp, q_A=zp @ QA, q_U=zp @ QU)


# coordinates from which the verification takes the lifted response (a 100-element tray's
# 412 states: 0.65 s against the blocked scan's 1.56 s); below, the blocked scan the shipped
# session was made with (the two agree to round-off, tested in test_simulation)
LIFTED_FROM = 60


def _sim_method(system) -> str:
    return "lifted" if system.n >= LIFTED_FROM else "blocked"


def _modal_deviation(system, part, red, rest, residual, t, alpha: float, beta: float):
    """Eq. 9 for the deviation in the assigned kernel's own modes (Rayleigh damping).

    With delta = N x + Pi e (N the kernel's eigenvectors, ``red.modes``; Pi a right inverse
    of S~; e what the fictitious output must follow), the unactuated rows of Eq. 3 read
    G (x'' + (alpha + beta W) x' + W x) = b with G = Q_U^T M N and W = diag(w): one scalar
    second-order equation per mode, each discretized exactly (first-order hold) and run as
    its own small recurrence.  The companion form of Eq. 9 mixes modes a million times apart
    in speed (its eigenvectors' condition reaches 1e9 on long trays); the modes do not.
    Exact in time whatever ``simulation.integrator`` (which the verification keeps)."""
    from .inversion import Inversion
    from .simulation import _scan_many

    h = float(t[1] - t[0])
    na = part.n_a
    QA, QU = part.Q[:, :na], part.Q[:, na:]
    M, C, K = system.M, system.C, system.K
    St = red.S_tilde
    Pi = St.T @ np.linalg.inv(St @ St.T)
    e, de, dde = rest(t)
    # the small maps first: every product with a [n x len(t)] array is one thin product
    b = -residual(t) - (QU.T @ M @ Pi) @ dde - (QU.T @ C @ Pi) @ de - (QU.T @ K @ Pi) @ e
    N, W = red.modes, red.modal_w
    GM = QU.T @ M @ N
    if np.abs(N.imag).max() == 0.0:  # every mode real: real arithmetic, a quarter the work
        phi = np.linalg.solve(GM.real, b).astype(complex)
    else:
        phi = np.linalg.solve(GM, b.astype(complex))  # [N_U x len(t)]
    # a real mode: its state [x, x']; a complex pair: the member with Im w > 0 alone, its
    # state realified [Re x, Re x', Im x, Im x'] (the other member is its conjugate)
    tol = 1e-12 * np.abs(W).max()
    real = np.array([j for j, w in enumerate(W) if abs(w.imag) <= tol], dtype=int)
    cplx = np.array([j for j, w in enumerate(W) if w.imag > tol], dtype=int)
    xr, dxr = _mode_states(W[real].real, phi[real].real[:, :, None], alpha, beta, h, _scan_many)
    uc = np.stack([phi[cplx].real, phi[cplx].imag], axis=2)
    Xc, dXc = _mode_states(W[cplx], uc, alpha, beta, h, _scan_many)
    xc, dxc = Xc[0] + 1j * Xc[1], dXc[0] + 1j * dXc[1]
    wr, wc = W[real].real[:, None], W[cplx][:, None]
    ddxr = phi[real].real - (alpha + beta * wr) * dxr - wr * xr
    ddxc = phi[cplx] - (alpha + beta * wc) * dxc - wc * xc
    Nr, Nc = N[:, real].real, 2.0 * N[:, cplx]  # a pair: N_j x_j plus its conjugate
    F = [np.linalg.solve(part.B_A, QA.T @ X) for X in (M, C, K)]

    def through(Amap, er, xr_, xc_):
        """Amap (Pi e + N_r x_r + Re(N_c x_c)), the maps multiplied first."""
        Nc_ = Amap @ Nc
        return (Amap @ Pi) @ er + (Amap @ Nr) @ xr_ + Nc_.real @ xc_.real - Nc_.imag @ xc_.imag

    I = np.eye(system.n)
    # Eq. 10, its actuated rows only: the forces from the modes, never from dz', dz''
    f = through(F[0], dde, ddxr, ddxc) + through(F[1], de, dxr, dxc) + through(F[2], e, xr, xc)
    zp = through(I, e, xr, xc).T
    return Inversion(t=t, f=f.T, q_U=zp @ QU, q_A=zp @ QA, z_planned=zp)


def _mode_states(w, u, alpha, beta, h, scan):
    """x, x' of the modes x'' + (alpha + beta w) x' + w x = u from rest, each mode exactly
    discretized (first-order hold) and run as its own recurrence in one stacked scan.

    ``w`` [S] real, or complex with the state realified; ``u`` [S x len(t) x m] (m = 1
    real, 2 the real and imaginary parts).  Returns x, x' [S x len(t)], or for complex w
    [2 x S x len(t)] each (real, imaginary)."""
    from .simulation import exact_discretization

    S, K1, m = u.shape
    if S == 0:
        z = np.zeros((0, K1))
        return (z, z) if m == 1 else (np.zeros((2, 0, K1)), np.zeros((2, 0, K1)))
    n = 2 * m
    Phi = np.empty((S, n, n))
    G0 = np.empty((S, n, m))
    G1 = np.empty((S, n, m))
    for s, wj in enumerate(w):
        Ac = np.array([[0.0, 1.0], [-wj, -(alpha + beta * wj)]])
        if m == 2:
            A = np.block([[Ac.real, -Ac.imag], [Ac.imag, Ac.real]])
            Bu = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
        else:
            A, Bu = Ac.real, np.array([[0.0], [1.0]])
        d = exact_discretization(A, Bu, h, "foh")
        Phi[s], G0[s], G1[s] = d.Phi, d.G0, d.G1
    v = u[:, :-1] @ G0.transpose(0, 2, 1) + u[:, 1:] @ G1.transpose(0, 2, 1)
    X = scan(Phi, v, np.zeros((S, n)), 32)  # [S x len(t) x n]; long blocks suit tiny n
    if m == 1:
        return X[:, :, 0], X[:, :, 1]
    return X[:, :, [0, 2]].transpose(2, 0, 1), X[:, :, [1, 3]].transpose(2, 0, 1)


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
    """``red``, or when ``red`` predicts a steady error RMS above
    ``redefinition.steady_tolerance`` of an imposed output's desired RMS: the same output
    driven by the exact motion over every harmonic the yardsticks carry (for an assigned
    output that follows fewer), else the collocated fallback (exact in steady state, when
    admissible)."""
    rd = design.redefinition
    if red.drive == "motion" and red.drive_harmonics is None:
        return red
    if rd.fallback != "collocated" and red.drive != "motion":
        return red
    # the steady state over all the harmonics the yardsticks carry, not only the redefinition's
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
        f"the assigned output predicts (over {len(orders) - 1} harmonics) a steady error RMS of "
        f"{100 * rel[worst]:.3g} % of {design.outputs[worst]}'s desired RMS "
        f"(steady_tolerance {100 * rd.steady_tolerance:g} %)"
    )
    if red.drive == "motion":
        return replace(
            red,
            drive_harmonics=None,
            message=f"{red.message}; followed over all {len(orders) - 1} harmonics: {why} "
            f"with {red.drive_harmonics}",
        )
    fb = _collocated(system, part, actual, ref, design, bound, why)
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


# d^j z*/ds^j, j = 1..ENVELOPE_TERMS, in the soft start's motion (``motion_drive``).  Measured on
# generated feeders 0 and 5 (worst output's whole-run error over its desired RMS): 0 terms
# 9.1 % / 9.1 %, 1 term 1.4 % / 1.2 %, 2 terms 6.2 % / 3.1 %, 3 terms 9.0 % / 5.2 % (the higher
# envelope derivatives jump at both ends of the quintic ramp, and their finite differences are
# rougher): one term
ENVELOPE_TERMS = 1


def ramp_seconds(design: FeederDesign, ref: Reference, ramp_periods: float | None = None) -> float:
    """How long the exact motion takes to ramp in [s]: the soft start's envelope, or without
    one ``ramp_periods`` (None: ``yardsticks.ramp_periods``) periods."""
    if ref.soft_start > 0:
        return ref.soft_start
    ramp = design.yardsticks.ramp_periods if ramp_periods is None else ramp_periods
    return ramp * ref.period


def motion_drive(
    system: MechanicalSystem,
    design: FeederDesign,
    ref: Reference,
    actual: OutputMap,
    S_tilde: np.ndarray,
    terms: int = ENVELOPE_TERMS,
    harmonics: int | None = None,
    ramp_periods: float | None = None,
    *,
    D: np.ndarray | None = None,
    with_desired: bool = True,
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
    make the start-up follow the envelope instead of lagging it; j = 0 alone is w(t) z*_p(t).
    The series stops at ``terms``: the rest is the start-up error, which the stable internal
    dynamics then settles (see ``ENVELOPE_TERMS``).  With eta_des analytic in place of its
    truncated series, eta~ = eta_des + (S~ - S) z.  Once w = 1 the chain settles on z* exactly.
    Without a soft start the envelope is the yardsticks' ramp-in.

    Parameters
    ----------
    system : MechanicalSystem
        The assembly (Eq. 1).
    design : FeederDesign
        The design (outputs, ``yardsticks.tolerance`` and ``ramp_periods``).
    ref : Reference
        Its reference.
    actual : OutputMap
        The imposed outputs' map S (Eq. 5).
    S_tilde : ndarray
        The fictitious output map S~ (Eq. 8).
    terms : int
        The envelope derivatives kept, 0 to 3.
    harmonics : int, optional
        How many harmonics z* follows exactly (the rest of eta_des drives eta~ as is); None:
        those the yardsticks carry (``yardsticks.tolerance``).
    ramp_periods : float, optional
        Without a soft start, the ramp-in of z* [periods]; None: ``yardsticks.ramp_periods``.
    D : ndarray, optional
        The map applied to the series instead of S~ - S (the identity gives the ramped exact
        motion z(t) itself, [N x len(t)]; -S the part of eta_des the series leaves).
    with_desired : bool
        Add eta_des(t) (the drive); False returns the series alone.

    Returns
    -------
    callable
        ``eta_fn(t) -> (eta~, eta~', eta~'')``, each [N_A x len(t)], for the causal inversion
        (Eqs. 9, 6, 10) with the fictitious map itself.
    """
    K = harmonics or min(harmonics_for_tolerance(ref, design.yardsticks.tolerance), 400)
    orders = np.arange(K + 1)  # consecutive: the series' exponentials by recurrence
    s = harmonic_s(ref.omega, orders)
    E = ref.phasors(design.outputs, orders)
    D = np.asarray(S_tilde) - actual.S if D is None else np.asarray(D, float)
    dw_ = min(1.0, 5e-3 * ref.omega)  # finite-difference step along the imaginary axis [rad/s]
    zs = [exact_inverse(system, actual.S, s + 1j * m * dw_, E)[1] for m in (-2, -1, 0, 1, 2)]
    # d^j/ds^j = (-i)^j d^j/domega^j, five-point stencils
    d1 = (zs[0] - 8 * zs[1] + 8 * zs[3] - zs[4]) / (12 * dw_)
    d2 = (-zs[0] + 16 * zs[1] - 30 * zs[2] + 16 * zs[3] - zs[4]) / (12 * dw_**2)
    d3 = (-zs[0] + 2 * zs[1] - 2 * zs[3] + zs[4]) / (2 * dw_**3)
    derivs = [zs[2], -1j * d1, -d2, 1j * d3][: terms + 1]
    fact = [1.0, 1.0, 2.0, 6.0]
    P = [(Z @ D.T) / fact[j] for j, Z in enumerate(derivs)]  # [K+1 x N_A] each
    Ts = ramp_seconds(design, ref, ramp_periods)
    # the quintic 10u^3 - 15u^4 + 6u^5 and its derivatives in u
    qd = [np.polynomial.Polynomial([0, 0, 0, 10, -15, 6]).deriv(m) for m in range(6)]

    def envelope(t, m):
        """d^m w / dt^m (w = 1 after the ramp, 0 before)."""
        u = np.clip(t / Ts, 0.0, 1.0)
        if m == 0:
            return qd[0](u)
        return np.where((t > 0) & (t < Ts), qd[m](u) / Ts**m, 0.0)

    na = D.shape[0]
    # every term and derivative in one right factor: [K+1 x (terms * 3 * na)]
    R = np.concatenate([(s**r)[:, None] * Pj for Pj in P for r in range(3)], axis=1)

    R0 = R[:, : 3 * na]  # the j = 0 term alone: all there is once the ramp is over

    def series(t, RR, nterms):
        """g_j^(r)(t) for j < nterms, time-major [len(t) x nterms x 3 x na]."""
        g = np.empty((len(t), nterms, 3, na))
        flat = g.reshape(len(t), -1)
        for a in range(0, len(t), 8192):  # chunks: no [len(t) x K] matrix over the whole run
            # s = j k w_F, k = 0..K: e^{st} = (e^{j w_F t})^k, one cos and sin per sample
            base = np.exp(1j * ref.omega * t[a : a + 8192])
            ex = np.empty((len(base), len(s)), complex)
            ex[:, 0] = 1.0
            for k in range(1, len(s)):
                ex[:, k] = ex[:, k - 1] * base
            flat[a : a + 8192] = ex.real @ RR.real - ex.imag @ RR.imag
        return g

    def fn(t):
        t = np.asarray(t, float)
        e, de, dde = (np.zeros((len(t), na)) for _ in range(3))
        ramp = t < Ts
        if ramp.any():
            tr = t[ramp]
            g = series(tr, R, len(P))
            w = [envelope(tr, m)[:, None] for m in range(len(P) + 2)]
            for j in range(len(P)):
                g0, g1, g2 = g[:, j, 0], g[:, j, 1], g[:, j, 2]
                e[ramp] += w[j] * g0
                de[ramp] += w[j + 1] * g0 + w[j] * g1
                dde[ramp] += w[j + 2] * g0 + 2 * w[j + 1] * g1 + w[j] * g2
        if (~ramp).any():  # w = 1, its derivatives 0
            g = series(t[~ramp], R0, 1)
            e[~ramp], de[~ramp], dde[~ramp] = g[:, 0, 0], g[:, 0, 1], g[:, 0, 2]
        if with_desired:
            e0, de0, dde0 = ref.desired(design.outputs, t)
            return e0 + e.T, de0 + de.T, dde0 + dde.T
        return e.T, de.T, dde.T

    return fn
