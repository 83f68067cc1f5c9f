"""Frequency-domain steady state, harmonic by harmonic (the check of the time domain).

For a harmonic s = j k w_F with output phasor E (eta_des = Re(E e^{st})), the causal chain of
Eqs. 9, 6 and 10 is linear, so its steady state is, with P(s) = M s^2 + C s + K:

    q_U = -Pt(s)^-1 Ft(s) E                  (Eq. 9, fictitious output)
    q_A = Gamma_A^-1 (E - Gamma_U q_U)       (Eq. 6, actual map)
    f   = B_A^-1 [P_AA(s) q_A + P_AU(s) q_U] (Eq. 10)
    z   = P(s)^-1 B f                        (Eq. 1, the verification)
    e   = E - S z                            (tracking error of the real outputs)

``exact_inverse`` gives the forces that make S z = E exactly in steady state,
f = (S P(s)^-1 B)^-1 E, which exist whenever s is not a transmission zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.assembly import MechanicalSystem
from .internal import InternalDynamics
from .partition import OutputMap, Partition

__all__ = ["ChainResponse", "causal_chain", "exact_inverse", "harmonic_s", "receptance_B"]


def harmonic_s(omega: float, orders) -> np.ndarray:
    """s = j k omega for the harmonic orders k."""
    return 1j * omega * np.asarray(orders, dtype=float)


def receptance_B(system: MechanicalSystem, s) -> np.ndarray:
    """P(s)^-1 B for each s: [len(s) x N x N_A]."""
    s = np.asarray(s)[:, None, None]
    P = s * s * system.M + s * system.C + system.K
    return np.linalg.solve(P, np.broadcast_to(system.B, P.shape[:1] + system.B.shape))


@dataclass(frozen=True)
class ChainResponse:
    """Steady-state phasors per harmonic (rows) of the causal inversion chain."""

    s: np.ndarray
    E: np.ndarray
    q_U: np.ndarray
    q_A: np.ndarray
    f: np.ndarray
    z: np.ndarray
    eta: np.ndarray

    @property
    def error(self) -> np.ndarray:
        """Phasors of e = eta_des - eta [harmonics x outputs]."""
        return self.E - self.eta

    def error_rms(self) -> np.ndarray:
        """Steady-state RMS error per output (Parseval; the k = 0 row, if s = 0, counts once)."""
        e2 = np.abs(self.error) ** 2
        w = np.where(np.abs(self.s) == 0, 1.0, 0.5)[:, None]
        return np.sqrt(np.sum(w * e2, axis=0))


def _mv(A, x):
    return np.einsum("...ij,...j->...i", A, x)


def causal_chain(
    system: MechanicalSystem,
    part: Partition,
    actual: OutputMap,
    fictitious: InternalDynamics,
    fictitious_map: OutputMap,
    s,
    E,
    PinvB: np.ndarray | None = None,
) -> ChainResponse:
    """Steady state of the causal chain for phasors ``E`` [len(s) x N_A] at ``s``."""
    s = np.asarray(s, dtype=complex)
    E = np.asarray(E, dtype=complex)
    Pt = fictitious.pencil(s)
    Ft = fictitious.forcing(s)
    q_U = -np.linalg.solve(Pt, _mv(Ft, E)[..., None])[..., 0]
    q_A = np.linalg.solve(actual.Gamma_A, (E - q_U @ actual.Gamma_U.T).T).T
    Maa, Mau, _ = part.M
    Caa, Cau, _ = part.C
    Kaa, Kau, _ = part.K
    ss = s[:, None, None]
    Paa = ss * ss * Maa + ss * Caa + Kaa
    Pau = ss * ss * Mau + ss * Cau + Kau
    f = np.linalg.solve(part.B_A, (_mv(Paa, q_A) + _mv(Pau, q_U)).T).T
    if PinvB is None:
        PinvB = receptance_B(system, s)
    z = _mv(PinvB, f)
    eta = z @ actual.S.T
    return ChainResponse(s=s, E=E, q_U=q_U, q_A=q_A, f=f, z=z, eta=eta)


def exact_inverse(system: MechanicalSystem, S: np.ndarray, s, E, PinvB: np.ndarray | None = None):
    """Forces and motion [len(s) x N_A], [len(s) x N] with S z = E exactly in steady state."""
    s = np.asarray(s, dtype=complex)
    if PinvB is None:
        PinvB = receptance_B(system, s)
    G = np.einsum("ij,hjk->hik", S, PinvB)
    f = np.linalg.solve(G, np.asarray(E, dtype=complex)[..., None])[..., 0]
    z = _mv(PinvB, f)
    return f, z
