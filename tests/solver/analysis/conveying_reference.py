"""The parts' motion as the workbench first computed it (vectorised Python with scipy's
``brentq``): the reference that the compiled ``conveying.part_motion`` is tested against."""

import math

import numpy as np
from scipy.optimize import brentq

from workbench.solver.analysis.conveying import BACKWARD, FLIGHT, FORWARD, STUCK, PartMotion


class _Piece:
    """Motion on the sub-interval [s0, h] of sample interval i under a linear acceleration
    ra -> rb, from velocity va and position xa (local time sigma in [0, L], L = h - s0)."""

    __slots__ = ("L", "va", "xa", "ra", "rb")

    def __init__(self, L, va, xa, ra, rb):
        self.L, self.va, self.xa, self.ra, self.rb = L, va, xa, ra, rb

    def acc(self, s):
        return self.ra + (self.rb - self.ra) * s / self.L

    def vel(self, s):
        return self.va + self.ra * s + (self.rb - self.ra) * s * s / (2 * self.L)

    def pos(self, s):
        return (
            self.xa + self.va * s + self.ra * s * s / 2 + (self.rb - self.ra) * s**3 / (6 * self.L)
        )


def _linear_root(ca: float, cb: float, L: float) -> float:
    """Where a linear function going from ca >= 0 to cb < 0 over [0, L] crosses zero."""
    if ca <= 0:
        return 0.0
    return min(L, L * ca / (ca - cb))


def _root(fn, dfn, L: float, tol: float) -> float | None:
    """First zero of fn on (0, L] where fn leaves its starting sign (fn(L) has the other sign
    or is 0): from a positive start directly; from a zero start via the interior extremum
    (dfn's zero) at which fn has moved off zero.  None: no resolvable crossing."""
    f0, fL = fn(0.0), fn(L)
    if fL == 0.0:
        return L
    lo = 0.0
    if f0 == 0.0 or np.sign(f0) == np.sign(fL):
        # leaves zero and comes back within the interval: bracket from the extremum
        da, db = dfn(0.0), dfn(L)
        if da == db or np.sign(da) == np.sign(db):
            return None
        se = L * da / (da - db)
        if not 0.0 < se < L or np.sign(fn(se)) == np.sign(fL) or fn(se) == 0.0:
            return None
        lo = se
    return brentq(fn, lo, L, xtol=tol, rtol=4 * np.finfo(float).eps)


def reference_part_motion(
    t,
    P,
    Q,
    *,
    mu_s: float,
    mu_k: float,
    restitution: float = 0.0,
    event_tolerance: float = 1e-8,
    velocity_tolerance: float = 1e-6,
    impact_friction: bool = True,
    chunk: int = 256,
) -> PartMotion:
    """Integrate one part from rest relative to the tray, phase by phase (module docstring).

    Parameters
    ----------
    t : array_like, shape (T,)
        Increasing sample times [s], T >= 2.
    P, Q : array_like, shape (T,)
        Normal load and tangential demand per unit mass [m/s^2] (:func:`surface_loads`),
        linear between the samples.
    mu_s, mu_k : float
        Static and kinetic Coulomb coefficients (mu_s >= mu_k).
    restitution : float, optional
        e: a landing's normal relative velocity becomes -e times itself.
    event_tolerance : float, optional
        Root-finding tolerance [s] of the events located between samples.
    velocity_tolerance : float, optional
        Rebounds and slip velocities below this [m/s] end.
    impact_friction : bool, optional
        Apply the landing's Coulomb impulse to the tangential velocity too.
    chunk : int, optional
        Samples integrated per vectorised block (grows while no event occurs).

    Returns
    -------
    PartMotion
        u, u', w at the samples and the phase segments.  The part starts at rest on the
        surface.

    Raises
    ------
    ValueError
        ``t``, ``P``, ``Q`` not 1-D of one length >= 2, or ``t`` not increasing.
    """
    t = np.asarray(t, float)
    P = np.asarray(P, float)
    Q = np.asarray(Q, float)
    n = t.size
    if n < 2 or P.shape != (n,) or Q.shape != (n,):
        raise ValueError(
            "part_motion: t, P and Q must be 1-D arrays of the same length (at least 2)"
        )
    h = np.diff(t)
    if not np.all(h > 0):
        raise ValueError("part_motion: t must increase")
    u = np.zeros(n)
    v = np.zeros(n)
    w = np.zeros(n)
    seg_t: list[float] = []
    seg_p: list[int] = []

    def decide_contact(Pc, Qc, vc):
        """Phase of a part in contact with relative velocity vc (0: from the friction cone)."""
        if Pc < 0:
            return FLIGHT
        if vc > 0:
            return FORWARD
        if vc < 0:
            return BACKWARD
        if abs(Qc) <= mu_s * Pc:
            return STUCK
        return BACKWARD if Qc > 0 else FORWARD

    # the state: interval k, offset s in it, phase, u, u', w, w'
    k, s = 0, 0.0
    uc = vc = wc = vwc = 0.0
    phase = decide_contact(P[0], Q[0], 0.0)
    seg_t.append(t[0])
    seg_p.append(phase)
    size = chunk
    stalls = 0
    while k < n - 1:
        e = min(n - 1, k + size)
        idx = np.arange(k + 1, e + 1)  # samples ahead
        # start-of-interval values at the samples k..e-1 (interval k from offset s)
        frac = s / h[k]
        P0 = P[k] + (P[k + 1] - P[k]) * frac
        Q0 = Q[k] + (Q[k + 1] - Q[k]) * frac
        Ls = h[k:e].copy()
        Ls[0] -= s
        if phase == STUCK:
            ok = (P[idx] >= 0) & (np.abs(Q[idx]) <= mu_s * P[idx])
            bad = np.flatnonzero(~ok)
            if bad.size == 0:
                u[idx], v[idx], w[idx] = uc, 0.0, 0.0
                k, s = e, 0.0
                size = min(2 * size, 4096)
                continue
            j = int(bad[0])  # event in interval k + j
            i = k + j
            u[k + 1 : i + 1], v[k + 1 : i + 1], w[k + 1 : i + 1] = uc, 0.0, 0.0
            s0 = s if j == 0 else 0.0
            L = h[i] - s0
            Pa = P0 if j == 0 else P[i]
            Qa = Q0 if j == 0 else Q[i]
            Pb, Qb = P[i + 1], Q[i + 1]
            cands = []
            if Pb < 0:
                cands.append((_linear_root(Pa, Pb, L), FLIGHT))
            if mu_s * Pb - Qb < 0:
                cands.append((_linear_root(mu_s * Pa - Qa, mu_s * Pb - Qb, L), BACKWARD))
            if mu_s * Pb + Qb < 0:
                cands.append((_linear_root(mu_s * Pa + Qa, mu_s * Pb + Qb, L), FORWARD))
            sig, new = min(cands, key=lambda c: (c[0], c[1] != FLIGHT))
            vc, wc, vwc = 0.0, 0.0, 0.0
        else:
            if phase == FLIGHT:
                Ru, Rw = -Q, -P
            else:
                sgn = 1.0 if phase == FORWARD else -1.0
                Ru, Rw = -sgn * mu_k * P - Q, None
                Ru0 = -sgn * mu_k * P0 - Q0
            Ru0 = -Q0 if phase == FLIGHT else Ru0
            # exact integration of the piecewise-linear acceleration over the samples ahead
            ra = np.concatenate(([Ru0], Ru[k + 1 : e]))
            rb = Ru[k + 1 : e + 1]
            dv = Ls * (ra + rb) / 2
            V = vc + np.cumsum(dv)
            Va = np.concatenate(([vc], V[:-1]))
            X = uc + np.cumsum(Va * Ls + Ls * Ls * (2 * ra + rb) / 6)
            if phase == FLIGHT:
                wa = np.concatenate(([-P0], Rw[k + 1 : e]))
                wb = Rw[k + 1 : e + 1]
                VW = vwc + np.cumsum(Ls * (wa + wb) / 2)
                VWa = np.concatenate(([vwc], VW[:-1]))
                W = wc + np.cumsum(VWa * Ls + Ls * Ls * (2 * wa + wb) / 6)
                Xa = np.concatenate(([uc], X[:-1]))
                Wa = np.concatenate(([wc], W[:-1]))
                bad = np.flatnonzero(W <= 0)
            else:
                Xa = np.concatenate(([uc], X[:-1]))
                bad = np.flatnonzero((sgn * V <= 0) | (P[idx] < 0))
            if bad.size == 0:
                u[idx], v[idx] = X, V
                w[idx] = W if phase == FLIGHT else 0.0
                uc, vc = X[-1], V[-1]
                if phase == FLIGHT:
                    wc, vwc = W[-1], VW[-1]
                k, s = e, 0.0
                size = min(2 * size, 4096)
                continue
            j = int(bad[0])
            i = k + j
            u[k + 1 : i + 1], v[k + 1 : i + 1] = X[:j], V[:j]
            w[k + 1 : i + 1] = W[:j] if phase == FLIGHT else 0.0
            L = Ls[j]
            piece = _Piece(L, Va[j], Xa[j], ra[j], rb[j])
            Pa = P0 if j == 0 else P[i]
            Qa = Q0 if j == 0 else Q[i]
            Pb, Qb = P[i + 1], Q[i + 1]
            if phase == FLIGHT:
                wp = _Piece(L, VWa[j], Wa[j], wa[j], wb[j])
                sig = _root(wp.pos, wp.vel, L, event_tolerance)
                if sig is None:
                    sig = L
                vw_hit = wp.vel(sig)
                uc, vc = piece.pos(sig), piece.vel(sig)
                Pc = Pa + (Pb - Pa) * sig / L
                Qc = Qa + (Qb - Qa) * sig / L
                rebound = -restitution * min(vw_hit, 0.0)
                if impact_friction:  # the landing's Coulomb impulse on the tangential velocity
                    dv = mu_k * (1.0 + restitution) * max(-vw_hit, 0.0)
                    vc = 0.0 if abs(vc) <= dv else vc - math.copysign(dv, vc)
                wc = 0.0
                if rebound > velocity_tolerance:
                    new, vwc = FLIGHT, rebound
                else:
                    vwc = 0.0
                    if abs(vc) <= velocity_tolerance:
                        vc = 0.0
                    new = decide_contact(Pc, Qc, vc)
            else:
                cands = []
                if Pb < 0:
                    cands.append((_linear_root(Pa, Pb, L), FLIGHT))
                if sgn * V[j] <= 0:
                    sv = _root(
                        lambda x: sgn * piece.vel(x),  # noqa: B023 (called here, in this iteration)
                        lambda x: sgn * piece.acc(x),  # noqa: B023
                        L,
                        event_tolerance,
                    )
                    cands.append((L if sv is None else sv, STUCK))
                sig, kind = min(cands, key=lambda c: (c[0], c[1] != FLIGHT))
                uc = piece.pos(sig)
                Pc = Pa + (Pb - Pa) * sig / L
                Qc = Qa + (Qb - Qa) * sig / L
                if kind == FLIGHT:
                    vc, wc, vwc, new = piece.vel(sig), 0.0, 0.0, FLIGHT
                else:
                    vc, wc, vwc = 0.0, 0.0, 0.0
                    new = decide_contact(Pc, Qc, 0.0)
        # the event: at offset s0 + sig of interval i
        s_new = (s if i == k else 0.0) + sig
        stalls = stalls + 1 if (i == k and sig <= 0.0) else 0
        if stalls > 4:  # no progress (a degenerate cone at the sample): step over the interval
            s_new = h[i]
            stalls = 0
        if s_new >= h[i] * (1 - 1e-12):
            k, s = i + 1, 0.0
            u[k], v[k], w[k] = uc, vc, wc
        else:
            k, s = i, s_new
        if new != phase or new == FLIGHT:
            seg_t.append(t[k] + s)
            seg_p.append(new)
        phase = new
        size = chunk
    return PartMotion(
        t=t, u=u, v=v, w=w, segment_start=np.array(seg_t), segment_phase=np.array(seg_p, dtype=int)
    )
