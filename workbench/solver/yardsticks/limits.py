"""The non-minimum-phase floor: the least imposed-output error any causal forces from rest leave.

A right-half-plane transmission zero z_j of the outputs eta = S z (the unstable pole of the
exact internal dynamics, Eq. 7) with output direction w_j (w_j^H [C (z_j I - A)^-1 B] = 0)
forces, for every input that starts at t = 0 from rest and stays bounded (a feeder's drive
runs on; over a finite window an input growing like exp(z_j t) could track exactly), the
interpolation condition w_j^H Eta(z_j) = 0 on the Laplace transform of the achieved outputs.
The error e = eta_des - eta therefore satisfies

    integral_0^inf w_j^H e(t) exp(-z_j t) dt = w_j^H Eta_des(z_j) = c_j    for every j,

and the least error energy compatible with these conditions is c^H G^-1 c with the Gram matrix
G_ji = w_j^H w_i / (z_j + conj(z_i)) of the functions w_j exp(-conj(z_j) t) (the minimal-norm
solution of the linear constraints).  No choice of fictitious output (Eqs. 8-9), nor any other
causal open-loop forces, gets below it; a stable non-causal (pre-actuated) inverse does.
The floor's size tells how much the outputs of a design "see" its zero: it falls to zero when
the zero's output direction is orthogonal to the desired motion.

For the reference's outputs eta_des = g h(t) (SPEC §2), Eta_des(s) = g H(s) with
H(s) = H_T(s) / (1 - exp(-s T)) and H_T the transform of one period.  A soft-started motion
h_cmd = w p (``reference``: envelope w over t_0 = N_s T, then the periodic p) has
H(s) = integral_0^t0 w p e^{-st} dt + e^{-s t0} P_t0(s), with P_t0 the transform of the
periodic p(t + t0) by the formula above (``laplace_of_reference``).  The floor is reported
as the RMS over the run of e_eta(t) (RMS over the imposed outputs at each instant, SPEC §4).
The energy after the run can only shift the condition by about sup|e| exp(-Re z_j T) / Re z_j
(1e-10 of it for the paper's 0.3 s and z = 77 1/s), so the floor holds for the run as well.

A bounded DSM (``modification.floor_constrained_modification``) needs the floor's gradient in
the design variables p (Eq. 22: M and K linear in p, Rayleigh C): ``floor_gradient`` carries
each zero's sensitivity dz (the Rosenbrock matrix's left and right null vectors) and its output
direction's (a bordered solve) through the energy c^H G^-1 c.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..inverse.internal import transmission_zeros
from ..model.assembly import MechanicalSystem
from ..model.reference import Reference

__all__ = [
    "NMPFloor",
    "design_floor",
    "floor_gradient",
    "laplace_of_periodic",
    "laplace_of_reference",
    "nmp_floor",
    "reference_times",
]


@dataclass(frozen=True)
class NMPFloor:
    """``zeros`` the right-half-plane zeros, ``directions`` their unit output directions
    (columns), ``alignment`` |w_j^H g| / |g|, ``energy`` the least error energy [m^2 s] and
    ``rms`` the floor on the run RMS of e_eta(t) [m] over ``duration``."""

    zeros: np.ndarray
    directions: np.ndarray
    alignment: np.ndarray
    energy: float
    rms: float
    duration: float
    labels: tuple

    def as_dict(self) -> dict:
        return {
            "zeros": [[float(z.real), float(z.imag)] for z in self.zeros],
            "alignment": [float(a) for a in self.alignment],
            "energy": self.energy,
            "rms": self.rms,
            "duration": self.duration,
            "outputs": list(self.labels),
        }


def laplace_of_periodic(h, period: float, s: np.ndarray, points: int = 4001) -> np.ndarray:
    """H(s) = integral_0^inf h(t) e^{-st} dt for a T-periodic h that starts at t = 0 (Re s > 0).

    One period by the composite Simpson rule on ``points`` samples, then the geometric sum
    1 / (1 - e^{-sT}) over all periods.

    Parameters
    ----------
    h : callable
        h(t), T-periodic.
    period : float
        T [s].
    s : ndarray
        The points, Re s > 0 (the right-half-plane zeros).
    points : int
        Simpson samples over one period (odd).

    Returns
    -------
    ndarray
        H(s), complex, one per ``s``.
    """
    s = np.atleast_1d(np.asarray(s, complex))
    t, wh = _simpson_samples(h, period, points)
    return _periodic_transform(t, wh, period, s)


def _simpson_samples(h, length: float, points: int):
    """The ``points`` sample times over [0, length] and Simpson's weights times h there."""
    t = np.linspace(0.0, length, points)
    ht = np.asarray(h(t), float)
    w = np.ones(points)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    w *= (t[1] - t[0]) / 3.0
    return t, w * ht


def _exp_sum(t, wh, s: np.ndarray) -> np.ndarray:
    """sum_k wh_k exp(-s t_k) per s, on the uniform grid t_k = k dt: with k = a m + b,
    exp(-s t_k) = exp(-s a m dt) exp(-s b dt), so about 2 sqrt(K) exponentials per s instead
    of K (the products add round-off of a few ulps)."""
    k, dt = len(t), t[1] - t[0]
    m = int(np.ceil(np.sqrt(k)))
    rows = -(-k // m)
    w = np.zeros(rows * m)
    w[:k] = wh
    fine = np.exp(-np.multiply.outer(s, dt * np.arange(m)))
    coarse = np.exp(-np.multiply.outer(s, (dt * m) * np.arange(rows)))
    return np.einsum("sa,sa->s", coarse, fine @ w.reshape(rows, m).T)


def _periodic_transform(t, wh, period: float, s: np.ndarray) -> np.ndarray:
    return _exp_sum(t, wh, s) / (1.0 - np.exp(-s * period))


def reference_times(period: float, soft_start: float, points_per_period: int = 4000):
    """The times at which ``laplace_of_reference`` samples the commanded shape [s]: the soft
    start's window [0, t_0] (an odd count, ``points_per_period`` per period) then one period
    after it (4001 Simpson points); one period from 0 without a soft start."""
    if soft_start <= 0:
        return np.linspace(0.0, period, 4001)
    n = 2 * int(np.ceil(points_per_period * soft_start / period / 2)) + 1  # odd: Simpson
    tw, tr = np.linspace(0.0, soft_start, n), np.linspace(0.0, period, 4001)
    return np.concatenate([tw, tr + soft_start])


def _weighted_samples(h, period: float, soft_start: float):
    """(window, rest) of Simpson's times and weighted samples from the commanded shape ``h``
    on ``reference_times`` (window None without a soft start)."""
    h = np.asarray(h, float)
    if soft_start <= 0:
        return None, _simpson_samples(lambda t: h, period, 4001)
    n = len(h) - 4001
    # after the window the envelope is exactly 1: the shape there is the periodic one
    window = _simpson_samples(lambda t: h[:n], soft_start, n)
    return window, _simpson_samples(lambda t: h[n:], period, 4001)


def _reference_samples(ref: Reference, points_per_period: int):
    """``laplace_of_reference``'s weighted samples of ``ref``'s commanded shape, computed once
    per reference (the DSM's floor constraint evaluates the transform at every step's zeros;
    the samples do not change with the design)."""
    memo = ref.__dict__.setdefault("_laplace_samples", {})
    hit = memo.get(points_per_period)
    if hit is None:
        t = reference_times(ref.period, ref.soft_start, points_per_period)
        hit = _weighted_samples(ref.shape(t)[0], ref.period, ref.soft_start)
        memo[points_per_period] = hit
    return hit


def laplace_of_reference(
    ref: Reference, s: np.ndarray, points_per_period: int = 4000, shape=None
) -> np.ndarray:
    """H(s) of the commanded shape of ``ref`` (Re s > 0).

    The soft start's window by Simpson's rule, then the periodic rest
    (``laplace_of_periodic``) delayed by the window's length.

    Parameters
    ----------
    ref : Reference
        The reference (its shape and soft start, SPEC §2).
    s : ndarray
        The points, Re s > 0.
    points_per_period : int
        Simpson samples per period.
    shape : ndarray, optional
        The commanded shape at ``reference_times`` (for ``points_per_period``), when the
        caller has sampled it (``Reference.sample``'s ``shape_times``).

    Returns
    -------
    ndarray
        H(s), complex, one per ``s``.
    """
    s = np.atleast_1d(np.asarray(s, complex))
    if shape is None:
        window, rest = _reference_samples(ref, points_per_period)
    else:
        window, rest = _weighted_samples(shape, ref.period, ref.soft_start)
    if window is None:
        return _periodic_transform(*rest, ref.period, s)
    t, wh = window
    return _exp_sum(t, wh, s) + np.exp(-s * ref.soft_start) * (
        _periodic_transform(*rest, ref.period, s)
    )


def nmp_floor(
    system: MechanicalSystem,
    outputs,
    gains,
    shape,
    period: float,
    duration: float,
    zeros: tuple | None = None,
    shape_samples=None,
) -> NMPFloor:
    """The floor for outputs ``outputs`` that should move as ``gains * shape(t)``.

    The right-half-plane transmission zeros z_j of the outputs (Eq. 7's unstable poles) and
    their output directions w_j give the least error energy c^H G^-1 c of the module's
    docstring, with c_j = w_j^H g H(z_j).

    Parameters
    ----------
    system : MechanicalSystem
        The assembly (Eq. 1).
    outputs : sequence of str
        The imposed outputs (Eq. 5).
    gains : array_like
        g, one gain per output.
    shape : callable or Reference
        A T-periodic function of t started at t = 0, or a :class:`Reference` (its commanded
        shape, soft start included).
    period : float
        T [s].
    duration : float
        The run's length [s]: the floor is an RMS over it.
    zeros : (ndarray, ndarray), optional
        The outputs' transmission zeros and their output directions, when already computed
        (``transmission_zeros(..., directions=True)``).
    shape_samples : ndarray, optional
        With a :class:`Reference` ``shape``: its commanded shape at ``reference_times``, when
        already sampled.

    Returns
    -------
    NMPFloor
        The zeros, directions, alignments, energy [m^2 s] and RMS floor [m]; zero when there is
        no right-half-plane zero.
    """
    if zeros is None:
        zeros = transmission_zeros(system, system.selection(tuple(outputs)), directions=True)
    z, W = zeros
    rhp = z.real > 1e-9 * np.maximum(1.0, np.abs(z))
    z, W = z[rhp], W[:, rhp]
    g = np.asarray(gains, float)
    if z.size == 0:
        return NMPFloor(z, W, np.zeros(0), 0.0, 0.0, float(duration), tuple(outputs))
    H = (
        laplace_of_reference(shape, z, shape=shape_samples)
        if isinstance(shape, Reference)
        else laplace_of_periodic(shape, period, z)
    )
    c = (W.conj().T @ g) * H
    G = (W.conj().T @ W) / (z[:, None] + z.conj()[None, :])  # G_ji = w_j^H w_i / (z_j + conj z_i)
    energy = float(np.real(c.conj() @ np.linalg.solve(G, c)))
    energy = max(energy, 0.0)
    rms = float(np.sqrt(energy / (duration * len(g))))
    align = np.abs(W.conj().T @ g) / max(np.linalg.norm(g), 1e-300)
    return NMPFloor(z, W, align, energy, rms, float(duration), tuple(outputs))


def design_floor(
    system: MechanicalSystem,
    design,
    ref: Reference | None = None,
    *,
    gains=None,
    zeros: tuple | None = None,
    shape_samples=None,
) -> NMPFloor:
    """The floor of a design's imposed outputs over its run.

    Parameters
    ----------
    system : MechanicalSystem
        The design's assembly (Eq. 1).
    design : FeederDesign
        The design: its outputs and run duration (``simulation.duration``).
    ref : Reference, optional
        Its reference, when the caller has built it already.
    gains : array_like, optional
        ``ref.gains(design.outputs)``, when already computed.
    zeros : (ndarray, ndarray), optional
        The outputs' transmission zeros with their directions (``nmp_floor``).
    shape_samples : ndarray, optional
        The reference's commanded shape at ``reference_times`` (``nmp_floor``).

    Returns
    -------
    NMPFloor
        ``nmp_floor`` of the outputs ``design.outputs`` moving as their gains times the
        reference's commanded shape (soft start included).
    """
    ref = Reference(design.reference) if ref is None else ref
    return nmp_floor(
        system,
        design.outputs,
        ref.gains(design.outputs) if gains is None else gains,
        ref,
        ref.period,
        design.simulation.duration,
        zeros,
        shape_samples,
    )


def floor_gradient(
    system: MechanicalSystem,
    dM: np.ndarray,
    dK: np.ndarray,
    alpha: float,
    beta: float,
    outputs,
    gains,
    ref: Reference,
    duration: float,
) -> tuple[NMPFloor, np.ndarray]:
    """The floor (``nmp_floor``) and its gradient in p for M(p) = M + sum_i p_i dM_i,
    K(p) = K + sum_i p_i dK_i and Rayleigh damping C = alpha M + beta K (Eq. 22), at p = 0 of
    ``system`` (the design at the point asked about).

    A right-half-plane zero z makes the second-order Rosenbrock matrix
    R(s) = [[s^2 M + s C + K, B], [S, 0]] singular, with right and left null vectors r, l
    (the output part of l is the zero's output direction w: w^H S P(z)^-1 B = 0).  For a simple
    zero, dz = -l^H dR r / (l^H R'(z) r) with dR = [[dK + z dC + z^2 dM, 0], [0, 0]] and
    R'(z) = [[2 z M + C, 0], [0, 0]]; the left null vector moves by the bordered solve
    [[R^H, r], [l^H, 0]] [dl; mu] = [-(dR + R' dz)^H l; 0].  R is scaled to unit size first
    (its null vectors come from an SVD).  The energy c^H G^-1 c (module docstring) does not
    change when a direction w_j is scaled, so the output parts of l serve as the directions;
    with y = G^-1 c, dE = 2 Re(y^H dc) - Re(y^H dG y) and d rms = dE / (2 rms duration N_A).
    H'(z) by a central difference along the real axis (H is analytic there).

    Returns
    -------
    floor : NMPFloor
        ``nmp_floor`` of the outputs at ``system``.
    grad : ndarray [N_p]
        d floor.rms / dp_i [m].
    """
    fl = nmp_floor(system, outputs, gains, ref, ref.period, duration)
    dM, dK = np.asarray(dM, float), np.asarray(dK, float)
    n_p = len(dM)
    grad = np.zeros(n_p)
    if fl.zeros.size == 0 or fl.rms <= 0.0:
        return fl, grad
    M, C, K, B = system.M, system.C, system.K, system.B
    S = system.selection(tuple(outputs))
    n, m, q = M.shape[0], B.shape[1], S.shape[0]
    dC = alpha * dM + beta * dK
    z = fl.zeros
    k = z.size
    Wl = np.empty((q, k), complex)
    dz = np.empty((k, n_p), complex)
    dW = np.empty((q, k, n_p), complex)
    for j, zj in enumerate(z):
        P2 = zj * zj * M + zj * C + K
        sc = float(np.abs(P2).max()) or 1.0
        d = np.concatenate([np.full(n, sc**-0.5), np.full(m, sc**0.5)])  # R~ = D R D
        R = np.zeros((n + q, n + m), complex)
        R[:n, :n], R[:n, n:], R[n:, :n] = P2, B, S
        Rs = d[: n + q, None] * R * d[None, : n + m]
        U, sv, Vh = np.linalg.svd(Rs)
        r, ell = d[: n + m] * Vh[-1].conj(), d[: n + q] * U[:, -1]  # R r = 0, l^H R = 0
        dR = (dK + zj * dC + zj * zj * dM).astype(complex)  # [N_p x N x N], upper-left block
        Rp = 2.0 * zj * M + C
        den = ell[:n].conj() @ Rp @ r[:n]
        dz[j] = -np.einsum("i,pij,j->p", ell[:n].conj(), dR, r[:n]) / den
        # -(dR + R' dz)^H l, only its first N entries are nonzero
        b = np.zeros((n + m, n_p), complex)
        b[:n] = -(
            np.einsum("pji,j->ip", dR.conj(), ell[:n])
            + np.outer(Rp.conj().T @ ell[:n], dz[j].conj())
        )
        # in the scaled coordinates l = D l~: R~^H dl~ = D b, bordered by r~ and l~
        rs, ls = r / d[: n + m], ell / d[: n + q]
        Bord = np.zeros((n + m + 1, n + q + 1), complex)
        Bord[: n + m, : n + q] = Rs.conj().T
        Bord[: n + m, n + q] = rs
        Bord[n + m, : n + q] = ls.conj()
        rhs = np.zeros((n + m + 1, n_p), complex)
        rhs[: n + m] = d[: n + m, None] * b
        dls = np.linalg.solve(Bord, rhs)[: n + q]
        Wl[:, j] = ell[n:]
        dW[:, j, :] = d[n:, None] * dls[n:]
    g = np.asarray(gains, float)
    hz = laplace_of_reference(ref, z)
    step = 1e-6 * np.maximum(np.abs(z), 1.0)
    dH = (laplace_of_reference(ref, z + step) - laplace_of_reference(ref, z - step)) / (2 * step)
    wg = Wl.conj().T @ g
    c = wg * hz
    den_g = z[:, None] + z.conj()[None, :]
    G = (Wl.conj().T @ Wl) / den_g
    y = np.linalg.solve(G, c)
    for i in range(n_p):
        dw = dW[:, :, i]
        dzi = dz[:, i]
        dc = (dw.conj().T @ g) * hz + wg * dH * dzi
        dG = (dw.conj().T @ Wl + Wl.conj().T @ dw) / den_g - G * (
            dzi[:, None] + dzi.conj()[None, :]
        ) / den_g
        dE = 2.0 * np.real(y.conj() @ dc) - np.real(y.conj() @ dG @ y)
        grad[i] = dE / (2.0 * fl.rms * fl.duration * len(g))
    return fl, grad
