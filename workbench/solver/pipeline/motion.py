"""The exact periodic motion as the fictitious output's drive, inverted mode by mode (Eqs. 6-10)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..inverse.frequency import exact_motions
from ..inverse.inversion import Inversion, causal_inversion
from ..inverse.partition import OutputMap
from ..inverse.redefinition import Redefinition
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
    plant=None,
):
    """The causal inversion (Eqs. 9, 6, 10) of a redefinition driven by the exact periodic
    motion, by superposition: the ramped exact motion z_d(t) (``motion_drive`` with D = I),
    whose forces B_A^-1 Q_A^T (M z_d'' + C z_d' + K z_d) (Eq. 10) are analytic, plus the
    deviation integrated from rest through Eq. 9 with the fictitious map, driven by what z_d
    leaves of eta_des (eta_des - S z_d: the harmonics beyond the drive's and the ramp) and by
    what z_d leaves of the unactuated rows of Eq. 3 while it ramps in.  The same chain as
    integrating the whole drive, but the time integration carries only the deviation, so an
    ill-conditioned Eq. 9 (a stiff, non-normal companion form) costs its relative accuracy
    on that small part alone.  ``plant`` (``pipeline.plant.Plant``), when given: the outputs'
    gains and phasors and the reference's shape on its grid, read from it."""
    ab = system.rayleigh if red.modes is not None else None
    if ab is not None:
        return _modal_inversion(
            system, part, design, ref, actual, red, t, ramp_periods, *ab, plant=plant
        )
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


class PlannedLater(Inversion):
    """An ``Inversion`` whose planned motion (``z_planned``, ``q_A``, ``q_U``) is evaluated
    when first read (``_planned_motion``, from the arrays kept in ``planned``): the forces and
    their verification need none of it, and most solves never read it."""

    def __init__(self, t, f, planned):
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "f", f)
        object.__setattr__(self, "_planned", planned)

    def __getattr__(self, name):
        planned = self.__dict__.get("_planned")
        if planned is None or name not in ("z_planned", "q_A", "q_U"):
            raise AttributeError(name)
        z, qA, qU = _planned_motion(**planned)
        for k, v in (("z_planned", z), ("q_A", qA), ("q_U", qU)):
            object.__setattr__(self, k, v)
        object.__delattr__(self, "_planned")
        return self.__dict__[name]


# rows of the modal inversion's series evaluated together (the basis kept in cache)
_CHUNK = 2048


def _modal_inversion(
    system, part, design, ref, actual, red, t, ramp_periods, alpha, beta, plant=None
):
    """Eqs. 9, 6, 10 for the ramped exact motion plus the deviation in the assigned kernel's
    own modes (Rayleigh damping), every map composed before it meets the samples.

    With z = z_d + delta, delta = N x + Pi e (N the kernel's eigenvectors, ``red.modes``; Pi
    a right inverse of S~; e = eta_des - S z_d what the fictitious output must follow), the
    unactuated rows of Eq. 3 read G (x'' + (alpha + beta W) x' + W x) = b with G = Q_U^T M N,
    W = diag(w) and b = -Q_U^T (M Pi e'' + C Pi e' + K Pi e) - r_U, r_U = Q_U^T (M z_d'' +
    C z_d' + K z_d) while z_d ramps in: one scalar second-order equation per mode, each
    discretized exactly (first-order hold) and run as its own recurrence (``modal_kernel``).
    The companion form of Eq. 9 mixes modes a million times apart in speed (its eigenvectors'
    condition reaches 1e9 on long trays); the modes do not.  Exact in time whatever
    ``simulation.integrator`` (which the verification keeps).

    Everything but the recurrences is linear in the series' columns w_q(t) cos(k w_F t),
    w_q(t) sin(k w_F t) (``motion_drive``), in h, h', h'' of eta_des = g h and in the modes'
    states, so the modal inputs, the forces (Eq. 10, actuated rows) and the planned motion are
    each one product of those columns with a composed map: [u | f] = basis @ R, then
    f += [x, x'] @ R_x; the planned motion z likewise when first read (``PlannedLater``)."""
    from ..inverse.modal_kernel import modal_forces

    t = np.asarray(t, float)
    h = float(t[1] - t[0])
    n, na = system.n, part.n_a
    QA, QU = part.Q[:, :na], part.Q[:, na:]
    mats = (system.K, system.C, system.M)  # by derivative order r = 0, 1, 2
    S = actual.S
    St = red.S_tilde
    Pi = St.T @ np.linalg.inv(St @ St.T)
    N, W = red.modes, red.modal_w
    GMi = np.linalg.inv(QU.T @ system.M @ N)
    tol = 1e-12 * np.abs(W).max()
    real = np.array([j for j, w in enumerate(W) if abs(w.imag) <= tol], dtype=int)
    cplx = np.array([j for j, w in enumerate(W) if w.imag > tol], dtype=int)
    nr, nc = len(real), len(cplx)
    # the modal inputs u: Re of the real modes' G^-1 b, then Re and Im of a pair's member with
    # Im w > 0 (the other member is its conjugate)
    pair_rows = np.stack([GMi[cplx].real, GMi[cplx].imag], axis=1).reshape(2 * nc, GMi.shape[1])
    Mphi = np.vstack([GMi[real].real, pair_rows])  # [nu x N_U], a pair's Re and Im adjacent
    nu = nr + 2 * nc
    # the modes' states X = [x | x'], x = [x_s of the real modes | Re x_s, Im x_s of each
    # pair]; Re(Q x) = Re Q Re x - Im Q Im x for a pair (Q = 2 N_j: the member plus its
    # conjugate)
    Nfull = np.hstack([N[:, real], 2.0 * N[:, cplx]])
    Zx, Dx, DDx = (np.zeros((n, 2 * nu)) for _ in range(3))  # z, z', z'' of delta from X
    Nu = np.zeros((n, nu))  # z'' of delta from u (x'' = u - (alpha + beta w) x' - w x)
    Qr, wr = Nfull[:, :nr].real, W[real]
    Zx[:, :nr], Dx[:, nu : nu + nr], Nu[:, :nr] = Qr, Qr, Qr
    DDx[:, :nr], DDx[:, nu : nu + nr] = -(wr.real * Qr), -((alpha + beta * wr).real * Qr)
    for i, j in enumerate(cplx, start=nr):
        Q, w = Nfull[:, i], W[j]
        cdamp = alpha + beta * w
        o = nr + 2 * (i - nr)
        Zx[:, o], Zx[:, o + 1] = Q.real, -Q.imag
        Dx[:, nu + o], Dx[:, nu + o + 1] = Q.real, -Q.imag
        Nu[:, o], Nu[:, o + 1] = Q.real, -Q.imag
        Qw, Qc = Q * w, Q * cdamp
        DDx[:, o], DDx[:, o + 1] = -Qw.real, Qw.imag
        DDx[:, nu + o], DDx[:, nu + o + 1] = -Qc.real, Qc.imag
    # Eq. 10, actuated rows: B_A^-1 Q_A^T [K | C | M] in one solve
    F = np.split(np.linalg.solve(part.B_A, np.hstack([QA.T @ X for X in mats])), 3, axis=1)
    I_PS = np.eye(n) - Pi @ S
    A = [QU.T @ X @ Pi for X in mats]
    PU = [QU.T @ X for X in mats]
    g = ref.gains(design.outputs) if plant is None else plant.gains
    Pg = Pi @ g

    AS = [X @ S for X in A]
    FN = F[2] @ Nu
    FI = [X @ I_PS for X in F]
    # the columns of h^(r), the same with the ramp's r_U or without
    Mh = []
    for r in range(3):
        Uh = -(Mphi @ (A[r] @ g))
        Mh.append(np.concatenate([Uh, F[r] @ Pg + FN @ Uh, Pg if r == 0 else np.zeros(n)]))
    Mh = np.array(Mh)  # [3 x ncol]

    def maps(on: bool):
        """[u | f | z] from z_d^(r) (r = 0, 1, 2; ``on``: with the ramp's r_U) and from
        h^(r), each [(nu + N_A + N) x N] and [(nu + N_A + N)]."""
        Mz = []
        for r in range(3):
            Uz = Mphi @ (AS[r] - PU[r]) if on else Mphi @ AS[r]
            Mz.append(np.vstack([Uz, FI[r] + FN @ Uz, I_PS if r == 0 else np.zeros((n, n))]))
        return Mz, Mh

    # [f | z] from X: Eq. 10 on delta's motion, and delta's N x
    s, derivs, fact = _drive_phasors(
        system,
        design,
        ref,
        actual,
        ENVELOPE_TERMS,
        red.drive_harmonics,
        None if plant is None else plant.E,
    )
    P = [Z / fact[j] for j, Z in enumerate(derivs)]
    J = len(P)
    nh = len(s)
    Ts = ramp_seconds(design, ref, ramp_periods)

    def right(Mz, Mh, weights):
        """The right factor [3 + 2 nh Q x ncol] of the columns h, h', h'' and w_q cos, w_q sin
        (q < Q): z_d^(r) = sum_j sum_a C(r, a) w^(j+a) g_j^(r-a), g_j^(r) = Re(E s^r P_j)
        (E = e^{s t}), so the factor of w_q is sum over j + a = q of C(r, a) s^(r-a) P_j."""
        blocks = [Mh]
        # each P_j's map (the terms j < Q alone), then scaled by C(r, a) s^(r-a)
        PM = [[Pj @ Mz[r].T for r in range(3)] for Pj in P[:weights]]
        spow = [s**e for e in range(3)]
        for q in range(weights):
            Cq = np.zeros((nh, Mz[0].shape[0]), complex)
            for j in range(min(J, q + 1)):
                a = q - j
                for r in range(a, 3):
                    Cq += (math.comb(r, a) * spow[r - a])[:, None] * PM[j][r]
            blocks += [Cq.real, -Cq.imag]
        return np.vstack(blocks)

    nramp = int(np.searchsorted(t, Ts, side="left"))  # t < Ts: the ramp
    nres = int(np.searchsorted(t, Ts * (1 + 1e-12), side="left"))  # the ramp's r_U acts
    on_grid = plant is not None and len(t) == len(plant.t) and np.array_equal(t, plant.t)
    # h, h', h'' [len(t) x 3], each one's samples contiguous (what the kernels read)
    hh = np.stack(plant.samples.h if on_grid else ref.shape(t)).T
    ncol = nu + na  # [u | f]; the planned motion's columns are evaluated when first read
    segments, pieces, R_on = [], [], None
    for i0, i1, on, nq in [
        (0, nramp, True, J + 2),
        (nramp, nres, True, 1),
        (nres, len(t), False, 1),
    ]:
        if i1 <= i0:
            continue
        if on and R_on is not None:  # after the ramp, with its r_U: the ramp's first block
            R = R_on[: 3 + 2 * nh]
        else:
            R = right(*maps(on), nq)
            R_on = R if on else None
        wts = _envelope_weights(t[i0:i1], nq, Ts) if nq > 1 else None
        pieces.append((i0, i1, wts, np.ascontiguousarray(R[:, :ncol])))
        # z_d itself has the terms j < J alone: the planned motion reads those columns only
        nz = min(nq, J)
        segments.append((i0, i1, wts, nz, R[: 3 + 2 * nh * nz, ncol:]))
    Phi, G0, G1 = _mode_discretizations(W[real].real, W[cplx], alpha, beta, h)
    # f from X = [x | x']: Eq. 10 on delta
    Rx = np.ascontiguousarray((F[0] @ Zx + F[1] @ Dx + F[2] @ DDx).T)
    chain = (t, ref.omega, nh, hh, pieces, Phi, G0, G1, Rx)
    f = np.empty((len(t), na))
    # the series, the modes' recurrences and the forces in one call of the kernels' module
    modal_forces(*chain, f, _CHUNK)
    planned = {
        "segments": segments,
        "chain": chain,
        "nu": nu,
        "Rz": np.ascontiguousarray(Zx[:, :nu].T),  # delta's N x
        "Q": part.Q,
        "na": na,
    }
    return PlannedLater(t=t, f=f, planned=planned)


def _planned_motion(segments, chain, nu, Rz, Q, na):
    """z = z_d (I - Pi S) + Pi g h + N x on the grid (``_modal_inversion``'s columns of the
    planned motion, chunk by chunk, x from the modes' recurrences run again), and q = Q^T z
    split into q_A, q_U."""
    from ..inverse.modal_kernel import harmonic_basis, modal_forces

    t, omega, nh, hh = chain[:4]
    x = np.empty((len(t), nu))
    modal_forces(*chain, np.empty((len(t), chain[-1].shape[1])), _CHUNK, x_out=x)
    theta = omega * t
    cos1, sin1 = np.cos(theta), np.sin(theta)
    n = Q.shape[0]
    z = np.empty((len(cos1), n))
    q = np.empty((len(cos1), n))
    for i0, i1, wts, nz, R in segments:
        wts = np.ones((i1 - i0, 1)) if wts is None else np.ascontiguousarray(wts[:, :nz])
        Rc = np.ascontiguousarray(R)
        buf = np.empty((min(_CHUNK, i1 - i0), Rc.shape[0]))
        for c0 in range(i0, i1, _CHUNK):
            c1 = min(c0 + _CHUNK, i1)
            basis = buf[: c1 - c0]
            harmonic_basis(cos1[c0:c1], sin1[c0:c1], wts[c0 - i0 : c1 - i0], nh, hh[c0:c1], basis)
            np.matmul(basis, Rc, out=z[c0:c1])
            z[c0:c1] += x[c0:c1] @ Rz
            np.matmul(z[c0:c1], Q, out=q[c0:c1])
    return z, q[:, :na], q[:, na:]


def _mode_discretizations(w_real, w_pairs, alpha: float, beta: float, h: float):
    """Each mode x'' + (alpha + beta w) x' + w x = u exactly discretized (first-order hold):
    Phi, G0, G1 of the real modes ([S x 2 x 2], [S x 2], [S x 2]) and of the pairs realified
    ([P x 4 x 4], [P x 4 x 2] each; state [Re x, Re x', Im x, Im x'], input [Re u, Im u])."""
    from ..inverse.discretization import exact_discretization_stacks

    wr = np.asarray(w_real, float).reshape(-1)
    wp = np.asarray(w_pairs, complex).reshape(-1)
    S, P = len(wr), len(wp)
    # every mode's companion matrix [[0, 1], [-w, -(alpha + beta w)]], the pairs realified
    A = np.zeros((S + P, 4, 4))
    A[:S, 0, 1] = 1.0
    A[:S, 1, 0], A[:S, 1, 1] = -wr, -(alpha + beta * wr)
    for o in (0, 2):
        A[S:, o, o + 1] = 1.0
    A[S:, 1, 0], A[S:, 1, 1] = -wp.real, -(alpha + beta * wp.real)
    A[S:, 3, 2], A[S:, 3, 3] = -wp.real, -(alpha + beta * wp.real)
    A[S:, 1, 2], A[S:, 1, 3] = wp.imag, beta * wp.imag  # -Im of the companion's second row
    A[S:, 3, 0], A[S:, 3, 1] = -wp.imag, -beta * wp.imag
    Bp = np.zeros((P, 4, 2))
    Bp[:, 1, 0], Bp[:, 3, 1] = 1.0, 1.0
    # the real modes and the pairs in one call of the module that owns the discretization
    (Pr, G0r, G1r), (Pp, G0p, G1p) = exact_discretization_stacks(
        [(A[:S, :2, :2], np.tile([[0.0], [1.0]], (S, 1, 1))), (A[S:], Bp)], h, "foh"
    )
    return (Pr, Pp), (G0r[:, :, 0], G0p), (G1r[:, :, 0], G1p)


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


def _drive_phasors(system, design, ref, actual, terms, harmonics, E_all=None):
    """s_k = j k w_F (k = 0..K) and d^j z*/ds^j (s_k) [K+1 x N], j = 0..``terms``, with the
    factorials j! (``motion_drive``'s series); ``E_all``: the outputs' phasors of orders
    0.. (``Reference.phasors``), when already computed."""
    K = harmonics or min(harmonics_for_tolerance(ref, design.yardsticks.tolerance), 400)
    orders = np.arange(K + 1)  # consecutive: the series' exponentials by recurrence
    if E_all is not None and K < len(E_all):
        E = E_all[orders]
    else:
        E = ref.phasors(design.outputs, orders)
    dw_ = min(1.0, 5e-3 * ref.omega)  # finite-difference step along the imaginary axis [rad/s]
    shifts = [1j * m * dw_ for m in (-2, -1, 0, 1, 2)]
    # the five shifted sets of harmonics in one call: the orders tiled, one shift a harmonic
    nk = len(orders)
    tiled = np.tile(orders, 5), np.tile(E, (5, 1))
    s, (z,) = exact_motions(system, actual.S, ref.omega, *tiled, [np.repeat(shifts, nk)])
    s, zs = s[:nk], z.reshape(5, nk, -1)
    # d^j/ds^j = (-i)^j d^j/domega^j, five-point stencils (those of the terms kept alone)
    derivs = [zs[2]]
    if terms >= 1:
        derivs.append(-1j * ((zs[0] - 8 * zs[1] + 8 * zs[3] - zs[4]) / (12 * dw_)))
    if terms >= 2:
        derivs.append(-((-zs[0] + 16 * zs[1] - 30 * zs[2] + 16 * zs[3] - zs[4]) / (12 * dw_**2)))
    if terms >= 3:
        derivs.append(1j * ((-zs[0] + 2 * zs[1] - 2 * zs[3] + zs[4]) / (2 * dw_**3)))
    return s, derivs, [1.0, 1.0, 2.0, 6.0]


# the quintic 10u^3 - 15u^4 + 6u^5 and its derivatives in u
_QUINTIC = [np.polynomial.Polynomial([0, 0, 0, 10, -15, 6]).deriv(m) for m in range(6)]


def _envelope_weights(t, nq, Ts):
    """[w, w', .., w^(nq-1)] on the ramp's samples (0 <= t < Ts, ascending), [len(t) x nq]:
    the powers of u = t / Ts times the quintic's derivatives' coefficients (``_envelope``'s
    values, its derivatives zero at t = 0)."""
    u = np.clip(t / Ts, 0.0, 1.0)
    coef = np.zeros((6, nq))
    for m in range(nq):
        c = _QUINTIC[m].coef
        coef[: len(c), m] = c / Ts**m
    powers = np.empty((6, len(u)))  # u^p by successive products, as np.vander forms them
    powers[0] = 1.0
    powers[1] = u
    for p in range(2, 6):
        np.multiply(powers[p - 1], u, out=powers[p])
    out = (coef.T @ powers).T  # each weight's samples contiguous (what the kernels read)
    out[: np.searchsorted(t, 0.0, side="right"), 1:] = 0.0  # t ascending: t <= 0 leads
    return out


def _envelope(t, m, Ts):
    """d^m w / dt^m of the soft start's envelope (w = 1 after the ramp, 0 before)."""
    u = np.clip(t / Ts, 0.0, 1.0)
    if m == 0:
        return _QUINTIC[0](u)
    return np.where((t > 0) & (t < Ts), _QUINTIC[m](u) / Ts**m, 0.0)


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
    s, derivs, fact = _drive_phasors(system, design, ref, actual, terms, harmonics)
    D = np.asarray(S_tilde) - actual.S if D is None else np.asarray(D, float)
    P = [(Z @ D.T) / fact[j] for j, Z in enumerate(derivs)]  # [K+1 x N_A] each
    Ts = ramp_seconds(design, ref, ramp_periods)

    def envelope(t, m):
        return _envelope(t, m, Ts)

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
