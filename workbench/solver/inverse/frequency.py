"""Frequency-domain steady state, harmonic by harmonic (the check of the time domain).

For a harmonic s = j k w_F with output phasor E (eta_des = Re(E e^{st})), the causal chain of
Eqs. 9, 6 and 10 is linear, so its steady state is, with P(s) = M s^2 + C s + K:

    q_U = -Pt(s)^-1 Ft(s) E                  (Eq. 9, fictitious output)
    q_A = Gamma_A^-1 (E - Gamma_U q_U)       (Eq. 6, actual map)
    f   = B_A^-1 [P_AA(s) q_A + P_AU(s) q_U] (Eq. 10)
    z   = P(s)^-1 B f                        (Eq. 1, the verification)
    e   = E - S z                            (tracking error of the real outputs)

``exact_inverse`` gives the forces that make S z = E exactly in steady state,
f = (S P(s)^-1 B)^-1 E, which exist whenever s is not a transmission zero.  A redefinition
driven by the exact periodic motion (``drive = "motion"``) follows eta~ = S~ z*_k
(``drive_phasors``); ``steady_chain`` is the chain's steady state for either drive.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..model.assembly import MechanicalSystem
from .internal import InternalDynamics
from .partition import OutputMap, Partition

__all__ = [
    "ChainResponse",
    "causal_chain",
    "collocated_chain",
    "drive_phasors",
    "exact_inverse",
    "exact_motions",
    "harmonic_chain",
    "harmonic_s",
    "motion_chain",
    "receptance_B",
    "steady_chain",
]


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
    """Steady-state phasors per harmonic (rows) of the causal inversion chain.

    Derived at construction: ``error``, the phasors of e = eta_des - eta [harmonics x
    outputs], and ``rms``, the steady-state RMS error per output (Parseval; the k = 0 row,
    if s = 0, counts once)."""

    s: np.ndarray
    E: np.ndarray
    q_U: np.ndarray
    q_A: np.ndarray
    f: np.ndarray
    z: np.ndarray
    eta: np.ndarray
    error: np.ndarray = field(init=False, repr=False, compare=False)
    rms: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        error = self.E - self.eta
        w = np.where(np.abs(self.s) == 0, 1.0, 0.5)[:, None]
        object.__setattr__(self, "error", error)
        object.__setattr__(self, "rms", np.sqrt(np.sum(w * np.abs(error) ** 2, axis=0)))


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


def exact_motions(system: MechanicalSystem, S: np.ndarray, omega: float, orders, E, shifts):
    """The harmonics s = j k omega of ``orders`` and the exact motion z* (``exact_inverse``)
    at s + d for each d of ``shifts`` (finite differences of z* along the imaginary axis)."""
    s = harmonic_s(omega, orders)
    return s, [exact_inverse(system, S, s + d, E)[1] for d in shifts]


def drive_phasors(system: MechanicalSystem, actual: OutputMap, red, s, E, PinvB=None) -> np.ndarray:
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
        P(s_k)^-1 B, when already computed (``receptance_B``).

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
    red,
    s,
    E,
    PinvB=None,
) -> ChainResponse:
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
    ChainResponse
        ``causal_chain``'s result for ``red``'s drive; its ``eta`` and ``error`` are those of
        the real outputs against ``E``.
    """
    if red.drive != "motion":
        return causal_chain(system, part, actual, red.internal, red.fictitious_map, s, E, PinvB)
    return motion_chain(
        system, part, actual, red.S_tilde, s, E, PinvB, red.drive_harmonics, red.drive_omega
    )


def harmonic_chain(
    system: MechanicalSystem, part: Partition, actual: OutputMap, red, omega: float, orders, E
) -> ChainResponse:
    """``steady_chain`` at the harmonics ``orders`` of ``omega`` (s = j k omega)."""
    return steady_chain(system, part, actual, red, harmonic_s(omega, orders), E)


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
) -> ChainResponse:
    """The steady state of the chain driven by the exact periodic motion (``drive =
    "motion"``) for the fictitious map ``S_tilde``: z* followed up to ``harmonics`` of
    ``omega`` (all when None), eta_des beyond; a ``ChainResponse`` whose ``eta`` and
    ``error`` are the real outputs' against ``E``."""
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


def collocated_chain(
    system: MechanicalSystem,
    part: Partition,
    actual: OutputMap,
    fmap: OutputMap,
    idyn: InternalDynamics,
    s,
    E,
) -> ChainResponse:
    """The steady state of the chain on the fictitious map ``fmap`` (Eq. 9 ``idyn``, Eq. 6 on
    ``fmap`` itself) driven by eta~ = S~ z*_k, z* the exact periodic motion for ``E``; its
    ``eta`` and ``error`` are the real outputs' against ``E``."""
    PinvB = receptance_B(system, s)
    _, zstar = exact_inverse(system, actual.S, s, E, PinvB)
    chain = causal_chain(system, part, fmap, idyn, fmap, s, zstar @ fmap.S.T, PinvB)
    return replace(chain, E=E, eta=chain.z @ actual.S.T)
