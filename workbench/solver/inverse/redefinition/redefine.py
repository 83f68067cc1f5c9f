"""The output redefinition of one design (Eqs. 8-9): exact, manual or assigned in closed form.

``output_redefinition`` checks the exact output first (Eq. 7: regular, every pole within the
limits), then, in mode "auto", assigns the zeros (``assignment``).  The result carries the
poles before and after, the spillover on the stable exact poles, the predicted steady error
per harmonic (``frequency.causal_chain``) and the force gain; a design that cannot be
redefined is reported (``success`` False), not raised.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ...model.assembly import MechanicalSystem
from ...model.settings import RedefinitionSettings
from ..frequency import harmonic_chain
from ..internal import InternalDynamics, internal_dynamics
from ..partition import OutputMap, Partition, SingularOutputError, output_map
from .assignment import AssignmentError, assign_zeros
from .cache import RedefinitionCache, redefinition_key
from .result import Redefinition, spillover
from .zeros import PoleLimits, exact_zeros

__all__ = ["force_gain", "output_redefinition", "translating_mass"]


def translating_mass(system: MechanicalSystem) -> float:
    """The mass that x_t carries [kg] (the trace of M without an x_t)."""
    i = system.positions.get("xt")
    if i is not None:
        return float(system.M[i, i])
    return float(np.trace(system.M))


def force_gain(system: MechanicalSystem, part: Partition, actual: OutputMap, S_tilde) -> float:
    """||G_inf||_F [kg]: the high-frequency gain from eta~'' to the forces of the chain
    (Eqs. 9, 6, 10 as s -> infinity: z~ = M^-1 B (S~ M^-1 B)^-1 eta~), inf when S~ M^-1 B
    is singular."""
    na = part.n_a
    QA, QU = part.Q[:, :na], part.Q[:, na:]
    M = system.M
    GAi = np.linalg.inv(actual.Gamma_A)
    Fi = np.linalg.solve(part.B_A, QA.T @ M)
    Ginf = np.linalg.solve(M, system.B)
    ZU = (QU - QA @ GAi @ actual.Gamma_U) @ QU.T
    try:
        inv = np.linalg.inv(np.asarray(S_tilde) @ Ginf)
    except np.linalg.LinAlgError:
        return float("inf")
    return float(np.linalg.norm(Fi @ QA @ GAi + Fi @ ZU @ Ginf @ inv))


def _describe(poles, limits: PoleLimits, gain: float, bound: float) -> str:
    p = np.asarray(poles if not isinstance(poles, InternalDynamics) else poles.poles, complex)
    r = np.abs(p)
    fast = r > limits.fast_pole
    zeta = float(np.min(-p.real[fast] / r[fast])) if fast.any() else 1.0
    return (
        f"max real part {p.real.max():.4g} 1/s (required <= {-limits.sigma:g}), "
        f"max |pole| {r.max():.4g} rad/s (bound {limits.max_pole:g}), "
        f"least damping ratio {zeta:.3g} above {limits.fast_pole:g} rad/s "
        f"(required >= {limits.min_damping:g}), force gain {gain:.4g} kg (bound {bound:.4g})"
    )


def output_redefinition(
    system: MechanicalSystem,
    part: Partition,
    actual: OutputMap,
    omega: float,
    gains: np.ndarray,
    shape_coefficients: np.ndarray,
    settings: RedefinitionSettings | None = None,
    *,
    max_pole: float | None = None,
    cache: RedefinitionCache | None = None,
    progress=None,
    exact: InternalDynamics | None = None,
    check_harmonics: int | None = None,
) -> Redefinition:
    """Choose the fictitious output eta~ = S~ z (Eq. 8) that makes Eq. 9 regular and stable.

    Parameters
    ----------
    system, part, actual : MechanicalSystem, Partition, OutputMap
        The feeder (Eq. 1), its QR partition (Eqs. 2-3) and the real outputs (Eq. 5).
    omega : float
        The reference's fundamental [rad/s].
    gains : ndarray [N_A]
        Amplitude of each output's desired motion.
    shape_coefficients : ndarray
        Fourier coefficients c_0..c_H of the reference shape (Eq. 11): E_k = 2 gains c_k
        (E_0 = gains c_0); the first ``settings.harmonics`` enter the predicted error.
    settings : RedefinitionSettings, optional
        ``mode`` ("auto", "none", "manual" with ``matrix``), ``sigma``, ``min_damping``,
        ``fast_pole``, ``max_force_gain``, ``zero_spread`` and ``harmonics``.
    max_pole : float, optional
        Bound on |pole| of Eq. 9 [rad/s]; None: ``settings.max_pole``, which must be set.
    cache : RedefinitionCache, optional
        Returns the result for inputs seen before (the same result).
    progress : callable, optional
        ``progress(event)`` receives one ``{"stage": "done", ...}`` event.
    exact : InternalDynamics, optional
        Eq. 7 for ``actual``, when already computed (``internal_dynamics(part, actual)``).
    check_harmonics : int, optional
        Also predict the steady error RMS over harmonics 0..``check_harmonics`` (say all the
        yardsticks carry; ``shape_coefficients`` must reach that order): ``check_rms``.

    Returns
    -------
    Redefinition
        S~, Eq. 9 for it, the exact internal dynamics (Eq. 7), the predicted steady error
        and motion, the zeros' assignment and the force gain.

    Examples
    --------
    >>> from workbench.modelfile import load_model
    >>> from workbench.solver.model.assembly import assemble
    >>> from workbench.solver.inverse.partition import partition, output_map
    >>> from workbench.solver.model.reference import Reference
    >>> d = load_model("models/paper-feeder.toml")
    >>> sys_, ref = assemble(d), Reference(d.reference)
    >>> part = partition(sys_)
    >>> actual = output_map(part, sys_.selection(d.outputs))
    >>> red = output_redefinition(sys_, part, actual, ref.omega, ref.gains(d.outputs),
    ...                           ref.shape_coefficients(12), d.redefinition)
    >>> red.success, bool(red.stabilized_poles.real.max() <= -d.redefinition.sigma)
    (True, True)
    """
    t0 = time.perf_counter()
    st = settings if settings is not None else RedefinitionSettings()
    max_pole = st.max_pole if max_pole is None else max_pole
    if max_pole is None:
        raise ValueError(
            "redefinition.max_pole: not set; pass the bound the integrator follows "
            "(redefinition.integrator_pole_bound)"
        )
    max_pole = float(max_pole)
    n_all = max(int(st.harmonics), -1 if check_harmonics is None else int(check_harmonics)) + 1
    if len(shape_coefficients) < n_all:
        raise ValueError(
            f"shape_coefficients: {len(shape_coefficients)} given, orders 0..{n_all - 1} needed "
            "(redefinition.harmonics and check_harmonics)"
        )
    limits = PoleLimits(
        sigma=float(st.sigma),
        max_pole=max_pole,
        min_damping=float(st.min_damping),
        fast_pole=float(st.fast_pole) if st.fast_pole is not None else 0.1 * max_pole,
    )
    bound = (
        float(st.max_force_gain)
        if st.max_force_gain is not None
        else 50.0 * translating_mass(system)
    )
    key = None
    if cache is not None:
        coeffs = np.asarray(shape_coefficients)[:n_all]
        key = redefinition_key(
            system,
            actual.S,
            omega,
            gains,
            coeffs,
            {"settings": st, "max_pole": max_pole, "check_harmonics": check_harmonics},
        )
        hit = cache.get(key)
        if hit is not None:
            if progress is not None:
                progress(
                    {
                        "stage": "done",
                        "fraction": 1.0,
                        "evaluations": 0,
                        "text": "redefinition: this design was solved before (cache)",
                    }
                )
            return replace(hit, cached=True, seconds=time.perf_counter() - t0)
    if exact is None:
        exact = internal_dynamics(part, actual)
    red = _redefine(
        system,
        part,
        actual,
        omega,
        gains,
        shape_coefficients,
        st,
        limits,
        bound,
        exact,
        check_harmonics,
    )
    red = replace(red, seconds=time.perf_counter() - t0)
    if cache is not None:
        cache.put(key, red)
    if progress is not None:
        progress(
            {
                "stage": "done",
                "fraction": 1.0,
                "evaluations": red.evaluations,
                "text": f"redefinition: {red.message}",
            }
        )
    return red


def _rms(orders, error) -> np.ndarray:
    """The steady RMS per output of error phasors at ``orders`` (Parseval, k = 0 once)."""
    w = np.where(np.asarray(orders) == 0, 1.0, 0.5)[:, None]
    return np.sqrt(np.sum(w * np.abs(error) ** 2, axis=0))


def _redefine(
    system, part, actual, omega, gains, shape_coefficients, st, limits, bound, exact, check
):
    orders = np.arange(0, st.harmonics + 1)
    # one steady state over every harmonic asked for: the prediction's and the check's
    every = np.arange(max(len(orders), 0 if check is None else check + 1))
    c = np.asarray(shape_coefficients)[: len(every)]
    E_all = np.outer(np.where(every == 0, 1.0, 2.0) * c, gains)  # [K+1 x N_A]
    E = E_all[: len(orders)]

    def result(success, message, S_tilde, **kw):
        fmap = idyn = None
        modal = kw.get("modal_w")  # given with its pairs' poles, ``modal_poles``
        try:
            fmap = output_map(part, S_tilde, what="fictitious output")
            idyn = internal_dynamics(part, fmap)
        except (SingularOutputError, np.linalg.LinAlgError):
            idyn = None
            if modal is None or fmap is None:
                success = False
        if idyn is not None and not (idyn.regular and np.all(np.isfinite(idyn.poles))):
            idyn = None  # the q_U form of Eq. 9 (ill-conditioned on long trays): not needed
        usable = fmap is not None and (idyn is not None or modal is not None)
        poles = (
            kw["modal_poles"]
            if modal is not None
            else (idyn.poles if idyn is not None else np.array([], complex))
        )
        red = Redefinition(
            success=bool(success) and usable,
            message=message,
            mode=st.mode,
            S_tilde=np.asarray(S_tilde, float),
            fictitious_map=fmap,
            internal=idyn,
            exact=exact,
            orders=orders,
            predicted_error=np.full_like(E, np.nan),
            predicted_rms=np.full(E.shape[1], np.nan),
            spillover=spillover(exact.poles, poles),
            max_pole=limits.max_pole,
            force_gain_bound=bound,
            **kw,
        )
        if not usable:
            return red
        # the steady state of the chain for its drive, harmonic by harmonic (Eqs. 9, 6, 10, 1)
        chain = harmonic_chain(system, part, actual, red, omega, every, E_all)
        n = len(orders)
        return replace(
            red,
            predicted_error=chain.error[:n].copy(),
            predicted_rms=_rms(orders, chain.error[:n]),
            steady_s=chain.s[:n].copy(),
            steady_z=chain.z[:n].copy(),
            check_harmonics=check,
            check_rms=None if check is None else _rms(every[: check + 1], chain.error[: check + 1]),
        )

    S = actual.S
    exact_ok = exact.regular and exact.poles.size > 0 and limits.admits(exact.poles)
    if st.mode == "none" or (st.mode == "auto" and exact_ok):
        if not exact.regular:
            return result(
                False,
                "the exact internal dynamics is singular (a descriptor system); an exact causal "
                "inversion is impossible: use redefinition.mode = 'auto'",
                S,
            )
        g = force_gain(system, part, actual, S)
        if not exact_ok:
            return result(
                False,
                "the exact internal dynamics misses the settings: "
                + _describe(exact, limits, g, bound)
                + "; use redefinition.mode = 'auto' or relax them",
                S,
                force_gain=g,
            )
        return result(
            True,
            "exact inversion: the internal dynamics is regular and stable with the required margin",
            S,
            force_gain=g,
        )
    if st.mode == "manual":
        St = np.asarray(st.matrix, float)
        try:
            idyn = internal_dynamics(part, output_map(part, St, what="redefinition.matrix"))
        except (SingularOutputError, np.linalg.LinAlgError) as exc:
            return result(False, f"the given fictitious output is singular: {exc}", St)
        if not idyn.regular:
            return result(
                False, "the given fictitious output leaves the internal dynamics singular", St
            )
        g = force_gain(system, part, actual, St)
        ok = limits.admits(idyn.poles) and g <= bound
        head = (
            "the given fictitious output is admissible: "
            if ok
            else "the given fictitious output does not reach the margin: "
        )
        return result(ok, head + _describe(idyn, limits, g, bound), St, force_gain=g)

    ab = system.rayleigh
    if ab is None:
        return result(
            False,
            "the zero assignment needs Rayleigh damping (C = alpha M + beta K); this model's C "
            "is not of that form",
            S,
        )
    alpha, beta = ab
    structure = exact_zeros(system, part, S, alpha, beta, limits, float(st.zero_spread))
    try:
        a = assign_zeros(system, part, actual, structure, alpha, beta, limits, bound)
    except AssignmentError as exc:
        return result(False, f"zero assignment: {exc}", S)
    modal_poles, admitted = limits.pairs(a.modal_w, alpha, beta)
    red = result(
        True,
        "",
        a.S_tilde,
        zeros=a.zeros,
        force_gain=a.force_gain,
        evaluations=a.evaluations,
        drive="motion",
        drive_harmonics=int(st.harmonics),
        drive_omega=float(omega),
        modes=a.modes,
        modal_w=a.modal_w,
        modal_poles=modal_poles,
    )
    if red.fictitious_map is None:
        return replace(red, success=False, message="zero assignment: Gamma~_A is singular")
    moved = [z for z in a.zeros if z["kind"] != "kept"]
    text = ", ".join(
        f"{'inf' if z['exact'] is None else format(z['exact'].real, '.4g')} -> "
        f"{z['assigned'].real:.4g}"
        for z in moved
    )
    kept = sum(z["kind"] == "kept" for z in a.zeros)
    gain_note = (
        f"; the force gain bound {bound:.4g} kg cannot be met: relaxed to {a.force_gain:.4g} kg"
        if a.gain_relaxed
        else ""
    )
    message = (
        f"zeros assigned in closed form: {kept} kept, moved (w [(rad/s)^2]) {text}; driven by "
        f"the exact periodic motion over {st.harmonics} harmonics; "
        + _describe(red.modal_poles, limits, a.force_gain, bound)
        + gain_note
    )
    # the assigned pairs are Eq. 9's poles (``Redefinition.stabilized_poles``)
    return replace(
        red,
        success=admitted,
        message=message,
        bound="force gain relaxed" if a.gain_relaxed else "",
    )
