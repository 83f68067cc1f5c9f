"""The collocated fallback eta~ = B^T z (Eqs. 8-9), driven by the exact periodic motion.

The causal chain's steady state for any redefinition (Eqs. 9, 6, 10 and 1 harmonic by
harmonic: ``steady_chain``, ``motion_chain``, ``drive_phasors``) is ``frequency``'s, named here
too."""

from __future__ import annotations

import time

import numpy as np

from ...model.assembly import MechanicalSystem
from ..frequency import (
    collocated_chain,
    drive_phasors,
    harmonic_s,
    motion_chain,
    steady_chain,
)
from ..internal import InternalDynamics, internal_dynamics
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
    exact: InternalDynamics | None = None,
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
    exact : InternalDynamics, optional
        Eq. 7 for ``actual``, when already computed (``internal_dynamics(part, actual)``).

    Returns
    -------
    Redefinition
        ``drive = "motion"``, S~ = B^T, Eq. 9 for it, the predicted error (about zero) and
        ``success`` False with the reason when its internal dynamics is not stable.
    """
    t0 = time.perf_counter()
    exact = internal_dynamics(part, actual) if exact is None else exact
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
        rms = np.full(E.shape[1], np.nan) if chain is None else chain.rms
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
            steady_s=None if chain is None else chain.s,
            steady_z=None if chain is None else chain.z,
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
    chain = collocated_chain(system, part, actual, fmap, idyn, s, E)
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
