"""Causal inversion: integrate the (stabilized) internal dynamics, then the forces (Eqs. 6, 9, 10).

1. Integrate Eq. 9, Mt q_U'' + Ct q_U' + Kt q_U = -(Fm eta'' + Fc eta' + Fk eta), forward from
   rest with eta = eta_des (analytic values, also at the RK4 half steps).
2. q_A, q_A', q_A'' from the actual output map (Eq. 6): q_A = Gamma_A^-1 (eta_des - Gamma_U q_U).
3. f = B_A^-1 (M_AA q_A'' + M_AU q_U'' + C_AA q_A' + C_AU q_U' + K_AA q_A + K_AU q_U)  (Eq. 10).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .discretization import exact_discretization, integrate, rk4_discretization
from .internal import InternalDynamics
from .partition import OutputMap, Partition

__all__ = ["Inversion", "causal_inversion"]


@dataclass(frozen=True)
class Inversion:
    """Result of the causal inversion on the grid ``t`` (rows): forces and planned motion."""

    t: np.ndarray
    f: np.ndarray
    q_U: np.ndarray
    q_A: np.ndarray
    z_planned: np.ndarray


def causal_inversion(
    part: Partition,
    actual: OutputMap,
    fictitious: InternalDynamics,
    eta_fn,
    t: np.ndarray,
    integrator: str = "rk4",
    unactuated=None,
) -> Inversion:
    """Forces on the uniform grid ``t`` that make eta follow ``eta_fn`` (causal, from rest).

    Eq. 9 (the internal dynamics of ``fictitious``) is integrated forward from rest driven
    by eta_des; q_A follows from the actual map (Eq. 6) and the forces from Eq. 10.

    Parameters
    ----------
    part : Partition
        The QR partition (Eqs. 2-3).
    actual : OutputMap
        The map whose outputs follow ``eta_fn`` in Eq. 6 (the real outputs, or the
        fictitious map itself for a drive by S~ z*(t)).
    fictitious : InternalDynamics
        Eq. 9 for the fictitious output (regular and stable).
    eta_fn : callable
        ``eta_fn(t)`` returns (eta, eta', eta'') as [N_A x len(t)] arrays (analytic, also at
        RK4's half steps).
    t : ndarray [K+1]
        Uniform grid from 0 [s].
    integrator : {"rk4", "exact"}
        RK4 (the paper's ODE4) or the exact first-order-hold discretization.
    unactuated : callable, optional
        ``unactuated(t)`` returns a force r_U [N_U x len(t)] on the unactuated rows of Eq. 3
        (Q_U^T (M z'' + C z' + K z) + r_U = 0): Eq. 9 gains the term -r_U on its right.

    Returns
    -------
    Inversion
        f [K+1 x N_A] (Eq. 10), q_U, q_A and the planned motion z = Q [q_A; q_U].
    """
    t = np.asarray(t, float)
    h = float(t[1] - t[0])
    A, Bw = fictitious.state_matrices()

    def inputs(tt):
        rows = list(eta_fn(tt))
        if unactuated is not None:
            rows.append(unactuated(tt))
        return np.vstack(rows).T

    if unactuated is not None:
        nu = fictitious.Mt.shape[0]
        extra = np.vstack([np.zeros((nu, nu)), -np.linalg.solve(fictitious.Mt, np.eye(nu))])
        Bw = np.hstack([Bw, extra])
    w = inputs(t)  # [K+1 x 3 N_A (+ N_U)]
    if integrator == "rk4":
        d = rk4_discretization(A, Bw, h)
        x = integrate(d, w, inputs(t[:-1] + h / 2))
    else:
        x = integrate(exact_discretization(A, Bw, h, "foh"), w)
    nu = fictitious.Mt.shape[0]
    Mx, Mw = _output_maps(part, actual, A, Bw)
    out = x @ Mx + w @ Mw  # [K+1 x (N_A + N_A + N)]: f, q_A, z
    na = part.n_a
    return Inversion(
        t=t, f=out[:, :na], q_U=x[:, :nu], q_A=out[:, na : 2 * na], z_planned=out[:, 2 * na :]
    )


def _output_maps(
    part: Partition, actual: OutputMap, A: np.ndarray, Bw: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Maps from the internal state x = [q_U, q_U'] and w = [eta, eta', eta''] to the forces,
    q_A and the planned motion z, so that [f, q_A, z] = x Mx + w Mw (row samples).

    Every step is linear: q_U'' = A_low x + Bw_low w (Eq. 9), q_A and its derivatives from
    Eq. 6 (q_A = Gamma_A^-1 (eta - Gamma_U q_U)), f from Eq. 10, z = Q [q_A; q_U]; composing
    the maps once replaces a dozen products over all the samples by one.
    """
    nu = A.shape[0] // 2
    na = actual.Gamma_A.shape[0]
    nx, nw = 2 * nu, Bw.shape[1]
    GAi = np.linalg.inv(actual.Gamma_A)
    Tu = actual.Gamma_U.T @ GAi.T  # q_U -> Gamma_A^-1 Gamma_U q_U, as a right factor
    # right factors acting on [x, w] stacked (rows of x first, then of w)
    I_x, I_w = np.eye(nx + nw)[:, :nx], np.eye(nx + nw)[:, nx:]
    S_qU, S_dqU = I_x[:, :nu], I_x[:, nu:]
    S_e, S_de, S_dde = I_w[:, :na], I_w[:, na : 2 * na], I_w[:, 2 * na : 3 * na]
    D = np.vstack([A[nu:].T, Bw[nu:].T])  # q_U''
    qA = S_e @ GAi.T - S_qU @ Tu
    dqA = S_de @ GAi.T - S_dqU @ Tu
    ddqA = S_dde @ GAi.T - D @ Tu
    Maa, Mau, _ = part.M
    Caa, Cau, _ = part.C
    Kaa, Kau, _ = part.K
    rhs = ddqA @ Maa.T + D @ Mau.T + dqA @ Caa.T + S_dqU @ Cau.T + qA @ Kaa.T + S_qU @ Kau.T
    f = np.linalg.solve(part.B_A, rhs.T).T  # Eq. 10
    z = np.hstack([qA, S_qU]) @ part.Q.T
    M = np.hstack([f, qA, z])
    return M[:nx], M[nx:]
