"""The verification run of Eq. 1 from rest: one plant, or many at once.

The integrators and the recurrences are ``discretization``'s.

A plant with classical damping (V^T C V diagonal for the mass-normalized modes K V = M V W,
as ``assemble``'s C = alpha M + beta K) is run in its own modes (``ModalPlant``): each mode
q_s'' + c_s q_s' + w_s q_s = (V^T B f)_s is discretized as Eq. 1 is (RK4's polynomial and
the exact exponential both commute with the change of basis x = diag(V, V) [q, q']), run as
its own recurrence, and z = V q, z' = V q'.

The plants of a robustness study (``simulate_many_positions``, and ``simulate`` with
``method="lifted"``) are block-lifted (``LiftedResponse``): with blocks of
L steps, x_{bL+j} = Phi^j c_b + sum_i H_{j,i} u_{bL+i} (j = 1..L, i = 0..L) with the Markov
parameters H_{j,i} = Phi^(j-1-i) G0 + Phi^(j-i) G1; the block starts c_b follow a recurrence
of K / L steps (c_{b+1} = Phi^L c_b + sum_i H_{L,i} u_{bL+i}, compiled: ``scan_kernel``), and
every state is then one BLAS product [c_b, u_{bL..bL+L}] @ [Phi^j; H_{j,i}] over all blocks.
The powers and Markov parameters are computed once per plant and serve any input
(``lifted_plant``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.assembly import MechanicalSystem
from .discretization import exact_discretization_stacks, run_recurrence

__all__ = [
    "LiftedResponse",
    "ModalPlant",
    "SimulationResult",
    "lifted_plant",
    "simulate",
    "simulate_positions",
]

# classical damping: V^T C V diagonal to round-off of its largest entry (else block-lifted)
_CLASSICAL = 1e-12
# samples of the modal run evaluated together (its intermediates kept in cache)
_MODAL_CHUNK = 2048


@dataclass(frozen=True)
class ModalPlant:
    """Eq. 1 of one plant in its own modes, discretized: Phi [S x 2 x 2], G0, G1 [S x 2] of
    each mode's recurrence (state [q_s, q_s']), ``BmT`` = (V^T B)^T [m x S] and ``VT`` = V^T
    [S x N] of the mass-normalized mode shapes V. Built by :meth:`of`; :meth:`states` runs any
    forces."""

    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    BmT: np.ndarray
    VT: np.ndarray
    name: str

    @classmethod
    def of(cls, M, C, K, B, ts: float, integrator: str = "rk4", hold: str = "foh"):
        """The modal form of Eq. 1 (M, C, K [N x N], B [N x N_A]), or None when the damping is
        not classical (V^T C V not diagonal to round-off: the modes would couple)."""
        import scipy.linalg as sla

        w, V = sla.eigh(K, M)
        D = V.T @ C @ V
        c = np.diag(D).copy()
        scale = np.abs(D).max()
        if np.abs(D - np.diag(c)).max() > _CLASSICAL * scale:
            return None
        S = len(w)
        one = np.ones((S, 1, 1))
        Phi, G0, G1, name = plant_discretizations(
            one, c[:, None, None], w[:, None, None], one, ts, integrator, hold
        )
        return cls(
            Phi=np.ascontiguousarray(Phi),
            G0=np.ascontiguousarray(G0[:, :, 0]),
            G1=np.ascontiguousarray(G1[:, :, 0]),
            BmT=np.ascontiguousarray((V.T @ B).T),
            VT=np.ascontiguousarray(V.T),
            name=name,
        )

    def states(self, f: np.ndarray):
        """z and z' [K+1 x N] under the forces f [K+1 x N_A] from rest."""
        from .modal_kernel import modal_response

        f = np.ascontiguousarray(f, dtype=float)
        n = self.VT.shape[1]
        z, zdot = np.empty((len(f), n)), np.empty((len(f), n))
        modal_response(self.Phi, self.G0, self.G1, self.BmT, self.VT, f, z, zdot, _MODAL_CHUNK)
        return z, zdot


@dataclass(frozen=True)
class LiftedResponse:
    """x_{k+1} = Phi x_k + G0 u_k + G1 u_{k+1} lifted over blocks of ``block`` steps, for a
    stack of S systems driven by the same input.

    ``Phi_L`` [S x n x n] = Phi^L maps one block start to the next; ``H_end``
    [S x (L+1) m x n] the block's inputs u_{bL..bL+L} (flattened) to its end state from rest
    (the last Markov parameters H_{L,i}); ``W`` [S x (n + (L+1) m) x L p] maps
    [c_b, u_{bL..bL+L}] to the block's states x_{bL+1..bL+L} restricted to ``columns`` (p of
    the n states): Phi^j on the start, H_{j,i} = Phi^(j-1-i) G0 + Phi^(j-i) G1 on the inputs,
    each chosen state times its ``scale`` (1: the states themselves).
    Built once per system by :meth:`of`; :meth:`states` applies it to any input.
    """

    Phi_L: np.ndarray
    H_end: np.ndarray
    W: np.ndarray
    block: int
    columns: np.ndarray
    scale: np.ndarray

    @classmethod
    def of(
        cls,
        Phi: np.ndarray,
        G0: np.ndarray,
        G1: np.ndarray,
        block: int = 8,
        columns=None,
        scale=None,
    ):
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
        scale : sequence of float, optional
            A factor per wanted state: the states come out times it (in another unit).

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
        k = np.ones(len(cols)) if scale is None else np.asarray(scale, float).reshape(len(cols))
        return cls(
            Phi_L=P[:, L].copy(),
            H_end=W[:, n:, L - 1].copy(),
            W=np.ascontiguousarray(W[..., cols] * k).reshape(S, rows, L * len(cols)),
            block=L,
            columns=cols,
            scale=k,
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
            out[:, 0] = x0[:, self.columns] * self.scale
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
        from .scan_kernel import start_scan

        starts = np.empty((S, nb + 1, n))
        PhiLT = np.ascontiguousarray(self.Phi_L.transpose(0, 2, 1))
        start_scan(PhiLT, np.ascontiguousarray(U @ self.H_end), np.array(x0, float), starts)
        H = np.empty((S, nb, n + (L + 1) * m))
        H[:, :, :n] = starts[:, :nb]
        H[:, :, n:] = U
        out = np.empty((S, nb * L + 1, p))
        out[:, 0] = x0[:, self.columns] * self.scale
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
    ((Phi, G0, G1),) = exact_discretization_stacks([(A, Bs)], ts, hold)
    return Phi, G0, G1, "exact-zoh" if hold == "zoh" else "exact-foh"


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
    M,
    C,
    K,
    B,
    f: np.ndarray,
    ts: float,
    columns,
    integrator: str = "rk4",
    hold: str = "foh",
    scale=None,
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
    scale : sequence of float, optional
        A factor per coordinate (``LiftedResponse.of``): e.g. rotations in the figures' deg.

    Returns
    -------
    ndarray [S x K+1 x len(columns)]
        Plant s's coordinates, those of ``simulate`` of that plant alone.
    """
    Phi, G0, G1, _ = plant_discretizations(M, C, K, B, ts, integrator, hold)
    return LiftedResponse.of(Phi, G0, G1, 8, columns, scale).states(f)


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
        ``"modal"`` (``ModalPlant``, for classical damping; otherwise ``"lifted"``),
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
    if method == "modal":
        modal = ModalPlant.of(system.M, system.C, system.K, system.B, ts, integrator, hold)
        if modal is not None:
            z, zdot = modal.states(f)
            t = np.arange(len(f)) * ts
            return SimulationResult(t=t, z=z, zdot=zdot, integrator=modal.name)
        method = "lifted"
    Phi, G0, G1, name = plant_discretizations(*_stack(system), ts, integrator, hold)
    if method == "lifted":
        x = LiftedResponse.of(Phi, G0, G1).states(f)[0]
    else:
        v = np.hstack([f[:-1], f[1:]]) @ np.vstack([G0[0].T, G1[0].T])
        x = run_recurrence(Phi[0], v, method=method)
    n = system.n
    return SimulationResult(t=np.arange(len(f)) * ts, z=x[:, :n], zdot=x[:, n:], integrator=name)
