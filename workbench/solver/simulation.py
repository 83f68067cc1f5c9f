"""Time integration of linear systems x' = A x + Bu u(t) at a fixed step (Eq. 1 and Eq. 9).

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

The plants of a robustness study (``simulate_many_positions``, and ``simulate`` with
``method="lifted"``) are block-lifted (``LiftedResponse``): with blocks of
L steps, x_{bL+j} = Phi^j c_b + sum_i H_{j,i} u_{bL+i} (j = 1..L, i = 0..L) with the Markov
parameters H_{j,i} = Phi^(j-1-i) G0 + Phi^(j-i) G1; the block starts c_b follow a recurrence
of K / L steps (c_{b+1} = Phi^L c_b + sum_i H_{L,i} u_{bL+i}, the scan above), and every state
is then one BLAS product [c_b, u_{bL..bL+L}] @ [Phi^j; H_{j,i}] over all blocks.  The powers
and Markov parameters are computed once per plant and serve any input (``lifted_plant``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .model.assembly import MechanicalSystem

__all__ = [
    "Discretization",
    "LiftedResponse",
    "SimulationResult",
    "exact_discretization",
    "lifted_plant",
    "rk4_discretization",
    "run_recurrence",
    "simulate",
    "simulate_positions",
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
    n, m = Bu.shape
    Maug = np.zeros((n + 2 * m, n + 2 * m))
    Maug[:n, :n] = A * h
    Maug[:n, n : n + m] = Bu * h
    Maug[n : n + m, n + m :] = np.eye(m)
    E = sla.expm(Maug)
    Phi, F0, F1 = E[:n, :n], E[:n, n : n + m], E[:n, n + m :]
    if hold == "zoh":
        return Discretization(
            Phi=Phi, G0=F0, G1=np.zeros_like(F0), Gm=None, h=h, method="exact-zoh"
        )
    return Discretization(Phi=Phi, G0=F0 - F1, G1=F1, Gm=None, h=h, method="exact-foh")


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


def _scan_many(Phi: np.ndarray, v: np.ndarray, x0: np.ndarray, block: int = 8) -> np.ndarray:
    """x_{k+1} = Phi_s x_k + v_{s,k} for a stack of systems s, as a recursive blocked scan.

    Phi [S x n x n], v [S x K x n], x0 [S x n]; returns [S x K+1 x n].  Blocks of ``block``
    steps advance together from zero (one product of the whole stack of blocks per step),
    their starts follow the same recurrence with Phi^L (solved by this function again), and
    the starts' free responses are added by one product: the plain loop's sums grouped
    differently.  Every operation acts on the stack slice by slice as on one system, so one
    system's states do not depend on the others in the stack.
    """
    S, K, n = v.shape
    X = np.empty((S, K + 1, n))
    X[:, 0] = x0
    PhiT = Phi.transpose(0, 2, 1)
    if K <= 2 * block:  # short: step by step
        x = np.asarray(x0, float)[:, None, :]
        for k in range(K):
            x = x @ PhiT + v[:, k : k + 1]
            X[:, k + 1] = x[:, 0]
        return X
    L = block
    nb = -(-K // L)
    if nb * L == K:  # the blocks are views of the inputs and of the result's rows
        V3 = np.ascontiguousarray(v).reshape(S, nb, L, n)
        Y = X[:, 1:].reshape(S, nb, L, n)
    else:
        V3 = np.zeros((S, nb, L, n))
        V3.reshape(S, nb * L, n)[:, :K] = v
        Y = np.empty((S, nb, L, n))
    Y[:, :, 0] = V3[:, :, 0]
    for j in range(1, L):  # state after j+1 steps of each block, from zero
        np.add(Y[:, :, j - 1] @ PhiT, V3[:, :, j], out=Y[:, :, j])
    P = np.empty((S, L, n, n))  # P[:, j] = Phi^(j+1)
    P[:, 0] = Phi
    for j in range(1, L):
        np.matmul(P[:, j - 1], Phi, out=P[:, j])
    C = _scan_many(P[:, L - 1], Y[:, :, L - 1], x0, block)[:, :nb]  # the block starts
    Y += (C @ P.reshape(S, L * n, n).transpose(0, 2, 1)).reshape(S, nb, L, n)
    if nb * L != K:
        X[:, 1:] = Y.reshape(S, nb * L, n)[:, :K]
    return X


@dataclass(frozen=True)
class LiftedResponse:
    """x_{k+1} = Phi x_k + G0 u_k + G1 u_{k+1} lifted over blocks of ``block`` steps, for a
    stack of S systems driven by the same input.

    ``Phi_L`` [S x n x n] = Phi^L maps one block start to the next; ``H_end``
    [S x (L+1) m x n] the block's inputs u_{bL..bL+L} (flattened) to its end state from rest
    (the last Markov parameters H_{L,i}); ``W`` [S x (n + (L+1) m) x L p] maps
    [c_b, u_{bL..bL+L}] to the block's states x_{bL+1..bL+L} restricted to ``columns`` (p of
    the n states): Phi^j on the start, H_{j,i} = Phi^(j-1-i) G0 + Phi^(j-i) G1 on the inputs.
    Built once per system by :meth:`of`; :meth:`states` applies it to any input.
    """

    Phi_L: np.ndarray
    H_end: np.ndarray
    W: np.ndarray
    block: int
    columns: np.ndarray

    @classmethod
    def of(cls, Phi: np.ndarray, G0: np.ndarray, G1: np.ndarray, block: int = 8, columns=None):
        """The lifted form of discretized systems.

        Parameters
        ----------
        Phi : ndarray [n x n] or [S x n x n]
            One step's state map (of each system).
        G0, G1 : ndarray [n x m] or [S x n x m]
            The inputs at the step's start and end (G1 zero for a zero-order hold).
        block : int
            L, the steps of a block.
        columns : sequence of int, optional
            The states wanted (all by default).

        Returns
        -------
        LiftedResponse
        """
        n = np.shape(Phi)[-1]
        Phi = np.asarray(Phi, float).reshape(-1, n, n)
        G0 = np.asarray(G0, float).reshape(-1, n, np.shape(G0)[-1])
        G1 = np.asarray(G1, float).reshape(G0.shape)
        S, n, m = G0.shape
        L = int(block)
        P = np.empty((S, L + 1, n, n))  # P[:, j] = Phi^j
        P[:, 0] = np.eye(n)
        for j in range(1, L + 1):
            np.matmul(P[:, j - 1], Phi, out=P[:, j])
        M0 = np.matmul(P[:, :L], G0[:, None]).transpose(0, 1, 3, 2)  # M0[:, k] = (Phi^k G0)^T
        M1 = np.matmul(P[:, :L], G1[:, None]).transpose(0, 1, 3, 2)
        T = np.zeros((S, L + 1, m, L, n))  # T[:, i, :, j - 1] = H_{j,i}^T
        for j in range(1, L + 1):
            T[:, :j, :, j - 1] += M0[:, j - 1 :: -1]
            T[:, 1 : j + 1, :, j - 1] += M1[:, j - 1 :: -1]
        rows = n + (L + 1) * m
        W = np.empty((S, rows, L, n))
        W[:, :n] = P[:, 1:].transpose(0, 3, 1, 2)  # W[:, :n, j - 1] = (Phi^j)^T
        W[:, n:] = T.reshape(S, (L + 1) * m, L, n)
        cols = np.arange(n) if columns is None else np.asarray(columns, int)
        return cls(
            Phi_L=P[:, L].copy(),
            H_end=W[:, n:, L - 1].copy(),
            W=np.ascontiguousarray(W[..., cols]).reshape(S, rows, L * len(cols)),
            block=L,
            columns=cols,
        )

    def states(self, u: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        """The chosen states x_0..x_K of every system driven by the input samples u.

        Parameters
        ----------
        u : ndarray [K+1 x m]
            Input samples u(k h), the same for every system.
        x0 : ndarray [n] or [S x n], optional
            Initial state (zero: from rest).

        Returns
        -------
        ndarray [S x K+1 x p]
            x_k restricted to ``columns``.
        """
        S, n = self.Phi_L.shape[:2]
        L = self.block
        u = np.asarray(u, float)
        K, m = u.shape[0] - 1, u.shape[1]
        x0 = np.zeros((S, n)) if x0 is None else np.broadcast_to(np.asarray(x0, float), (S, n))
        p = len(self.columns)
        if K == 0:
            out = np.empty((S, 1, p))
            out[:, 0] = x0[:, self.columns]
            return out
        nb = -(-K // L)
        if nb * L == K and u.flags.c_contiguous:
            up = u
        else:  # inputs past the last sample act on no state up to x_K
            up = np.zeros((nb * L + 1, m))
            up[: K + 1] = u
        # block b's inputs u_{bL..bL+L}, overlapping views of the samples
        U = np.lib.stride_tricks.as_strided(
            up, shape=(nb, (L + 1) * m), strides=(L * m * up.itemsize, up.itemsize), writeable=False
        )
        starts = _scan_many(self.Phi_L, U @ self.H_end, x0)[:, :nb]
        H = np.empty((S, nb, n + (L + 1) * m))
        H[:, :, :n] = starts
        H[:, :, n:] = U
        out = np.empty((S, nb * L + 1, p))
        out[:, 0] = x0[:, self.columns]
        for s in range(S):  # each product lands in the plant's rows of the result, no copy
            np.matmul(H[s], self.W[s], out=out[s, 1:].reshape(nb, L * p))
        return out[:, : K + 1]


@dataclass(frozen=True)
class SimulationResult:
    """Forward simulation of Eq. 1: t [K+1], z and z' [K+1 x N] from rest."""

    t: np.ndarray
    z: np.ndarray
    zdot: np.ndarray
    integrator: str


def plant_discretizations(M, C, K, B, ts: float, integrator: str = "rk4", hold: str = "foh"):
    """Eq. 1 of a stack of plants discretized: x_{k+1} = Phi x_k + G0 f_k + G1 f_{k+1}.

    Parameters
    ----------
    M, C, K : ndarray [S x N x N]
        Mass, damping and stiffness of each plant (Eq. 1).
    B : ndarray [S x N x N_A] or [N x N_A]
        The force input.
    ts : float
        Sampling step [s].
    integrator : {"rk4", "exact"}
        RK4 (the paper's ODE4, its half-step input folded in as the hold defines it) or the
        exact discretization of the held forces.
    hold : {"foh", "zoh"}
        Between samples the forces are held linearly or constant.

    Returns
    -------
    Phi : ndarray [S x 2N x 2N]
    G0, G1 : ndarray [S x 2N x N_A]
    name : str
        The integrator's name (``rk4-foh``, ``exact-zoh``, ...).
    """
    M = np.asarray(M, float)
    S, n = M.shape[0], M.shape[-1]
    B = np.broadcast_to(np.asarray(B, float), (S, n, np.shape(B)[-1]))
    m = B.shape[-1]
    # x = [z, z']: A = [[0, I], [-M^-1 K, -M^-1 C]], Bs = [[0], [M^-1 B]] (as state_space)
    A = np.zeros((S, 2 * n, 2 * n))
    A[:, :n, n:] = np.eye(n)
    A[:, n:, :n] = -np.linalg.solve(M, K)
    A[:, n:, n:] = -np.linalg.solve(M, C)
    Bs = np.zeros((S, 2 * n, m))
    Bs[:, n:] = np.linalg.solve(M, B)
    I = np.eye(2 * n)
    if integrator == "rk4":
        hA = ts * A
        hA2 = hA @ hA
        hA3 = hA2 @ hA
        Phi = I + hA + hA2 / 2 + hA3 / 6 + hA3 @ hA / 24
        G0 = ts / 6 * (I + hA + hA2 / 2 + hA3 / 4) @ Bs
        Gm = ts / 6 * (4 * I + 2 * hA + hA2 / 2) @ Bs
        G1 = ts / 6 * Bs
        if hold == "foh":  # the half-step input is the mean of the samples
            return Phi, G0 + 0.5 * Gm, G1 + 0.5 * Gm, f"rk4-{hold}"
        # zero-order hold: every stage of step k sees f_k
        return Phi, G0 + Gm + G1, np.zeros_like(G1), f"rk4-{hold}"
    if integrator != "exact":
        raise ValueError(f"simulation.integrator: unknown integrator {integrator!r}")
    N = 2 * n
    Maug = np.zeros((S, N + 2 * m, N + 2 * m))
    Maug[:, :N, :N] = A * ts
    Maug[:, :N, N : N + m] = Bs * ts
    Maug[:, N : N + m, N + m :] = np.eye(m)
    E = sla.expm(Maug)
    Phi, F0, F1 = E[:, :N, :N], E[:, :N, N : N + m], E[:, :N, N + m :]
    if hold == "zoh":
        return Phi, F0, np.zeros_like(F0), "exact-zoh"
    return Phi, F0 - F1, F1, "exact-foh"


def _stack(system: MechanicalSystem):
    return tuple(getattr(system, k)[None] for k in ("M", "C", "K", "B"))


def lifted_plant(
    system: MechanicalSystem,
    ts: float,
    integrator: str = "rk4",
    hold: str = "foh",
    columns=None,
    block: int = 8,
) -> LiftedResponse:
    """Eq. 1 discretized (RK4 or exact) and lifted over blocks, once per plant.

    Parameters
    ----------
    system : MechanicalSystem
        M, C, K, B of Eq. 1.
    ts : float
        Sampling step [s].
    integrator : {"rk4", "exact"}
        RK4 (the paper's ODE4) or the exact discretization.
    hold : {"foh", "zoh"}
        Between samples the forces are held linearly or constant.
    columns : sequence of int, optional
        The states of x = [z, z'] wanted (all by default).
    block : int
        Steps of a block.

    Returns
    -------
    LiftedResponse
        Its ``states(f)[0]`` are the wanted states for the forces f [K+1 x N_A].
    """
    Phi, G0, G1, _ = plant_discretizations(*_stack(system), ts, integrator, hold)
    return LiftedResponse.of(Phi, G0, G1, block, columns)


def simulate_positions(
    system: MechanicalSystem,
    f: np.ndarray,
    ts: float,
    labels,
    integrator: str = "rk4",
    hold: str = "foh",
) -> np.ndarray:
    """The coordinates ``labels`` of z (Eq. 1 from rest) under the forces ``f``.

    Parameters
    ----------
    system : MechanicalSystem
        M, C, K, B of Eq. 1.
    f : ndarray [K+1 x N_A]
        Forces f(k ts).
    ts : float
        Sampling step [s].
    labels : sequence of str
        The coordinates wanted.
    integrator, hold : str
        As in :func:`simulate`.

    Returns
    -------
    ndarray [K+1 x len(labels)]
        Those columns of ``simulate(...).z``.
    """
    cols = [system.index(lab) for lab in labels]
    return lifted_plant(system, ts, integrator, hold, cols).states(f)[0]


def simulate_many_positions(
    M, C, K, B, f: np.ndarray, ts: float, columns, integrator: str = "rk4", hold: str = "foh"
) -> np.ndarray:
    """Coordinates ``columns`` of z for a stack of plants driven by the same forces (Eq. 1
    from rest): what a Monte Carlo sample of the open-loop drive simulates.

    Parameters
    ----------
    M, C, K : ndarray [S x N x N]
        The plants (Eq. 1).
    B : ndarray [N x N_A] or [S x N x N_A]
        The force input.
    f : ndarray [K+1 x N_A]
        Forces f(k ts).
    ts : float
        Sampling step [s].
    columns : sequence of int
        The coordinates of z wanted.
    integrator, hold : str
        As in :func:`simulate`.

    Returns
    -------
    ndarray [S x K+1 x len(columns)]
        Plant s's coordinates, those of ``simulate`` of that plant alone.
    """
    Phi, G0, G1, _ = plant_discretizations(M, C, K, B, ts, integrator, hold)
    return LiftedResponse.of(Phi, G0, G1, 8, columns).states(f)


def simulate(
    system: MechanicalSystem,
    f: np.ndarray,
    ts: float,
    integrator: str = "rk4",
    hold: str = "foh",
    method: str = "blocked",
) -> SimulationResult:
    """The verification of SPEC §3 item 6: M z'' + C z' + K z = B f(t) (Eq. 1) from rest.

    Parameters
    ----------
    system : MechanicalSystem
        M, C, K, B of Eq. 1.
    f : ndarray [K+1 x N_A]
        Forces f(k ts) (Eq. 10's).
    ts : float
        Sampling step [s].
    integrator : {"rk4", "exact"}
        RK4 (the paper's ODE4) or the exact discretization; they must agree.
    hold : {"foh", "zoh"}
        Between samples the forces are held linearly or constant.
    method : str
        ``"lifted"`` (``LiftedResponse``: the same states to round-off, about twice as fast) or
        one of ``run_recurrence``'s: ``"blocked"`` (the default, the shipped results' rounding:
        the least-squares yardstick amplifies a change of it to 1e-5 of its figures) or
        ``"loop"`` (the step-by-step reference).

    Returns
    -------
    SimulationResult
        t, z and z' [K+1 x N].
    """
    f = np.asarray(f, float)
    Phi, G0, G1, name = plant_discretizations(*_stack(system), ts, integrator, hold)
    if method == "lifted":
        x = LiftedResponse.of(Phi, G0, G1).states(f)[0]
    else:
        v = np.hstack([f[:-1], f[1:]]) @ np.vstack([G0[0].T, G1[0].T])
        x = run_recurrence(Phi[0], v, method=method)
    n = system.n
    return SimulationResult(t=np.arange(len(f)) * ts, z=x[:, :n], zdot=x[:, n:], integrator=name)
