"""The collocated fallback eta~ = B^T z (Eqs. 8-9) and the chain's steady state per harmonic.

The collocated output is driven by the exact periodic motion; the causal chain's steady state
for any redefinition is Eqs. 9, 6, 10 and 1 harmonic by harmonic."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ...model.assembly import MechanicalSystem
from ..frequency import ChainResponse, causal_chain, exact_inverse, harmonic_s, receptance_B
from ..internal import internal_dynamics
from ..partition import OutputMap, Partition, SingularOutputError, output_map
from .result import Redefinition, spillover

__all__ = ["collocated_redefinition", "drive_phasors", "motion_chain", "steady_chain"]


def collocated_redefinition(
    system: MechanicalSystem,
    part: Partition,
    actual: OutputMap,
    omega: float,
    gains: np.ndarray,
    shape_coefficients: np.ndarray,
    *,
    sigma: float,
    max_pole: float,
    harmonics: int,
    reason: str = "",
) -> Redefinition:
    """The collocated fictitious output eta~ = B^T z, driven by the exact periodic motion.

    B^T z is each actuator mass's displacement along its throw (the coordinate its force
    does work on: s_i + sin(theta) y_node + cos(theta) x_t with the force on the frame).  With
    B = Q_A R (the QR of Eq. 2), B^T Q_U = 0, so Gamma~_U = 0 and Eq. 9 becomes the structure
    with the actuator coordinates held, Mt~ = M_UU = Q_U^T M Q_U (likewise C, K): symmetric
    positive definite, hence always regular, and stable whenever C restricted to that
    subspace is positive definite (Rayleigh damping with alpha or beta > 0).  Its poles need
    not reach -sigma (an overdamped slow mode lies near -omega_i^2 / alpha).

    Driven by eta~_des = B^T z*(t) (z* the exact periodic motion for eta_des, Eq. 3 in the
    frequency domain, ramped by the reference's soft start; ``drive = "motion"``), the
    chain's unique periodic steady state is z*, so the real outputs are tracked exactly in
    steady state (``predicted_error`` ~ 0 up to rounding); only the start-up transient,
    which settles with the slowest pole, remains.  The map uses the coordinates s_i, the
    actuator nodes' y and x_t, beyond the default ``allowed`` ones.

    Parameters
    ----------
    system, part, actual : MechanicalSystem, Partition, OutputMap
        Eq. 1, its partition (Eqs. 2-3) and the real outputs (Eq. 5).
    omega, gains, shape_coefficients
        The reference's fundamental [rad/s], amplitudes and shape coefficients (Eq. 11).
    sigma : float
        The margin [1/s] the poles are reported against (not required of this output;
        ``redefinition.sigma``).
    max_pole : float
        Bound on |pole| [rad/s]; a faster pole fails.
    harmonics : int
        Harmonics of the predicted steady error (``redefinition.harmonics``).
    reason : str
        Why the fallback is taken (for the message).

    Returns
    -------
    Redefinition
        ``drive = "motion"``, S~ = B^T, Eq. 9 for it, the predicted error (about zero) and
        ``success`` False with the reason when its internal dynamics is not stable.
    """
    t0 = time.perf_counter()
    exact = internal_dynamics(part, actual)
    orders = np.arange(0, harmonics + 1)
    c = np.asarray(shape_coefficients)[: harmonics + 1]
    E = np.outer(np.where(orders == 0, 1.0, 2.0) * c, gains)
    s = harmonic_s(omega, orders)
    St = np.array(system.B, float).T
    head = (
        "collocated fallback (eta~ = B^T z, driven by the exact periodic motion; uses s_i, "
        "the actuator nodes' y and x_t)"
    )
    if reason:
        head += f" after {reason}"

    def out(success, message, fmap=None, idyn=None, chain=None):
        err = np.full_like(E, np.nan) if chain is None else chain.error
        rms = np.full(E.shape[1], np.nan) if chain is None else chain.error_rms()
        poles = idyn.poles if idyn is not None else np.array([], complex)
        return Redefinition(
            success=success,
            message=message,
            mode="auto",
            S_tilde=St,
            fictitious_map=fmap,
            internal=idyn,
            exact=exact,
            orders=orders,
            predicted_error=err,
            predicted_rms=rms,
            spillover=spillover(exact.poles, poles),
            seconds=time.perf_counter() - t0,
            drive="motion",
            max_pole=float(max_pole),
            fallback=reason or "collocated",
        )

    try:
        fmap = output_map(part, St, what="collocated output")
        idyn = internal_dynamics(part, fmap)
    except (SingularOutputError, np.linalg.LinAlgError) as exc:
        return out(False, f"no stabilizing redefinition: the collocated output is singular ({exc})")
    if not idyn.regular or not np.all(np.isfinite(idyn.poles)):
        return out(
            False,
            "no stabilizing redefinition: the collocated output's internal dynamics is singular",
            fmap,
            idyn,
        )
    p = idyn.poles
    re_max, fastest = (
        float(p.real.max()) if p.size else -np.inf,
        float(np.abs(p).max()) if p.size else 0.0,
    )
    figures = f"max real part {re_max:.4g} 1/s, max |pole| {fastest:.4g} rad/s (bound {max_pole:g})"
    if re_max >= -1e-12 * max(fastest, 1.0):
        why = (
            "the feeder is undamped (C = 0): the zeros of any position output then come in "
            "pairs +-s, so no "
            "fictitious output can be stabilizing"
            if not np.any(system.C)
            else "the structure held at its actuators is undamped in some mode, or has a free "
            "rigid-body motion"
        )
        return out(
            False,
            "no stabilizing redefinition: the search found none and the collocated output, "
            "whose internal "
            f"dynamics is stable whenever the structure is damped, leaves {figures}: {why}",
            fmap,
            idyn,
        )
    PinvB = receptance_B(system, s)
    _, zstar = exact_inverse(system, actual.S, s, E, PinvB)
    chain = causal_chain(system, part, fmap, idyn, fmap, s, zstar @ St.T, PinvB)
    chain = replace(chain, E=E, eta=chain.z @ actual.S.T)  # the real outputs against eta_des
    if fastest > max_pole:
        return out(
            False,
            f"{head}: its fastest pole exceeds the bound: {figures}; the feeder's own fastest "
            "pole is "
            "about as fast: shorten simulation.ts",
            fmap,
            idyn,
            chain,
        )
    note = (
        ""
        if re_max <= -sigma
        else (
            f"; the margin -{sigma:g} 1/s is not reached (the start-up settles with a time "
            f"constant of {1.0 / -re_max:.3g} s; the steady state is exact)"
        )
    )
    return out(True, f"{head}: {figures}{note}", fmap, idyn, chain)


def drive_phasors(
    system: MechanicalSystem, actual: OutputMap, red: Redefinition, s, E, PinvB=None
) -> np.ndarray:
    """Phasors of what the fictitious output follows, harmonic by harmonic.

    Parameters
    ----------
    system : MechanicalSystem
        Eq. 1.
    actual : OutputMap
        The real outputs (Eq. 5).
    red : Redefinition
        Its ``drive`` and S~ (Eq. 8).
    s : array_like [H]
        Harmonic frequencies [1/s].
    E : array_like [H x N_A]
        The real outputs' phasors.
    PinvB : ndarray, optional
        P(s_k)^-1 B, when already computed (``frequency.receptance_B``).

    Returns
    -------
    ndarray [H x N_A]
        E itself for ``drive = "outputs"``; S~ z*_k (z* the exact periodic motion, Eq. 3 in
        the frequency domain) for ``"motion"``, up to its ``drive_harmonics``.
    """
    if red.drive != "motion":
        return np.asarray(E, complex)
    return _motion_phasors(
        system, actual, red.S_tilde, s, E, PinvB, red.drive_harmonics, red.drive_omega
    )


def _motion_phasors(system, actual, S_tilde, s, E, PinvB, harmonics, omega) -> np.ndarray:
    """S~ z*_k up to ``harmonics`` of ``omega`` (all when None), E_k beyond."""
    E = np.asarray(E, complex)
    s = np.asarray(s, complex)
    _, zstar = exact_inverse(system, actual.S, s, E, PinvB)
    out = zstar @ np.asarray(S_tilde).T
    if harmonics is not None and omega is not None:
        # beyond the harmonics z* follows, eta~ follows eta_des itself (``motion_drive``)
        beyond = np.abs(s) > harmonics * omega * (1 + 1e-9)
        out[beyond] = E[beyond]
    return out


def steady_chain(
    system: MechanicalSystem,
    part: Partition,
    actual: OutputMap,
    red: Redefinition,
    s,
    E,
    PinvB=None,
):
    """The causal chain's periodic steady state (Eqs. 9, 6, 10 and 1, harmonic by harmonic).

    Parameters
    ----------
    system, part, actual : MechanicalSystem, Partition, OutputMap
        Eq. 1, its partition (Eqs. 2-3) and the real outputs (Eq. 5).
    red : Redefinition
        The fictitious output (Eq. 8), its internal dynamics (Eq. 9) and its drive.
    s : array_like [H]
        Harmonic frequencies [1/s].
    E : array_like [H x N_A]
        The real outputs' desired phasors.
    PinvB : ndarray, optional
        P(s_k)^-1 B, when already computed.

    Returns
    -------
    frequency.ChainResponse
        ``frequency.causal_chain``'s result for ``red``'s drive; its ``eta`` and ``error``
        are those of the real outputs against ``E``.
    """
    if red.drive != "motion":
        return causal_chain(system, part, actual, red.internal, red.fictitious_map, s, E, PinvB)
    return motion_chain(
        system, part, actual, red.S_tilde, s, E, PinvB, red.drive_harmonics, red.drive_omega
    )


def motion_chain(
    system: MechanicalSystem,
    part: Partition,
    actual: OutputMap,
    S_tilde,
    s,
    E,
    PinvB=None,
    harmonics: int | None = None,
    omega: float | None = None,
):
    """The steady state of the chain driven by the exact periodic motion (``drive =
    "motion"``) for the fictitious map ``S_tilde``: z* followed up to ``harmonics`` of
    ``omega`` (all when None), eta_des beyond; a ``frequency.ChainResponse`` whose ``eta``
    and ``error`` are the real outputs' against ``E``."""
    s = np.asarray(s, complex)
    E = np.asarray(E, complex)
    if PinvB is None:
        PinvB = receptance_B(system, s)
    Et = _motion_phasors(system, actual, S_tilde, s, E, PinvB, harmonics, omega)
    # with Eq. 6 on the fictitious map the planned motion is the fictitious one, z = G g with
    # G = P(s)^-1 B and S~ z = eta~: g = (S~ G)^-1 eta~ are the forces and z the motion
    # (Eqs. 9, 6, 10 and 1 in one; no matrix of Eq. 9's q_U form, ill-conditioned on long trays)
    SG = np.einsum("ij,hjk->hik", np.asarray(S_tilde), PinvB)
    g = np.linalg.solve(SG, Et[..., None])[..., 0]
    z = np.einsum("hnk,hk->hn", PinvB, g)
    na = part.n_a
    q = z @ part.Q
    return ChainResponse(s=s, E=E, q_U=q[:, na:], q_A=q[:, :na], f=g, z=z, eta=z @ actual.S.T)
