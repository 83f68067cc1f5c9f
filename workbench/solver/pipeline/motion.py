"""The exact periodic motion as the fictitious output's drive, inverted mode by mode (Eqs. 6-10)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..inverse.frequency import exact_inverse, harmonic_s
from ..inverse.inversion import causal_inversion
from ..inverse.partition import OutputMap
from ..inverse.redefinition import (
    Redefinition,
    rayleigh,
)
from ..model.assembly import MechanicalSystem
from ..model.design import FeederDesign
from ..model.reference import Reference
from ..yardsticks.periodic import harmonics_for_tolerance

__all__ = ["ENVELOPE_TERMS", "motion_drive"]


def motion_inversion(
    system: MechanicalSystem,
    part,
    design: FeederDesign,
    ref: Reference,
    actual: OutputMap,
    red: Redefinition,
    t: np.ndarray,
    integrator: str,
    ramp_periods: float | None = None,
):
    """The causal inversion (Eqs. 9, 6, 10) of a redefinition driven by the exact periodic
    motion, by superposition: the ramped exact motion z_d(t) (``motion_drive`` with D = I),
    whose forces B_A^-1 Q_A^T (M z_d'' + C z_d' + K z_d) (Eq. 10) are analytic, plus the
    deviation integrated from rest through Eq. 9 with the fictitious map, driven by what z_d
    leaves of eta_des (eta_des - S z_d: the harmonics beyond the drive's and the ramp) and by
    what z_d leaves of the unactuated rows of Eq. 3 while it ramps in.  The same chain as
    integrating the whole drive, but the time integration carries only the deviation, so an
    ill-conditioned Eq. 9 (a stiff, non-normal companion form) costs its relative accuracy
    on that small part alone."""
    kw = dict(harmonics=red.drive_harmonics, ramp_periods=ramp_periods)
    n = system.n
    series = motion_drive(system, design, ref, actual, None, D=np.eye(n), with_desired=False, **kw)
    seen = {}

    def zd_fn(tt):
        # each grid (the steps, RK4's half steps) is asked for twice: computed once
        key = (len(tt), float(tt[0]), float(tt[-1]))
        if key not in seen:
            seen[key] = series(tt)
        return seen[key]

    S = actual.S

    def rest(tt):
        """eta_des - S z_d (and its derivatives)."""
        e, de, dde = ref.desired(design.outputs, tt)
        zz, dzz, ddzz = zd_fn(tt)
        return e - S @ zz, de - S @ dzz, dde - S @ ddzz

    na = part.n_a
    QA, QU = part.Q[:, :na], part.Q[:, na:]
    PU = [QU.T @ system.M, QU.T @ system.C, QU.T @ system.K]

    ramp_end = ramp_seconds(design, ref, ramp_periods)

    def residual(tt):
        """Q_U^T (M z_d'' + C z_d' + K z_d): z* meets the unactuated rows, so only the ramp
        leaves a residual (computed there alone)."""
        zz, dzz, ddzz = zd_fn(tt)
        out = np.zeros((PU[0].shape[0], len(tt)))
        on = tt < ramp_end * (1 + 1e-12)
        out[:, on] = PU[0] @ ddzz[:, on] + PU[1] @ dzz[:, on] + PU[2] @ zz[:, on]
        return out

    ab = rayleigh(system) if red.modes is not None else None
    if ab is not None:
        dev = _modal_deviation(system, part, red, rest, residual, t, *ab)
    else:
        dev = causal_inversion(
            part,
            red.fictitious_map,
            red.internal,
            rest,
            t,
            integrator=integrator,
            unactuated=residual,
        )
    z, dz, ddz = zd_fn(t)
    F = [np.linalg.solve(part.B_A, QA.T @ X) for X in (system.M, system.C, system.K)]
    fd = F[0] @ ddz + F[1] @ dz + F[2] @ z  # Eq. 10 on z_d, rows of the actuated part only
    zp = dev.z_planned + z.T
    return replace(dev, f=dev.f + fd.T, z_planned=zp, q_A=zp @ QA, q_U=zp @ QU)


# coordinates from which the verification takes the lifted response (faster on long trays);
# below, the blocked scan the shipped session was made with (the two agree to round-off)
LIFTED_FROM = 60


def _sim_method(system) -> str:
    return "lifted" if system.n >= LIFTED_FROM else "blocked"


def _modal_deviation(system, part, red, rest, residual, t, alpha: float, beta: float):
    """Eq. 9 for the deviation in the assigned kernel's own modes (Rayleigh damping).

    With delta = N x + Pi e (N the kernel's eigenvectors, ``red.modes``; Pi a right inverse
    of S~; e what the fictitious output must follow), the unactuated rows of Eq. 3 read
    G (x'' + (alpha + beta W) x' + W x) = b with G = Q_U^T M N and W = diag(w): one scalar
    second-order equation per mode, each discretized exactly (first-order hold) and run as
    its own small recurrence.  The companion form of Eq. 9 mixes modes a million times apart
    in speed (its eigenvectors' condition reaches 1e9 on long trays); the modes do not.
    Exact in time whatever ``simulation.integrator`` (which the verification keeps)."""
    from ..inverse.inversion import Inversion

    h = float(t[1] - t[0])
    na = part.n_a
    QA, QU = part.Q[:, :na], part.Q[:, na:]
    M, C, K = system.M, system.C, system.K
    St = red.S_tilde
    Pi = St.T @ np.linalg.inv(St @ St.T)
    e, de, dde = rest(t)
    # the small maps first: every product with a [n x len(t)] array is one thin product
    b = -residual(t) - (QU.T @ M @ Pi) @ dde - (QU.T @ C @ Pi) @ de - (QU.T @ K @ Pi) @ e
    N, W = red.modes, red.modal_w
    GM = QU.T @ M @ N
    if np.abs(N.imag).max() == 0.0:  # every mode real: real arithmetic, a quarter the work
        phi = np.linalg.solve(GM.real, b).astype(complex)
    else:
        phi = np.linalg.solve(GM, b.astype(complex))  # [N_U x len(t)]
    # a real mode: its state [x, x']; a complex pair: the member with Im w > 0 alone, its
    # state realified [Re x, Re x', Im x, Im x'] (the other member is its conjugate)
    tol = 1e-12 * np.abs(W).max()
    real = np.array([j for j, w in enumerate(W) if abs(w.imag) <= tol], dtype=int)
    cplx = np.array([j for j, w in enumerate(W) if w.imag > tol], dtype=int)
    xr, dxr = _mode_states(W[real].real, phi[real].real[:, :, None], alpha, beta, h)
    uc = np.stack([phi[cplx].real, phi[cplx].imag], axis=2)
    Xc, dXc = _mode_states(W[cplx], uc, alpha, beta, h)
    xc, dxc = Xc[0] + 1j * Xc[1], dXc[0] + 1j * dXc[1]
    wr, wc = W[real].real[:, None], W[cplx][:, None]
    ddxr = phi[real].real - (alpha + beta * wr) * dxr - wr * xr
    ddxc = phi[cplx] - (alpha + beta * wc) * dxc - wc * xc
    Nr, Nc = N[:, real].real, 2.0 * N[:, cplx]  # a pair: N_j x_j plus its conjugate
    F = [np.linalg.solve(part.B_A, QA.T @ X) for X in (M, C, K)]

    def through(Amap, er, xr_, xc_):
        """Amap (Pi e + N_r x_r + Re(N_c x_c)), the maps multiplied first (None: the motion)."""
        P, R, Q = (Pi, Nr, Nc) if Amap is None else (Amap @ Pi, Amap @ Nr, Amap @ Nc)
        return P @ er + R @ xr_ + Q.real @ xc_.real - Q.imag @ xc_.imag

    # Eq. 10, its actuated rows only: the forces from the modes, never from dz', dz''
    f = through(F[0], dde, ddxr, ddxc) + through(F[1], de, dxr, dxc) + through(F[2], e, xr, xc)
    zp = through(None, e, xr, xc).T
    return Inversion(t=t, f=f.T, q_U=zp @ QU, q_A=zp @ QA, z_planned=zp)


def _mode_states(w, u, alpha, beta, h):
    """x, x' of the modes x'' + (alpha + beta w) x' + w x = u from rest, each mode exactly
    discretized (first-order hold) and run as its own recurrence in one stacked scan.

    ``w`` [S] real, or complex with the state realified; ``u`` [S x len(t) x m] (m = 1
    real, 2 the real and imaginary parts).  Returns x, x' [S x len(t)], or for complex w
    [2 x S x len(t)] each (real, imaginary)."""
    from ..inverse.discretization import _scan_many, exact_discretization

    S, K1, m = u.shape
    if S == 0:
        z = np.zeros((0, K1))
        return (z, z) if m == 1 else (np.zeros((2, 0, K1)), np.zeros((2, 0, K1)))
    n = 2 * m
    Phi = np.empty((S, n, n))
    G0 = np.empty((S, n, m))
    G1 = np.empty((S, n, m))
    for s, wj in enumerate(w):
        Ac = np.array([[0.0, 1.0], [-wj, -(alpha + beta * wj)]])
        if m == 2:
            A = np.block([[Ac.real, -Ac.imag], [Ac.imag, Ac.real]])
            Bu = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
        else:
            A, Bu = Ac.real, np.array([[0.0], [1.0]])
        d = exact_discretization(A, Bu, h, "foh")
        Phi[s], G0[s], G1[s] = d.Phi, d.G0, d.G1
    v = u[:, :-1] @ G0.transpose(0, 2, 1) + u[:, 1:] @ G1.transpose(0, 2, 1)
    X = _scan_many(Phi, v, np.zeros((S, n)), 32)  # [S x len(t) x n]; long blocks suit tiny n
    if m == 1:
        return X[:, :, 0], X[:, :, 1]
    return X[:, :, [0, 2]].transpose(2, 0, 1), X[:, :, [1, 3]].transpose(2, 0, 1)


# d^j z*/ds^j, j = 1..ENVELOPE_TERMS, in the soft start's motion (``motion_drive``): one term
# (the higher envelope derivatives jump at both ends of the quintic ramp, and their finite
# differences are rougher)
ENVELOPE_TERMS = 1


def ramp_seconds(design: FeederDesign, ref: Reference, ramp_periods: float | None = None) -> float:
    """How long the exact motion takes to ramp in [s]: the soft start's envelope, or without
    one ``ramp_periods`` (None: ``yardsticks.ramp_periods``) periods."""
    if ref.soft_start > 0:
        return ref.soft_start
    ramp = design.yardsticks.ramp_periods if ramp_periods is None else ramp_periods
    return ramp * ref.period


def motion_drive(
    system: MechanicalSystem,
    design: FeederDesign,
    ref: Reference,
    actual: OutputMap,
    S_tilde: np.ndarray,
    terms: int = ENVELOPE_TERMS,
    harmonics: int | None = None,
    ramp_periods: float | None = None,
    *,
    D: np.ndarray | None = None,
    with_desired: bool = True,
):
    """eta~_des(t) = S~ z(t) and its two derivatives: what the collocated fallback follows.

    z*(s) = P(s)^-1 B (S P(s)^-1 B)^-1 E is the exact motion for output phasors E at s
    (``frequency.exact_inverse``; Eq. 1 in the frequency domain), over the harmonics the
    yardsticks use (``yardsticks.tolerance``).  Under the soft start the outputs are
    w(t) p(t), w the quintic envelope; for a polynomial envelope the exact particular motion is

        z(t) = Re sum_k sum_j w^(j)(t) / j! d^j z*/ds^j (s_k) e^(s_k t)

    (the response of a rational H(s) to w(t) e^(st) is sum_j w^(j) H^(j)(s) e^(st) / j!), and
    since S z*(s) = E for every s, S d^j z*/ds^j = 0 for j >= 1: S z(t) = w(t) p(t) exactly.
    The terms j = 1..``terms`` (finite differences of z* along the imaginary axis, at most 3)
    make the start-up follow the envelope instead of lagging it; j = 0 alone is w(t) z*_p(t).
    The series stops at ``terms``: the rest is the start-up error, which the stable internal
    dynamics then settles (see ``ENVELOPE_TERMS``).  With eta_des analytic in place of its
    truncated series, eta~ = eta_des + (S~ - S) z.  Once w = 1 the chain settles on z* exactly.
    Without a soft start the envelope is the yardsticks' ramp-in.

    Parameters
    ----------
    system : MechanicalSystem
        The assembly (Eq. 1).
    design : FeederDesign
        The design (outputs, ``yardsticks.tolerance`` and ``ramp_periods``).
    ref : Reference
        Its reference.
    actual : OutputMap
        The imposed outputs' map S (Eq. 5).
    S_tilde : ndarray
        The fictitious output map S~ (Eq. 8).
    terms : int
        The envelope derivatives kept, 0 to 3.
    harmonics : int, optional
        How many harmonics z* follows exactly (the rest of eta_des drives eta~ as is); None:
        those the yardsticks carry (``yardsticks.tolerance``).
    ramp_periods : float, optional
        Without a soft start, the ramp-in of z* [periods]; None: ``yardsticks.ramp_periods``.
    D : ndarray, optional
        The map applied to the series instead of S~ - S (the identity gives the ramped exact
        motion z(t) itself, [N x len(t)]; -S the part of eta_des the series leaves).
    with_desired : bool
        Add eta_des(t) (the drive); False returns the series alone.

    Returns
    -------
    callable
        ``eta_fn(t) -> (eta~, eta~', eta~'')``, each [N_A x len(t)], for the causal inversion
        (Eqs. 9, 6, 10) with the fictitious map itself.
    """
    K = harmonics or min(harmonics_for_tolerance(ref, design.yardsticks.tolerance), 400)
    orders = np.arange(K + 1)  # consecutive: the series' exponentials by recurrence
    s = harmonic_s(ref.omega, orders)
    E = ref.phasors(design.outputs, orders)
    D = np.asarray(S_tilde) - actual.S if D is None else np.asarray(D, float)
    dw_ = min(1.0, 5e-3 * ref.omega)  # finite-difference step along the imaginary axis [rad/s]
    zs = [exact_inverse(system, actual.S, s + 1j * m * dw_, E)[1] for m in (-2, -1, 0, 1, 2)]
    # d^j/ds^j = (-i)^j d^j/domega^j, five-point stencils
    d1 = (zs[0] - 8 * zs[1] + 8 * zs[3] - zs[4]) / (12 * dw_)
    d2 = (-zs[0] + 16 * zs[1] - 30 * zs[2] + 16 * zs[3] - zs[4]) / (12 * dw_**2)
    d3 = (-zs[0] + 2 * zs[1] - 2 * zs[3] + zs[4]) / (2 * dw_**3)
    derivs = [zs[2], -1j * d1, -d2, 1j * d3][: terms + 1]
    fact = [1.0, 1.0, 2.0, 6.0]
    P = [(Z @ D.T) / fact[j] for j, Z in enumerate(derivs)]  # [K+1 x N_A] each
    Ts = ramp_seconds(design, ref, ramp_periods)
    # the quintic 10u^3 - 15u^4 + 6u^5 and its derivatives in u
    qd = [np.polynomial.Polynomial([0, 0, 0, 10, -15, 6]).deriv(m) for m in range(6)]

    def envelope(t, m):
        """d^m w / dt^m (w = 1 after the ramp, 0 before)."""
        u = np.clip(t / Ts, 0.0, 1.0)
        if m == 0:
            return qd[0](u)
        return np.where((t > 0) & (t < Ts), qd[m](u) / Ts**m, 0.0)

    na = D.shape[0]
    # every term and derivative in one right factor: [K+1 x (terms * 3 * na)]
    R = np.concatenate([(s**r)[:, None] * Pj for Pj in P for r in range(3)], axis=1)

    R0 = R[:, : 3 * na]  # the j = 0 term alone: all there is once the ramp is over

    def series(t, RR, nterms):
        """g_j^(r)(t) for j < nterms, time-major [len(t) x nterms x 3 x na]."""
        g = np.empty((len(t), nterms, 3, na))
        flat = g.reshape(len(t), -1)
        for a in range(0, len(t), 8192):  # chunks: no [len(t) x K] matrix over the whole run
            # s = j k w_F, k = 0..K: e^{st} = (e^{j w_F t})^k, one cos and sin per sample
            base = np.exp(1j * ref.omega * t[a : a + 8192])
            ex = np.empty((len(base), len(s)), complex)
            ex[:, 0] = 1.0
            for k in range(1, len(s)):
                ex[:, k] = ex[:, k - 1] * base
            flat[a : a + 8192] = ex.real @ RR.real - ex.imag @ RR.imag
        return g

    def fn(t):
        t = np.asarray(t, float)
        e, de, dde = (np.zeros((len(t), na)) for _ in range(3))
        ramp = t < Ts
        if ramp.any():
            tr = t[ramp]
            g = series(tr, R, len(P))
            w = [envelope(tr, m)[:, None] for m in range(len(P) + 2)]
            for j in range(len(P)):
                g0, g1, g2 = g[:, j, 0], g[:, j, 1], g[:, j, 2]
                e[ramp] += w[j] * g0
                de[ramp] += w[j + 1] * g0 + w[j] * g1
                dde[ramp] += w[j + 2] * g0 + 2 * w[j + 1] * g1 + w[j] * g2
        if (~ramp).any():  # w = 1, its derivatives 0
            g = series(t[~ramp], R0, 1)
            e[~ramp], de[~ramp], dde[~ramp] = g[:, 0, 0], g[:, 0, 1], g[:, 0, 2]
        if with_desired:
            e0, de0, dde0 = ref.desired(design.outputs, t)
            return e0 + e.T, de0 + de.T, dde0 + dde.T
        return e.T, de.T, dde.T

    return fn
