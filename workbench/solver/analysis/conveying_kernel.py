"""The parts' motion relative to the tray, compiled (``conveying.part_motion``'s engine).

The model and the numerics are ``conveying``'s (its module docstring): four contact phases
under Coulomb friction, P and Q linear between the samples, each phase's relative motion
integrated exactly over the sample intervals, the linear events (P = 0, |Q| = mu_s P) solved
exactly and u' = 0, w = 0 located by Brent's method to ``event_tolerance``.  The samples are
advanced in chunks exactly as the vectorised reference advances them (``chunk`` samples after
an event, doubling up to 4096 while none occurs), and every sum is grouped as the
reference's cumulative sums group it, so that the two agree to round-off.

Compiled with numba (``cache=True``: the machine code is kept beside this file and loaded by
later processes); importing this module compiles nothing, the first call does.
"""

from __future__ import annotations

import math

import numba
import numpy as np

STUCK, FORWARD, BACKWARD, FLIGHT = 0, 1, 2, 3
EPS = float(np.finfo(float).eps)
MAX_CHUNK = 4096

jit = numba.njit(cache=True, nogil=True)


@jit
def _sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


@jit
def _acc(L, va, xa, ra, rb, s):
    return ra + (rb - ra) * s / L


@jit
def _vel(L, va, xa, ra, rb, s):
    return va + ra * s + (rb - ra) * s * s / (2 * L)


@jit
def _pos(L, va, xa, ra, rb, s):
    return xa + va * s + ra * s * s / 2 + (rb - ra) * math.pow(s, 3.0) / (6 * L)


@jit
def _fn(kind, sgn, L, va, xa, ra, rb, s):
    """kind 0: the height w of a flight piece; kind 1: sgn * u' of a slip piece."""
    if kind == 0:
        return _pos(L, va, xa, ra, rb, s)
    return sgn * _vel(L, va, xa, ra, rb, s)


@jit
def _dfn(kind, sgn, L, va, xa, ra, rb, s):
    if kind == 0:
        return _vel(L, va, xa, ra, rb, s)
    return sgn * _acc(L, va, xa, ra, rb, s)


@jit
def _brent(kind, sgn, L, va, xa, ra, rb, a, b, xtol, rtol):
    """Brent's method (Brent 1973, ch. 4: inverse quadratic or secant step, else bisection)
    with scipy's ``brentq`` conventions: a zero of f on [a, b], |step| >= (xtol + rtol |x|) / 2."""
    x_prev, x_cur = a, b
    f_prev = _fn(kind, sgn, L, va, xa, ra, rb, x_prev)
    f_cur = _fn(kind, sgn, L, va, xa, ra, rb, x_cur)
    if f_prev * f_cur > 0:
        raise ValueError("f(a) and f(b) must have different signs")
    if f_prev == 0:
        return x_prev
    if f_cur == 0:
        return x_cur
    x_blk = 0.0
    f_blk = 0.0
    s_prev = 0.0
    s_cur = 0.0
    for _ in range(100):
        if f_prev != 0 and f_cur != 0 and (math.copysign(1.0, f_prev) != math.copysign(1.0, f_cur)):
            x_blk, f_blk = x_prev, f_prev
            s_prev = x_cur - x_prev
            s_cur = s_prev
        if abs(f_blk) < abs(f_cur):  # the best estimate kept in x_cur
            x_prev, x_cur, x_blk = x_cur, x_blk, x_cur
            f_prev, f_cur, f_blk = f_cur, f_blk, f_cur
        delta = (xtol + rtol * abs(x_cur)) / 2
        s_bis = (x_blk - x_cur) / 2
        if f_cur == 0 or abs(s_bis) < delta:
            return x_cur
        if abs(s_prev) > delta and abs(f_cur) < abs(f_prev):
            if x_prev == x_blk:  # secant
                s_try = -f_cur * (x_cur - x_prev) / (f_cur - f_prev)
            else:  # inverse quadratic
                d_prev = (f_prev - f_cur) / (x_prev - x_cur)
                d_blk = (f_blk - f_cur) / (x_blk - x_cur)
                s_try = (
                    -f_cur * (f_blk * d_blk - f_prev * d_prev) / (d_blk * d_prev * (f_blk - f_prev))
                )
            if 2 * abs(s_try) < min(abs(s_prev), 3 * abs(s_bis) - delta):
                s_prev, s_cur = s_cur, s_try
            else:
                s_prev, s_cur = s_bis, s_bis
        else:
            s_prev, s_cur = s_bis, s_bis
        x_prev, f_prev = x_cur, f_cur
        if abs(s_cur) > delta:
            x_cur += s_cur
        else:
            x_cur += delta if s_bis > 0 else -delta
        f_cur = _fn(kind, sgn, L, va, xa, ra, rb, x_cur)
    raise RuntimeError("brentq: failed to converge after 100 iterations")


@jit
def _root(kind, sgn, L, va, xa, ra, rb, tol):
    """First zero on (0, L] where f leaves its starting sign (``conveying._root``); NaN: no
    resolvable crossing."""
    f0 = _fn(kind, sgn, L, va, xa, ra, rb, 0.0)
    fL = _fn(kind, sgn, L, va, xa, ra, rb, L)
    if fL == 0.0:
        return L
    lo = 0.0
    if f0 == 0.0 or _sign(f0) == _sign(fL):
        da = _dfn(kind, sgn, L, va, xa, ra, rb, 0.0)
        db = _dfn(kind, sgn, L, va, xa, ra, rb, L)
        if da == db or _sign(da) == _sign(db):
            return np.nan
        se = L * da / (da - db)
        if not 0.0 < se < L:
            return np.nan
        fe = _fn(kind, sgn, L, va, xa, ra, rb, se)
        if _sign(fe) == _sign(fL) or fe == 0.0:
            return np.nan
        lo = se
    return _brent(kind, sgn, L, va, xa, ra, rb, lo, L, tol, 4 * EPS)


@jit
def _linear_root(ca, cb, L):
    if ca <= 0:
        return 0.0
    return min(L, L * ca / (ca - cb))


@jit
def _decide(Pc, Qc, vc, mu_s):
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


@jit
def _earliest(c_sig, c_new, n):
    """The candidate event first in time, a flight first among equal times, else the first
    listed."""
    best = 0
    for c in range(1, n):
        a_flight = c_new[best] != FLIGHT
        b_flight = c_new[c] != FLIGHT
        if c_sig[c] < c_sig[best] or (c_sig[c] == c_sig[best] and b_flight < a_flight):
            best = c
    return c_sig[best], c_new[best]


@jit
def part_motion_kernel(
    t, P, Q, mu_s, mu_k, restitution, event_tolerance, velocity_tolerance, impact_friction, chunk
):
    """u, u', w at the samples and the phase segments (start times, phases) of one part from
    rest (``conveying.part_motion``)."""
    n = t.size
    h = np.empty(n - 1)
    for i in range(n - 1):
        h[i] = t[i + 1] - t[i]
    u = np.zeros(n)
    v = np.zeros(n)
    w = np.zeros(n)
    seg_t = np.empty(64)
    seg_p = np.empty(64, np.int64)
    nseg = 0
    c_sig = np.empty(3)
    c_new = np.empty(3, np.int64)
    # running sums of one chunk (as the reference's cumulative sums)
    k = 0
    s = 0.0
    uc = 0.0
    vc = 0.0
    wc = 0.0
    vwc = 0.0
    phase = _decide(P[0], Q[0], 0.0, mu_s)
    seg_t[0] = t[0]
    seg_p[0] = phase
    nseg = 1
    size = chunk
    stalls = 0
    while k < n - 1:
        e = min(n - 1, k + size)
        frac = s / h[k]
        P0 = P[k] + (P[k + 1] - P[k]) * frac
        Q0 = Q[k] + (Q[k + 1] - Q[k]) * frac
        i = -1  # the interval of the event, -1: none in the chunk
        sig = 0.0
        new = phase
        if phase == STUCK:
            j = -1
            for q in range(e - k):
                p1 = P[k + 1 + q]
                if not ((p1 >= 0) and (abs(Q[k + 1 + q]) <= mu_s * p1)):
                    j = q
                    break
            last = e if j < 0 else k + j
            for q in range(k + 1, last + 1):
                u[q] = uc
                v[q] = 0.0
                w[q] = 0.0
            if j < 0:
                k = e
                s = 0.0
                size = min(2 * size, MAX_CHUNK)
                continue
            i = k + j
            s0 = s if j == 0 else 0.0
            L = h[i] - s0
            Pa = P0 if j == 0 else P[i]
            Qa = Q0 if j == 0 else Q[i]
            Pb = P[i + 1]
            Qb = Q[i + 1]
            nc = 0
            if Pb < 0:
                c_sig[nc] = _linear_root(Pa, Pb, L)
                c_new[nc] = FLIGHT
                nc += 1
            if mu_s * Pb - Qb < 0:
                c_sig[nc] = _linear_root(mu_s * Pa - Qa, mu_s * Pb - Qb, L)
                c_new[nc] = BACKWARD
                nc += 1
            if mu_s * Pb + Qb < 0:
                c_sig[nc] = _linear_root(mu_s * Pa + Qa, mu_s * Pb + Qb, L)
                c_new[nc] = FORWARD
                nc += 1
            sig, new = _earliest(c_sig, c_new, nc)
            vc = 0.0
            wc = 0.0
            vwc = 0.0
        else:
            flight = phase == FLIGHT
            sgn = 1.0 if phase == FORWARD else -1.0
            cf = -sgn * mu_k
            if flight:
                Ru0 = -Q0
            else:
                Ru0 = -sgn * mu_k * P0 - Q0
            Sv = 0.0  # cumulative sums of the chunk
            Sx = 0.0
            Svw = 0.0
            Sw = 0.0
            Vprev = vc
            Xprev = uc
            VWprev = vwc
            Wprev = wc
            j = -1
            for q in range(e - k):
                Lq = h[k + q] - (s if q == 0 else 0.0)
                idx = k + 1 + q
                if q == 0:
                    ra = Ru0
                else:
                    ra = -Q[k + q] if flight else cf * P[k + q] - Q[k + q]
                rb = -Q[idx] if flight else cf * P[idx] - Q[idx]
                Sv += Lq * (ra + rb) / 2
                Vq = vc + Sv
                Sx += Vprev * Lq + Lq * Lq * (2 * ra + rb) / 6
                Xq = uc + Sx
                if flight:
                    wa = -P0 if q == 0 else -P[k + q]
                    wb = -P[idx]
                    Svw += Lq * (wa + wb) / 2
                    VWq = vwc + Svw
                    Sw += VWprev * Lq + Lq * Lq * (2 * wa + wb) / 6
                    Wq = wc + Sw
                    if Wq <= 0:
                        j = q
                else:
                    wa = 0.0
                    wb = 0.0
                    VWq = 0.0
                    Wq = 0.0
                    if sgn * Vq <= 0 or P[idx] < 0:
                        j = q
                if j >= 0:
                    # the event's interval: its start state and its linear accelerations
                    L = Lq
                    va_, xa_, ra_, rb_ = Vprev, Xprev, ra, rb
                    wva, wxa, wra, wrb = VWprev, Wprev, wa, wb
                    Vj = Vq
                    break
                u[idx] = Xq
                v[idx] = Vq
                w[idx] = Wq if flight else 0.0
                Vprev = Vq
                Xprev = Xq
                VWprev = VWq
                Wprev = Wq
            if j < 0:
                uc = Xprev
                vc = Vprev
                if flight:
                    wc = Wprev
                    vwc = VWprev
                k = e
                s = 0.0
                size = min(2 * size, MAX_CHUNK)
                continue
            i = k + j
            Pa = P0 if j == 0 else P[i]
            Qa = Q0 if j == 0 else Q[i]
            Pb = P[i + 1]
            Qb = Q[i + 1]
            if flight:
                sig = _root(0, 1.0, L, wva, wxa, wra, wrb, event_tolerance)
                if math.isnan(sig):
                    sig = L
                vw_hit = _vel(L, wva, wxa, wra, wrb, sig)
                uc = _pos(L, va_, xa_, ra_, rb_, sig)
                vc = _vel(L, va_, xa_, ra_, rb_, sig)
                Pc = Pa + (Pb - Pa) * sig / L
                Qc = Qa + (Qb - Qa) * sig / L
                rebound = -restitution * min(vw_hit, 0.0)
                if impact_friction:  # the landing's Coulomb impulse on the tangential velocity
                    dv = mu_k * (1.0 + restitution) * max(-vw_hit, 0.0)
                    vc = 0.0 if abs(vc) <= dv else vc - math.copysign(dv, vc)
                wc = 0.0
                if rebound > velocity_tolerance:
                    new = FLIGHT
                    vwc = rebound
                else:
                    vwc = 0.0
                    if abs(vc) <= velocity_tolerance:
                        vc = 0.0
                    new = _decide(Pc, Qc, vc, mu_s)
            else:
                nc = 0
                if Pb < 0:
                    c_sig[nc] = _linear_root(Pa, Pb, L)
                    c_new[nc] = FLIGHT
                    nc += 1
                if sgn * Vj <= 0:
                    sv = _root(1, sgn, L, va_, xa_, ra_, rb_, event_tolerance)
                    c_sig[nc] = L if math.isnan(sv) else sv
                    c_new[nc] = STUCK
                    nc += 1
                sig, kind = _earliest(c_sig, c_new, nc)
                uc = _pos(L, va_, xa_, ra_, rb_, sig)
                Pc = Pa + (Pb - Pa) * sig / L
                Qc = Qa + (Qb - Qa) * sig / L
                if kind == FLIGHT:
                    vc = _vel(L, va_, xa_, ra_, rb_, sig)
                    wc = 0.0
                    vwc = 0.0
                    new = FLIGHT
                else:
                    vc = 0.0
                    wc = 0.0
                    vwc = 0.0
                    new = _decide(Pc, Qc, 0.0, mu_s)
        # the event: at offset s0 + sig of interval i
        s_new = (s if i == k else 0.0) + sig
        stalls = stalls + 1 if (i == k and sig <= 0.0) else 0
        if stalls > 4:  # no progress (a degenerate cone at the sample): step over the interval
            s_new = h[i]
            stalls = 0
        if s_new >= h[i] * (1 - 1e-12):
            k = i + 1
            s = 0.0
            u[k] = uc
            v[k] = vc
            w[k] = wc
        else:
            k = i
            s = s_new
        if new != phase or new == FLIGHT:
            if nseg == seg_t.size:
                seg_t = np.concatenate((seg_t, np.empty(seg_t.size)))
                seg_p = np.concatenate((seg_p, np.empty(seg_p.size, np.int64)))
            seg_t[nseg] = t[k] + s
            seg_p[nseg] = new
            nseg += 1
        phase = new
        size = chunk
    return u, v, w, seg_t[:nseg].copy(), seg_p[:nseg].copy()
