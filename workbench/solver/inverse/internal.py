"""Internal dynamics (Eq. 7, and Eq. 9 for a redefined output) and its poles.

With q_A = Gamma_A^-1 (eta - Gamma_U q_U) (Eq. 6) the unactuated rows of Eq. 3 become

    Mt q_U'' + Ct q_U' + Kt q_U = -(Fm eta'' + Fc eta' + Fk eta)          (Eq. 7)

with Mt = M_UU - M_AU^T Gamma_A^-1 Gamma_U (likewise Ct, Kt) and Fm = M_AU^T Gamma_A^-1
(likewise Fc, Fk).  When the outputs have relative degree above 2 (the paper's feeder:
SPEC §1) Mt is singular and Eq. 7 is a descriptor system: its finite poles are the finite
generalized eigenvalues of the pencil, and equal the transmission zeros of
(M, C, K, B, S), computed here independently from the Rosenbrock system pencil.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..model.assembly import MechanicalSystem
from .partition import OutputMap, Partition

__all__ = [
    "InternalDynamics",
    "finite_generalized_eigenvalues",
    "internal_dynamics",
    "output_dynamics",
    "rosenbrock_zeros",
    "transmission_zeros",
]

_REGULAR_RCOND = 1e-10
_INFINITE_TOL = 1e-9


@dataclass(frozen=True)
class InternalDynamics:
    """Matrices of Eq. 7 (or Eq. 9) and the poles of the (descriptor) system.

    ``poles`` are the finite poles [1/s] sorted by real part, ``n_infinite`` the number of
    infinite ones (non-zero exactly when ``regular`` is False, i.e. Mt is singular).
    """

    Mt: np.ndarray
    Ct: np.ndarray
    Kt: np.ndarray
    Fm: np.ndarray
    Fc: np.ndarray
    Fk: np.ndarray
    regular: bool
    poles: np.ndarray
    n_infinite: int

    @property
    def max_real(self) -> float:
        return float(np.max(self.poles.real)) if self.poles.size else -np.inf

    def state_matrices(self):
        """First-order form of Eq. 7 (or Eq. 9): x' = A x + Bw w (regular case only).

        Returns
        -------
        A : ndarray [2 n_U x 2 n_U]
            [[0, I], [-Mt^-1 Kt, -Mt^-1 Ct]] for x = [q_U, q_U'].
        Bw : ndarray [2 n_U x 3 N_A]
            [0; -Mt^-1 [Fk, Fc, Fm]] for w = [eta, eta', eta''].

        Raises
        ------
        numpy.linalg.LinAlgError
            When Mt is singular (a descriptor system: no explicit state form).
        """
        if not self.regular:
            raise np.linalg.LinAlgError(
                "the internal dynamics is singular (descriptor): no explicit state form"
            )
        n = self.Mt.shape[0]
        lu = sla.lu_factor(self.Mt)
        A = np.block(
            [
                [np.zeros((n, n)), np.eye(n)],
                [-sla.lu_solve(lu, self.Kt), -sla.lu_solve(lu, self.Ct)],
            ]
        )
        F = np.hstack([self.Fk, self.Fc, self.Fm])
        Bw = np.vstack([np.zeros((n, F.shape[1])), -sla.lu_solve(lu, F)])
        return A, Bw

    def pencil(self, s):
        """The pencil of Eq. 7, P(s) = Mt s^2 + Ct s + Kt.

        Parameters
        ----------
        s : array_like [H]
            Complex frequencies [1/s].

        Returns
        -------
        ndarray [H x n_U x n_U]
            P(s_k) for each s_k.
        """
        return _quadratic(s, self.Mt, self.Ct, self.Kt)

    def forcing(self, s):
        """The forcing of Eq. 7, F(s) = Fm s^2 + Fc s + Fk (the right-hand side is -F(s) eta).

        Parameters
        ----------
        s : array_like [H]
            Complex frequencies [1/s].

        Returns
        -------
        ndarray [H x n_U x N_A]
            F(s_k) for each s_k.
        """
        return _quadratic(s, self.Fm, self.Fc, self.Fk)


def finite_generalized_eigenvalues(
    A: np.ndarray, E: np.ndarray, scale: float = 1.0, left: bool = False
):
    """Finite eigenvalues of the pencil (A, E) (A v = lambda E v) and the count of infinite ones.

    The poles of a descriptor Eq. 7 (singular Mt, SPEC §1) and the Rosenbrock zeros are
    computed this way.

    Parameters
    ----------
    A, E : ndarray [m x m]
        The pencil.
    scale : float
        A typical magnitude of the finite eigenvalues: the pencil is solved for
        lambda / scale so that the test |beta| > tol |alpha| is scale-free.
    left : bool
        Also return the left eigenvectors u (u^H A = lambda u^H E) of the finite ones.

    Returns
    -------
    lam : ndarray
        The finite eigenvalues, sorted by real part, then imaginary part.
    n_infinite : int
        How many are infinite.
    vl : ndarray [m x len(lam)]
        Only with ``left``: their left eigenvectors, as columns in the same order.
    """
    out = sla.eig(A / scale, E, left=left, right=False, homogeneous_eigvals=True)
    w, vl = (out[0], out[1]) if left else (out, None)
    alpha, beta = w[0], w[1]
    norm = np.hypot(np.abs(alpha), np.abs(beta))
    norm[norm == 0] = 1.0
    finite = np.abs(beta) / norm > _INFINITE_TOL
    lam = alpha[finite] / beta[finite] * scale
    order = np.lexsort((lam.imag, lam.real))
    if left:
        return lam[order], int((~finite).sum()), vl[:, finite][:, order]
    return lam[order], int((~finite).sum())


def _time_scale(Mx: np.ndarray, Kx: np.ndarray) -> float:
    nm, nk = np.linalg.norm(Mx, 2), np.linalg.norm(Kx, 2)
    return float(np.sqrt(nk / nm)) if nm > 0 and nk > 0 else 1.0


def internal_dynamics(part: Partition, omap: OutputMap) -> InternalDynamics:
    """The internal dynamics of Eq. 7 for the output map ``omap`` (Eq. 9 for a fictitious one).

    Parameters
    ----------
    part : Partition
        The QR partition of Eq. 1 (Eqs. 2-3): M, C, K in the (q_A, q_U) blocks.
    omap : OutputMap
        eta = Gamma_A q_A + Gamma_U q_U (Eq. 5, or Eq. 8 for eta~), Gamma_A invertible.

    Returns
    -------
    InternalDynamics
        Mt = M_UU - M_AU^T Gamma_A^-1 Gamma_U (likewise Ct, Kt), Fm = M_AU^T Gamma_A^-1
        (likewise Fc, Fk), whether Mt is regular, and the finite poles: eigenvalues of the
        companion form when regular, else the finite generalized eigenvalues of the
        descriptor pencil (with their count of infinite ones).
    """
    Maa, Mau, Muu = part.M
    Caa, Cau, Cuu = part.C
    Kaa, Kau, Kuu = part.K
    GAi = np.linalg.inv(omap.Gamma_A)
    T = GAi @ omap.Gamma_U
    Mt, Ct, Kt = Muu - Mau.T @ T, Cuu - Cau.T @ T, Kuu - Kau.T @ T
    Fm, Fc, Fk = Mau.T @ GAi, Cau.T @ GAi, Kau.T @ GAi
    n = Mt.shape[0]
    sv = np.linalg.svd(Mt, compute_uv=False)
    regular = bool(sv[-1] > _REGULAR_RCOND * sv[0])
    w0 = _time_scale(Muu, Kuu)
    if regular:
        lu = sla.lu_factor(Mt)
        A = np.block(
            [[np.zeros((n, n)), np.eye(n)], [-sla.lu_solve(lu, Kt), -sla.lu_solve(lu, Ct)]]
        )
        lam = np.linalg.eigvals(A)
        poles, ninf = lam[np.lexsort((lam.imag, lam.real))], 0
    else:
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Kt, -Ct]])
        E = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), Mt]])
        poles, ninf = finite_generalized_eigenvalues(A, E, scale=w0)
    return InternalDynamics(
        Mt=Mt, Ct=Ct, Kt=Kt, Fm=Fm, Fc=Fc, Fk=Fk, regular=regular, poles=poles, n_infinite=ninf
    )


def rosenbrock_zeros(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, scale: float = 1.0, directions: bool = False
):
    """Finite zeros of (A, B, C) from the Rosenbrock system pencil [[A - s I, B], [C, 0]].

    Parameters
    ----------
    A, B, C : ndarray
        A first-order system x' = A x + B u, y = C x.
    scale : float
        Typical magnitude of the zeros (``finite_generalized_eigenvalues``).
    directions : bool
        Also return the zeros' unit output directions.

    Returns
    -------
    zeros : ndarray
        The finite zeros, sorted by real part.
    W : ndarray [p x len(zeros)]
        Only with ``directions``: unit output directions w (w^H C (z I - A)^-1 B = 0, the
        output part of the left null vectors), as columns.
    """
    n2, m = B.shape
    p = C.shape[0]
    P = np.block([[A, B], [C, np.zeros((p, m))]])
    E = np.zeros_like(P)
    E[:n2, :n2] = np.eye(n2)
    if not directions:
        return finite_generalized_eigenvalues(P, E, scale=scale)[0]
    zeros, _, vl = finite_generalized_eigenvalues(P, E, scale=scale, left=True)
    W = vl[n2:]
    return zeros, W / np.maximum(np.linalg.norm(W, axis=0), 1e-300)


def transmission_zeros(system: MechanicalSystem, S: np.ndarray, directions: bool = False):
    """Finite transmission zeros of (M, C, K, B, S): the poles Eq. 7 must have.

    From the Rosenbrock pencil [[A - s I, B], [C_out, 0]] of the first-order form
    x = [z, z'] of Eq. 1 with C_out = [S, 0]; independent of the QR partition, so it
    cross-checks the internal-dynamics poles (SPEC §1).

    Parameters
    ----------
    system : MechanicalSystem
        M, C, K, B of Eq. 1.
    S : ndarray [N_A x N]
        The outputs' physical map (Eq. 5: eta = S z).
    directions : bool
        Also return the zeros' unit output directions (``rosenbrock_zeros``).

    Returns
    -------
    ndarray, or (ndarray, ndarray) with ``directions``
        The zeros [1/s] (and their output directions).
    """
    A, Bs = system.first_order
    Cout = np.hstack([S, np.zeros_like(S)])
    return rosenbrock_zeros(
        A, Bs, Cout, scale=_time_scale(system.M, system.K), directions=directions
    )


def output_dynamics(system: MechanicalSystem, part: Partition, omap: OutputMap):
    """Eq. 7 for the outputs ``omap`` and, computed independently, the poles it must have.

    Returns
    -------
    exact : InternalDynamics
        ``internal_dynamics(part, omap)``.
    zeros, directions : ndarray
        ``transmission_zeros(system, omap.S, directions=True)``.
    """
    return internal_dynamics(part, omap), *transmission_zeros(system, omap.S, directions=True)


def _quadratic(s, A2, A1, A0):
    """A2 s^2 + A1 s + A0 for each s of ``s`` [H]: [H x rows x cols]."""
    s = np.asarray(s)[:, None, None]
    return s * s * A2 + s * A1 + A0
