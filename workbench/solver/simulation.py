"""Time integration of linear systems x' = A x + Bu u(t) at a fixed step (Eq. 1 and Eq. 9).

Two integrators, both written as the linear recurrence they are for a linear system:

* ``rk4``: the classical Runge-Kutta scheme (the paper's ODE4).  For a linear system one
  step is exactly x+ = Phi x + G0 u(t) + Gm u(t + h/2) + G1 u(t + h), with
  Phi = I + hA + (hA)^2/2 + (hA)^3/6 + (hA)^4/24,  G0 = h/6 (I + hA + (hA)^2/2 + (hA)^3/4) Bu,
  Gm = h/6 (4 I + 2 hA + (hA)^2/2) Bu,  G1 = h/6 Bu.
* ``exact``: the exact discretization for an input held between samples, zero-order
  (x+ = e^{hA} x + F0 u_k) or first-order (x+ = e^{hA} x + (F0 - F1) u_k + F1 u_{k+1}), from
  one matrix exponential of the augmented system.

The recurrence is evaluated mode by mode (diagonalising Phi and filtering each mode with
``scipy.signal.lfilter``), which is exact in exact arithmetic and hundreds of times faster
than a Python loop; when Phi's eigenvectors are ill-conditioned it falls back to the loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.signal import lfilter

from .assembly import MechanicalSystem

__all__ = [
    "Discretization",
    "rk4_discretization",
    "exact_discretization",
    "run_recurrence",
    "SimulationResult",
    "simulate",
]

_MODAL_COND_LIMIT = 1e8


@dataclass(frozen=True)
class Discretization:
    """x_{k+1} = Phi x_k + G0 u_k + Gm u_{k+1/2} + G1 u_{k+1} (Gm None when unused)."""

    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    Gm: np.ndarray | None
    h: float
    method: str


def rk4_discretization(A: np.ndarray, Bu: np.ndarray, h: float) -> Discretization:
    """One RK4 step of x' = A x + Bu u as a linear map (stage inputs at t, t+h/2, t+h)."""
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


def exact_discretization(A: np.ndarray, Bu: np.ndarray, h: float, hold: str = "foh") -> Discretization:
    """Exact discretization of x' = A x + Bu u for a zero- or first-order-held input."""
    n, m = Bu.shape
    Maug = np.zeros((n + 2 * m, n + 2 * m))
    Maug[:n, :n] = A * h
    Maug[:n, n : n + m] = Bu * h
    Maug[n : n + m, n + m :] = np.eye(m)
    E = sla.expm(Maug)
    Phi, F0, F1 = E[:n, :n], E[:n, n : n + m], E[:n, n + m :]
    if hold == "zoh":
        return Discretization(Phi=Phi, G0=F0, G1=np.zeros_like(F0), Gm=None, h=h, method="exact-zoh")
    return Discretization(Phi=Phi, G0=F0 - F1, G1=F1, Gm=None, h=h, method="exact-foh")


def run_recurrence(Phi: np.ndarray, v: np.ndarray, x0: np.ndarray | None = None, *, method: str = "auto") -> np.ndarray:
    """x_{k+1} = Phi x_k + v_k for k = 0..K-1; returns x_0..x_K as [K+1 x n].

    ``method``: ``"modal"`` (diagonalise Phi, one first-order filter per mode), ``"loop"``
    (plain loop, the reference) or ``"auto"`` (modal unless the eigenvectors are
    ill-conditioned).
    """
    n = Phi.shape[0]
    K = v.shape[0]
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, float)
    if method in ("auto", "modal"):
        lam, V = np.linalg.eig(Phi)
        cond = np.linalg.cond(V)
        if method == "modal" or cond < _MODAL_COND_LIMIT:
            Vi = np.linalg.inv(V)
            w = v @ Vi.T  # modal inputs [K x n]
            y0 = Vi @ x0
            Y = np.empty((K + 1, n), dtype=complex)
            Y[0] = y0
            for i in range(n):
                Y[1:, i], _ = lfilter([1.0], [1.0, -lam[i]], w[:, i], zi=[lam[i] * y0[i]])
            return (Y @ V.T).real
    X = np.empty((K + 1, n))
    X[0] = x0
    PhiT = Phi.T
    x = x0
    for k in range(K):
        x = x @ PhiT + v[k]
        X[k + 1] = x
    return X


def _inputs(d: Discretization, u: np.ndarray, u_mid: np.ndarray | None) -> np.ndarray:
    """v_k = G0 u_k + Gm u_{k+1/2} + G1 u_{k+1} for samples u [K+1 x m]."""
    v = u[:-1] @ d.G0.T + u[1:] @ d.G1.T
    if d.Gm is not None:
        if u_mid is None:
            raise ValueError("RK4 needs the input at the half steps")
        v += u_mid @ d.Gm.T
    return v


def integrate(d: Discretization, u: np.ndarray, u_mid: np.ndarray | None = None, x0=None, method="auto") -> np.ndarray:
    """States x_0..x_K of the discretized system driven by samples u [K+1 x m]."""
    return run_recurrence(d.Phi, _inputs(d, u, u_mid), x0, method=method)


@dataclass(frozen=True)
class SimulationResult:
    """Forward simulation of Eq. 1: t [K+1], z and z' [K+1 x N] from rest."""

    t: np.ndarray
    z: np.ndarray
    zdot: np.ndarray
    integrator: str


def simulate(system: MechanicalSystem, f: np.ndarray, ts: float, integrator: str = "rk4", hold: str = "foh", method="auto") -> SimulationResult:
    """Simulate M z'' + C z' + K z = B f(t) from rest under forces sampled at ``ts``.

    ``f`` [K+1 x N_A] holds f(k ts); between samples it is held linearly (``foh``) or
    constant (``zoh``).  ``integrator`` is ``"rk4"`` or ``"exact"``.
    """
    f = np.asarray(f, float)
    A, Bs = system.state_space()
    if integrator == "rk4":
        d = rk4_discretization(A, Bs, ts)
        if hold == "foh":
            v = _inputs(d, f, 0.5 * (f[:-1] + f[1:]))
        else:  # zero-order hold: every stage of step k sees f_k
            v = f[:-1] @ (d.G0 + d.Gm + d.G1).T
        name = f"rk4-{hold}"
    elif integrator == "exact":
        d = exact_discretization(A, Bs, ts, hold)
        v = _inputs(d, f, None)
        name = d.method
    else:
        raise ValueError(f"simulation.integrator: unknown integrator {integrator!r}")
    x = run_recurrence(d.Phi, v, method=method)
    n = system.n
    return SimulationResult(t=np.arange(len(f)) * ts, z=x[:, :n], zdot=x[:, n:], integrator=name)
