"""Actuated/unactuated partition by QR of B (Eqs. 2-3) and the output map (Eq. 5).

B = Q [B_A; 0] with Q orthonormal (N x N) and B_A upper triangular (N_A x N_A); the
coordinates q = Q^T z split into q_A (first N_A) and q_U (the rest), and every N x N matrix
X becomes Q^T X Q = [[X_AA, X_AU], [X_AU^T, X_UU]].  An output eta = S z (S picks the
imposed physical coordinates, or any N_A x N map) becomes eta = Gamma_A q_A + Gamma_U q_U
with [Gamma_A, Gamma_U] = S Q.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.assembly import MechanicalSystem

__all__ = [
    "OutputMap",
    "Partition",
    "SingularOutputError",
    "output_map",
    "partition",
    "partition_outputs",
]


class SingularOutputError(ValueError):
    """The output map's Gamma_A is singular: the outputs cannot be imposed by the actuators."""


@dataclass(frozen=True)
class Partition:
    """QR partition of a mechanical system (Eq. 3); ``n_a`` (N_A) and ``n_u`` (N - N_A) are
    derived at construction."""

    Q: np.ndarray
    B_A: np.ndarray
    M: tuple[np.ndarray, np.ndarray, np.ndarray]
    C: tuple[np.ndarray, np.ndarray, np.ndarray]
    K: tuple[np.ndarray, np.ndarray, np.ndarray]
    n_a: int = field(init=False, repr=False, compare=False)
    n_u: int = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "n_a", self.B_A.shape[0])
        object.__setattr__(self, "n_u", self.Q.shape[0] - self.B_A.shape[0])


@dataclass(frozen=True)
class OutputMap:
    """eta = S z = Gamma_A q_A + Gamma_U q_U (Eq. 5)."""

    S: np.ndarray
    Gamma_A: np.ndarray
    Gamma_U: np.ndarray


def _split(X: np.ndarray, Q: np.ndarray, na: int):
    Y = Q.T @ X @ Q
    return Y[:na, :na], Y[:na, na:], Y[na:, na:]


def partition(system: MechanicalSystem) -> Partition:
    """QR partition of ``system`` (Eqs. 2-3); B must have full column rank."""
    B = np.asarray(system.B)
    na = B.shape[1]
    Q, R = np.linalg.qr(B, mode="complete")
    B_A = R[:na]
    d = np.abs(np.diag(B_A))
    if d.min() <= 1e-12 * max(d.max(), 1e-300):
        raise SingularOutputError(
            "B does not have full column rank: two actuators act on the same combination of "
            "coordinates"
        )
    return Partition(
        Q=Q,
        B_A=B_A,
        M=_split(system.M, Q, na),
        C=_split(system.C, Q, na),
        K=_split(system.K, Q, na),
    )


def output_map(part: Partition, S: np.ndarray, *, what: str = "outputs") -> OutputMap:
    """Gamma_A, Gamma_U of the output eta = S z; refuses a singular Gamma_A."""
    S = np.asarray(S, dtype=float)
    if S.shape != (part.n_a, part.Q.shape[0]):
        raise ValueError(
            f"{what}: the output map must be {part.n_a} x {part.Q.shape[0]}, got {S.shape}"
        )
    G = S @ part.Q
    GA, GU = G[:, : part.n_a], G[:, part.n_a :]
    sv = np.linalg.svd(GA, compute_uv=False)
    if sv[-1] <= 1e-10 * max(sv[0], 1e-300):
        raise SingularOutputError(
            f"{what}: Gamma_A is singular (condition {sv[0] / max(sv[-1], 1e-300):.3g}): "
            "the actuators cannot impose these outputs independently"
        )
    return OutputMap(S=S, Gamma_A=GA, Gamma_U=GU)


def partition_outputs(
    system: MechanicalSystem, S: np.ndarray, *, what: str = "outputs"
) -> tuple[Partition, OutputMap]:
    """``partition(system)`` and the output map of eta = S z on it (Eqs. 2-3, 5)."""
    part = partition(system)
    return part, output_map(part, S, what=what)
