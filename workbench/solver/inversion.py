"""Causal inversion: integrate the (stabilized) internal dynamics, then the forces (Eqs. 6, 9, 10).

1. Integrate Eq. 9, Mt q_U'' + Ct q_U' + Kt q_U = -(Fm eta'' + Fc eta' + Fk eta), forward from
   rest with eta = eta_des (analytic values, also at the RK4 half steps).
2. q_A, q_A', q_A'' from the actual output map (Eq. 6): q_A = Gamma_A^-1 (eta_des - Gamma_U q_U).
3. f = B_A^-1 (M_AA q_A'' + M_AU q_U'' + C_AA q_A' + C_AU q_U' + K_AA q_A + K_AU q_U)  (Eq. 10).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .internal import InternalDynamics
from .partition import OutputMap, Partition
from .simulation import exact_discretization, integrate, rk4_discretization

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
) -> Inversion:
    """Forces on the uniform grid ``t`` that make eta follow ``eta_fn`` (causal, from rest).

    ``eta_fn(t)`` returns (eta, eta', eta'') as [N_A x len(t)] arrays.
    """
    t = np.asarray(t, float)
    h = float(t[1] - t[0])
    A, Bw = fictitious.state_matrices()
    e, de, dde = eta_fn(t)
    w = np.vstack([e, de, dde]).T  # [K+1 x 3 N_A]
    if integrator == "rk4":
        d = rk4_discretization(A, Bw, h)
        em, dem, ddem = eta_fn(t[:-1] + h / 2)
        x = integrate(d, w, np.vstack([em, dem, ddem]).T)
    else:
        x = integrate(exact_discretization(A, Bw, h, "foh"), w)
    nu = fictitious.Mt.shape[0]
    qU, dqU = x[:, :nu], x[:, nu:]
    ddqU = x @ A[nu:].T + w @ Bw[nu:].T
    GA, GU = actual.Gamma_A, actual.Gamma_U
    GAi = np.linalg.inv(GA)
    qA = (e.T - qU @ GU.T) @ GAi.T
    dqA = (de.T - dqU @ GU.T) @ GAi.T
    ddqA = (dde.T - ddqU @ GU.T) @ GAi.T
    Maa, Mau, _ = part.M
    Caa, Cau, _ = part.C
    Kaa, Kau, _ = part.K
    rhs = ddqA @ Maa.T + ddqU @ Mau.T + dqA @ Caa.T + dqU @ Cau.T + qA @ Kaa.T + qU @ Kau.T
    f = np.linalg.solve(part.B_A, rhs.T).T
    z = np.hstack([qA, qU]) @ part.Q.T
    return Inversion(t=t, f=f, q_U=qU, q_A=qA, z_planned=z)
