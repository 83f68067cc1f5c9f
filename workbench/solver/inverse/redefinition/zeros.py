"""The zeros of a position output as eigenvalues w of a restricted pencil (SPEC §3 item 4).

With Rayleigh damping C = alpha M + beta K (Eq. 1), P(s) = M s^2 + C s + K equals
(1 + beta s)(K - w M) with w = -(s^2 + alpha s) / (1 + beta s).  The internal dynamics of a
position output eta~ = S~ z (Eq. 9) is the motion x in ker S~ that the unactuated rows of
Eq. 3 leave free: Q_U^T (M x'' + C x' + K x) = 0.  With N a basis of ker S~ its poles come in
pairs

    lambda^2 + (alpha + beta w) lambda + w = 0,

one pair for each eigenvalue w of the pencil (Q_U^T K N, Q_U^T M N); an infinite w gives one
pole at -1/beta and one at infinity (the descriptor case of Eq. 7).  A kernel vector
q = (K - w M)^-1 B u makes w such an eigenvalue, since Q_U^T B = 0.  Each constraint on a
pair (real part <= -sigma, modulus <= max_pole) is an interval of real w (``PoleLimits``),
and each inadmissible zero has its place in it (``mirror``), where the assignment moves it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ...model.assembly import MechanicalSystem
from ..partition import Partition

__all__ = [
    "PoleLimits",
    "ZeroStructure",
    "exact_zeros",
    "mirror",
    "pair_poles",
    "pairs_poles",
]

_INFINITE_TOL = 1e-9


def pair_poles(w, alpha: float, beta: float) -> np.ndarray:
    """The two roots of lambda^2 + (alpha + beta w) lambda + w = 0 [1/s] (w finite)."""
    b = alpha + beta * complex(w)
    d = np.sqrt(b * b - 4.0 * complex(w))
    q = -0.5 * (b + d if (np.conj(b) * d).real >= 0 else b - d)  # no cancellation
    return np.array([q, complex(w) / q if q != 0 else 0.0])


def pairs_poles(ws, alpha: float, beta: float) -> np.ndarray:
    """The poles of every pair of ``ws`` (``pair_poles`` of each), sorted by real part, then
    imaginary part [1/s]."""
    lam = np.array([p for w in ws for p in pair_poles(w, alpha, beta)], complex)
    return lam[np.lexsort((lam.imag, lam.real))]


@dataclass(frozen=True)
class PoleLimits:
    """What every pole of Eq. 9 must meet: real part <= -sigma, |pole| <= max_pole, and a
    damping ratio >= min_damping when faster than fast_pole."""

    sigma: float
    max_pole: float
    min_damping: float
    fast_pole: float

    def admits(self, poles) -> bool:
        p = np.asarray(poles, complex)
        r = np.abs(p)
        damped = (r <= self.fast_pole) | (-p.real >= self.min_damping * r * (1 - 1e-12))
        return bool(
            np.all(p.real <= -self.sigma * (1 - 1e-12))
            and np.all(r <= self.max_pole * (1 + 1e-12))
            and np.all(damped)
        )

    def first_outside(self, ws, alpha: float, beta: float):
        """The first w of ``ws`` whose pair (``pair_poles``) the limits do not admit, with
        that pair; None when they admit every one."""
        for w in ws:
            p = pair_poles(w, alpha, beta)
            if not self.admits(p):
                return w, p
        return None

    def pairs(self, ws, alpha: float, beta: float) -> tuple[np.ndarray, bool]:
        """The poles of every pair of ``ws`` (``pairs_poles``) and whether the limits admit
        them all."""
        lam = pairs_poles(ws, alpha, beta)
        return lam, self.admits(lam)

    def interval(self, alpha: float, beta: float) -> tuple[float, float]:
        """[w_lo, w_hi]: the real w whose pair meets sigma and max_pole (closed form).

        Shifted by sigma the pair is Hurwitz iff its two coefficients are >= 0:
        alpha + beta w >= 2 sigma and w (1 - beta sigma) >= sigma (alpha - sigma).  Scaled by
        max_pole it lies in the unit disc iff w <= P^2 and P^2 - (alpha + beta w) P + w >= 0
        (Jury).  An empty interval comes back with w_lo > w_hi."""
        s, P = float(self.sigma), float(self.max_pole)
        lo = 0.0
        if beta > 0:
            lo = max(lo, (2 * s - alpha) / beta)
        elif alpha < 2 * s:
            lo = np.inf
        if beta * s < 1:
            lo = max(lo, (alpha * s - s * s) / (1 - beta * s))
        elif alpha * s - s * s > 0:
            lo = np.inf
        hi = P * P
        if beta * P > 1:
            hi = min(hi, (P * P - alpha * P) / (beta * P - 1))
        elif P * P - alpha * P < 0:
            hi = -np.inf
        return float(lo), float(hi)


@dataclass(frozen=True)
class ZeroStructure:
    """The exact output's zeros as pencil eigenvalues w and what the assignment does with them.

    ``w``: every eigenvalue (inf for infinite ones), ``kept``: which are admissible and stay;
    ``kept_basis``: an orthonormal real basis (N x n_kept) of their eigenvectors in ker S,
    ``kept_modes`` the eigenvectors themselves (unit norm, complex for a complex w, in the
    order of ``kept_w``);
    ``moved``: the inadmissible finite ones (complex ones once per conjugate pair) and
    ``moved_inputs`` their inputs u ((K - w M) q = B u, complex for a complex w),
    ``n_infinite`` the infinite ones and ``infinite_directions`` (N_A x n_infinite, orthonormal)
    the inputs u = B_A^-1 Q_A^T M q of their deflating subspace (M q = B u for a first-order
    infinite eigenvector); ``interval`` the admissible [w_lo, w_hi] of the limits
    (``PoleLimits.interval``) and ``inner`` that interval a hair inside, where assigned w go;
    ``targets`` (assigned w, "moved", exact w, real input u) for every moved direction
    (``mirror`` of |w_0| into ``inner``; a complex pair gives two, |w_0| and ``spread`` |w_0|
    with the real and imaginary parts of u_0); ``outside`` the first target (or ``inner``'s
    top, which the infinite zeros start from) whose pair the limits do not admit, with that
    pair (``PoleLimits.first_outside``), None when they admit all (both empty and None when
    the interval is)."""

    w: np.ndarray
    kept: np.ndarray
    kept_basis: np.ndarray
    kept_w: tuple
    kept_modes: np.ndarray
    moved: tuple
    moved_inputs: tuple
    n_infinite: int
    infinite_directions: np.ndarray
    interval: tuple[float, float]
    inner: tuple[float, float]
    targets: tuple
    outside: tuple | None


def mirror(t: float, lo: float, hi: float) -> float:
    """|w_0| brought into [lo, hi]: mirrored about the end it passed, in log w (hi^2 / t above,
    lo^2 / t below), then clipped.  Continuous, equal to t at either end, and one-to-one
    near the ends, so that zeros moved from beyond an end stay apart."""
    if t > hi:
        t = hi * hi / t
    elif t < lo:
        t = lo * lo / t if t > 0 else hi
    return float(np.clip(t, lo, hi))


def _targets(moved, inputs, lo: float, hi: float, spread: float) -> tuple:
    """(assigned w, kind, exact w, input u) of every moved finite zero."""
    out = []
    for w0, u0 in zip(moved, inputs, strict=True):
        out.append((mirror(abs(w0), lo, hi), "moved", w0, np.real(u0)))
        if w0.imag != 0:  # a conjugate pair needs two real directions
            out.append((mirror(abs(w0) * spread, lo, hi), "moved", np.conj(w0), np.imag(u0)))
    return tuple(out)


def exact_zeros(
    system: MechanicalSystem,
    part: Partition,
    S: np.ndarray,
    alpha: float,
    beta: float,
    limits: PoleLimits,
    spread: float = 2.0,
) -> ZeroStructure:
    """The zeros of eta = S z (Eq. 5) as eigenvalues of (Q_U^T K N_0, Q_U^T M N_0), N_0 a basis
    of ker S, split into those that meet ``limits`` (kept with their eigenvectors) and the
    rest, with where the assignment moves them (``ZeroStructure.targets``; ``spread`` the
    ratio between a complex pair's two w)."""
    na = part.n_a
    QU = part.Q[:, na:]
    N0 = sla.null_space(S)
    A = QU.T @ system.K @ N0
    E = QU.T @ system.M @ N0
    # scaled so that the finite/infinite test compares like with like (K ~ w M)
    scale = np.linalg.norm(A, 1) / max(np.linalg.norm(E, 1), 1e-300)
    (al, be), V = sla.eig(A / scale, E, homogeneous_eigvals=True)
    al = al * scale
    norm = np.hypot(np.abs(al) / scale, np.abs(be))
    norm[norm == 0] = 1.0
    finite = np.abs(be) / norm > _INFINITE_TOL
    w = np.full(al.shape, np.inf, complex)
    w[finite] = al[finite] / be[finite]
    real = finite & (np.abs(w.imag) <= 1e-9 * np.abs(w))
    w[real] = w[real].real
    kept = np.array(
        [
            bool(f) and limits.admits(pair_poles(x, alpha, beta))
            for f, x in zip(finite, w, strict=True)
        ]
    )
    vecs = []
    for j in np.flatnonzero(kept):
        q = N0 @ V[:, j]
        if w[j].imag == 0:
            vecs.append(np.real(q * np.exp(-1j * np.angle(q[np.argmax(np.abs(q))]))))
        elif w[j].imag > 0:  # a conjugate pair: its real two-dimensional invariant subspace
            vecs += [q.real, q.imag]
    basis = sla.orth(np.column_stack(vecs), rcond=1e-10) if vecs else np.zeros((S.shape[1], 0))
    # each kept zero's own eigenvector (complex for a complex w), unit norm: the modes of Eq. 9
    modes = [N0 @ V[:, j] for j in np.flatnonzero(kept)]
    modes = [q / np.linalg.norm(q) for q in modes]
    idx = [j for j in range(len(w)) if finite[j] and not kept[j] and w[j].imag >= 0]
    moved = tuple(complex(w[j]) for j in idx)
    QA = part.Q[:, :na]
    inputs = []
    for j in idx:
        q = N0 @ V[:, j]
        if w[j].imag == 0:
            q = np.real(q * np.exp(-1j * np.angle(q[np.argmax(np.abs(q))])))
        inputs.append(np.linalg.solve(part.B_A, QA.T @ (system.K - w[j] * system.M) @ q))
    n_inf = int((~finite).sum())
    interval = limits.interval(alpha, beta)
    lo, hi = interval
    # a hair inside the interval: an assigned pole exactly on a limit would meet it only to
    # the rounding of the eigenvalues that check it
    inner = (lo * (1 + 1e-6) if lo > 0 else lo, hi * (1 - 1e-6))
    # an empty interval leaves no place to move to (the assignment says so)
    targets = _targets(moved, inputs, *inner, spread) if lo <= hi else ()
    ws = [m[0] for m in targets]
    U_inf = np.zeros((na, 0))
    if n_inf:
        _, _, _, _, _, Z = sla.ordqz(
            A / scale,
            E,
            sort=lambda a, b: np.abs(b) > _INFINITE_TOL * np.hypot(np.abs(a), np.abs(b)),
            output="real",
        )
        Qinf = N0 @ Z[:, len(w) - n_inf :]
        U_inf = sla.orth(np.linalg.solve(part.B_A, part.Q[:, :na].T @ system.M @ Qinf))
        if U_inf.shape[1] != n_inf:
            U_inf = np.zeros((na, 0))  # higher-index chains: no first-order directions
    return ZeroStructure(
        w=w,
        kept=kept,
        kept_basis=basis,
        kept_w=tuple(complex(x) for x in w[kept]),
        kept_modes=np.column_stack(modes) if modes else np.zeros((S.shape[1], 0), complex),
        moved=moved,
        moved_inputs=tuple(inputs),
        n_infinite=n_inf,
        infinite_directions=U_inf,
        interval=interval,
        inner=inner,
        targets=targets,
        outside=(
            limits.first_outside(ws + ([inner[1]] if n_inf else []), alpha, beta)
            if lo <= hi
            else None
        ),
    )
