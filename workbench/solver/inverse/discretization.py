"""Fixed-step discretizations of x' = A x + Bu u(t) and their recurrences (Eq. 1 and Eq. 9).

Two integrators, both written as the linear recurrence they are for a linear system:

* ``rk4``: the classical Runge-Kutta scheme (the paper's ODE4).  For a linear system one
  step is exactly x+ = Phi x + G0 u(t) + Gm u(t + h/2) + G1 u(t + h), with
  Phi = I + hA + (hA)^2/2 + (hA)^3/6 + (hA)^4/24,  G0 = h/6 (I + hA + (hA)^2/2 + (hA)^3/4) Bu,
  Gm = h/6 (4 I + 2 hA + (hA)^2/2) Bu,  G1 = h/6 Bu.
* ``exact``: the exact discretization for an input held between samples, zero-order
  (x+ = e^{hA} x + F0 u_k) or first-order (x+ = e^{hA} x + (F0 - F1) u_k + F1 u_{k+1}), from
  one matrix exponential of the augmented system.

A general recurrence (``integrate``, ``run_recurrence``; the inversion's Eq. 9) is evaluated
as a two-level scan (blocks of about sqrt(K / 3) steps advanced together, then chained, the
block starts' free responses added by one matrix product): the plain loop's sums grouped
differently, vectorised, so it is as accurate as the loop (kept as the reference,
``method="loop"``) and tens of times faster.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = [
    "Discretization",
    "exact_discretization",
    "exact_discretization_stacks",
    "rk4_discretization",
    "run_recurrence",
]


@dataclass(frozen=True)
class Discretization:
    """x_{k+1} = Phi x_k + G0 u_k + Gm u_{k+1/2} + G1 u_{k+1} (Gm None when unused)."""

    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    Gm: np.ndarray | None
    h: float
    method: str


def _lfilter(*args, **kw):
    """``scipy.signal.lfilter``, imported when first used: ``scipy.signal`` takes about a
    second to import (it loads ``scipy.stats``), which every process that solves would pay."""
    from scipy.signal import lfilter

    return lfilter(*args, **kw)


def rk4_discretization(A: np.ndarray, Bu: np.ndarray, h: float) -> Discretization:
    """One RK4 step of x' = A x + Bu u as a linear map (stage inputs at t, t+h/2, t+h).

    Parameters
    ----------
    A : ndarray [n x n]
        State matrix (Eq. 1 in first-order form, or Eq. 9).
    Bu : ndarray [n x m]
        Input matrix.
    h : float
        Step [s].

    Returns
    -------
    Discretization
        Phi, G0, Gm, G1 of x+ = Phi x + G0 u(t) + Gm u(t + h/2) + G1 u(t + h).
    """
    n = A.shape[0]
    I = np.eye(n)
    hA = h * A
    hA2 = hA @ hA
    hA3 = hA2 @ hA
    Phi = I + hA + hA2 / 2 + hA3 / 6 + hA3 @ hA / 24
    G0 = h / 6 * (I + hA + hA2 / 2 + hA3 / 4) @ Bu
    Gm = h / 6 * (4 * I + 2 * hA + hA2 / 2) @ Bu
    G1 = h / 6 * Bu
    return Discretization(Phi=Phi, G0=G0, G1=G1, Gm=Gm, h=h, method="rk4")


def exact_discretization(
    A: np.ndarray, Bu: np.ndarray, h: float, hold: str = "foh"
) -> Discretization:
    """Exact discretization of x' = A x + Bu u for a zero- or first-order-held input.

    Parameters
    ----------
    A : ndarray [n x n]
        State matrix (Eq. 1 in first-order form, or Eq. 9).
    Bu : ndarray [n x m]
        Input matrix.
    h : float
        Step [s].
    hold : {"foh", "zoh"}
        Input held linearly or constant between samples.

    Returns
    -------
    Discretization
        Phi = e^{hA} and G0, G1 from one matrix exponential of the augmented system.
    """
    ((Phi, G0, G1),) = exact_discretization_stacks([(A[None], Bu[None])], h, hold)
    name = "exact-zoh" if hold == "zoh" else "exact-foh"
    return Discretization(Phi=Phi[0], G0=G0[0], G1=G1[0], Gm=None, h=h, method=name)


def exact_discretization_stacks(stacks, h: float, hold: str = "foh") -> list[tuple]:
    """``exact_discretization`` of stacks of systems, one ``expm`` of the stacked augmented
    matrices a stack.

    Parameters
    ----------
    stacks : sequence of (A, Bu)
        A [S x n x n] and Bu [S x n x m] of each stack (S may be 0).
    h, hold
        As in :func:`exact_discretization`.

    Returns
    -------
    list of (Phi, G0, G1)
        Phi [S x n x n], G0 and G1 [S x n x m] of each stack, in order.
    """
    out = []
    for A, Bu in stacks:
        S, n, m = Bu.shape
        Maug = np.zeros((S, n + 2 * m, n + 2 * m))
        Maug[:, :n, :n] = A * h
        Maug[:, :n, n : n + m] = Bu * h
        Maug[:, n : n + m, n + m :] = np.eye(m)
        E = sla.expm(Maug) if S else Maug
        Phi, F0, F1 = E[:, :n, :n], E[:, :n, n : n + m], E[:, :n, n + m :]
        out.append((Phi, F0, np.zeros_like(F0)) if hold == "zoh" else (Phi, F0 - F1, F1))
    return out


def run_recurrence(
    Phi: np.ndarray, v: np.ndarray, x0: np.ndarray | None = None, *, method: str = "blocked"
) -> np.ndarray:
    """The linear recurrence x_{k+1} = Phi x_k + v_k for k = 0..K-1.

    Parameters
    ----------
    Phi : ndarray [n x n]
        One step's state map.
    v : ndarray [K x n]
        The inputs' contribution to each step.
    x0 : ndarray [n], optional
        Initial state (zero: from rest).
    method : {"blocked", "modal", "loop"}
        ``"blocked"``: a two-level scan over blocks of about sqrt(K / 3) steps
        (``_blocked_scan``: the loop's sums, vectorised across blocks; stable whatever
        Phi's eigenvectors); ``"modal"``: Phi diagonalised, each mode filtered with
        ``lfilter`` (only for well-conditioned eigenvectors); ``"loop"``: the plain loop
        (the reference).

    Returns
    -------
    ndarray [K+1 x n]
        x_0..x_K.
    """
    n = Phi.shape[0]
    K = v.shape[0]
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, float)
    if method == "modal":
        lam, V = np.linalg.eig(Phi)
        Vi = np.linalg.inv(V)
        w = v @ Vi.T
        y0 = Vi @ x0
        Y = np.empty((K + 1, n), dtype=complex)
        Y[0] = y0
        for i in range(n):
            Y[1:, i], _ = _lfilter([1.0], [1.0, -lam[i]], w[:, i], zi=[lam[i] * y0[i]])
        return (Y @ V.T).real
    if method == "blocked":
        return _blocked_scan(Phi, v, x0)
    if method != "loop":
        raise ValueError(f"unknown recurrence method {method!r}")
    X = np.empty((K + 1, n))
    X[0] = x0
    PhiT = Phi.T
    x = x0
    for k in range(K):
        x = x @ PhiT + v[k]
        X[k + 1] = x
    return X


def _blocked_scan(
    Phi: np.ndarray, v: np.ndarray, x0: np.ndarray, block: int | None = None
) -> np.ndarray:
    """The recurrence as a two-level scan: blocks of length L advance together from zero
    (L matrix products of [blocks x n] by Phi^T), the block starts are chained (one n x n
    matrix-vector product per block), and the free responses Phi^(j+1) c_b of every block
    start are added by one matrix product [blocks x n] @ [n x L n].

    Each state is the loop's sum with its terms grouped differently, so it agrees with the
    loop to rounding (stable whatever Phi's eigenvectors).  L ~ sqrt(K / 3) balances the
    block products against the cheaper chain steps.
    """
    n = Phi.shape[0]
    K = v.shape[0]
    X = np.empty((K + 1, n))
    X[0] = x0
    if K == 0:
        return X
    L = block or max(1, int(np.ceil(np.sqrt(K / 3.0))))
    nb = -(-K // L)
    if nb * L == K:
        V3 = v.reshape(nb, L, n)
        Y = X[1:].reshape(nb, L, n)
    else:
        V3 = np.zeros((nb, L, n))
        V3.reshape(nb * L, n)[:K] = v
        Y = np.empty((nb, L, n))
    PhiT = Phi.T
    y = V3[:, 0].copy()
    Y[:, 0] = y
    for j in range(1, L):
        y = y @ PhiT
        y += V3[:, j]
        Y[:, j] = y  # state after j+1 steps of each block, from zero
    P = np.empty((L, n, n))  # P[j] = Phi^(j+1)
    P[0] = Phi
    for j in range(1, L):
        np.matmul(P[j - 1], Phi, out=P[j])
    C = np.empty((nb, n))  # state at each block start
    c = x0
    last = Y[:, L - 1]
    PL = P[L - 1]
    for b in range(nb):
        C[b] = c
        c = PL @ c + last[b]
    Y += (C @ P.reshape(L * n, n).T).reshape(nb, L, n)
    if nb * L != K:
        X[1:] = Y.reshape(nb * L, n)[:K]
    return X


def _inputs(d: Discretization, u: np.ndarray, u_mid: np.ndarray | None) -> np.ndarray:
    """v_k = G0 u_k + Gm u_{k+1/2} + G1 u_{k+1} for samples u [K+1 x m] (one product)."""
    if d.Gm is None:
        return np.hstack([u[:-1], u[1:]]) @ np.vstack([d.G0.T, d.G1.T])
    if u_mid is None:
        raise ValueError("RK4 needs the input at the half steps")
    return np.hstack([u[:-1], u_mid, u[1:]]) @ np.vstack([d.G0.T, d.Gm.T, d.G1.T])


def integrate(
    d: Discretization, u: np.ndarray, u_mid: np.ndarray | None = None, x0=None, method="blocked"
) -> np.ndarray:
    """States of a discretized system driven by input samples.

    Parameters
    ----------
    d : Discretization
        From ``rk4_discretization`` or ``exact_discretization``.
    u : ndarray [K+1 x m]
        Input samples u(k h).
    u_mid : ndarray [K x m], optional
        The inputs at the half steps (RK4 only).
    x0 : ndarray [n], optional
        Initial state (zero: from rest).
    method : str
        As in ``run_recurrence``.

    Returns
    -------
    ndarray [K+1 x n]
        x_0..x_K.
    """
    return run_recurrence(d.Phi, _inputs(d, u, u_mid), x0, method=method)
