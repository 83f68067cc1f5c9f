"""Compiled loops of the modal inversion (``pipeline.motion``, Eqs. 6-10 mode by mode).

* ``harmonic_basis``: the columns w_q(t) cos(k w_F t), w_q(t) sin(k w_F t), k = 0..K, of the
  exact periodic motion's series (``motion.motion_drive``), e^{j k w_F t} by the recurrence
  e^{j k w_F t} = e^{j (k-1) w_F t} e^{j w_F t} (one cosine and sine a sample);
* ``mode_steps``, ``pair_steps``: the per-mode recurrences x_{k+1} = Phi_s x_k + G0_s u_k +
  G1_s u_{k+1} of the assigned kernel's modes (Eq. 9 in modal form, each mode exactly
  discretized with its input held linearly), 2 states a real mode, 4 a complex pair
  realified, continued from a given state;
* ``modal_forces``: the inversion's chain block by block, every intermediate in cache: the
  series (Eq. 10's drive and the modes' inputs) of a block of samples from t_b as one table
  of cos, sin k w_F (t - t_b) (``chunk_basis``, the same for every block) times the block's
  factor rotated by w_F t_b (``rotated_factors``), several blocks' and weights' factors
  side by side in one product; then a group's weights, modes and forces (``modal_chain``:
  the weighted sum, ``mode_steps`` and ``pair_steps`` carried across the groups, f =
  f_series + [x | x'] @ R_x);
* ``modal_response``: Eq. 1 of a plant with classical damping in its own modes
  (``simulation.ModalPlant``): the modal inputs, ``mode_steps`` and z = V q chunk by chunk.

Compiled with numba for one signature each (``cache=True``: the machine code is kept beside
this file and loaded by later processes; ``scripts/setup.sh`` compiles it once); the solver
imports this module at its first modal inversion, not before.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# one signature a kernel (any layout of its arrays, or C-contiguous where the caller's arrays
# always are), so that a process loads one cached compilation and never compiles another
_A1, _A2, _A3 = numba.float64[:], numba.float64[:, :], numba.float64[:, :, :]
_C1, _C2 = numba.float64[::1], numba.float64[:, ::1]


def jit(*args):
    return numba.njit(numba.void(*args), cache=True, nogil=True)


@jit(_A1, _A1, _A2, numba.int64, _A2, _A2)
def harmonic_basis(c1, s1, weights, nh, extra, out):
    """The columns of ``extra`` [n x e], then out[i, e + q 2 nh + k] = w_q cos(k theta_i),
    out[i, e + q 2 nh + nh + k] = w_q sin(k theta_i), for c1, s1 = cos, sin theta [n],
    weights [n x Q] and nh = K + 1 harmonics: out [n x e + 2 Q nh]."""
    n, nq = weights.shape
    ne = extra.shape[1]
    cr = np.empty(nh)
    ci = np.empty(nh)
    for i in range(n):
        for e in range(ne):
            out[i, e] = extra[i, e]
        a, b = 1.0, 0.0
        for k in range(nh):
            cr[k] = a
            ci[k] = b
            a, b = a * c1[i] - b * s1[i], a * s1[i] + b * c1[i]
        for q in range(nq):
            w = weights[i, q]
            o = ne + q * 2 * nh
            for k in range(nh):
                out[i, o + k] = w * cr[k]
                out[i, o + nh + k] = w * ci[k]


@jit(numba.float64, numba.float64, _C1, _C1, numba.int64, _A2, _A2, _C2)
def chunk_basis(cb, sb, ct, st, nh, weights, extra, out):
    """``harmonic_basis`` transposed, one column a sample: out [e + 2 Q nh x n] holds the
    columns of ``extra`` [n x e] as rows, then w_q cos(k theta_i), w_q sin(k theta_i)
    (k < nh, q < Q; weights [n x Q], Q = 0: one block unweighted) with theta_i = theta_0 +
    i w_F h: cos theta_i, sin theta_i from cb, sb = cos, sin theta_0 and ct, st =
    cos, sin(i w_F h) by the angle sum, the powers by e^{j k theta} = e^{j (k-1) theta}
    e^{j theta}."""
    n = out.shape[1]
    ne = extra.shape[1]
    nq = weights.shape[1]
    for e in range(ne):
        for i in range(n):
            out[e, i] = extra[i, e]
    for i in range(n):
        out[ne, i] = 1.0
        out[ne + nh, i] = 0.0
    if nh > 1:
        c1 = out[ne + 1]
        s1 = out[ne + nh + 1]
        for i in range(n):
            c1[i] = cb * ct[i] - sb * st[i]
            s1[i] = sb * ct[i] + cb * st[i]
        for k in range(2, nh):
            cp, sp = out[ne + k - 1], out[ne + nh + k - 1]
            ck, sk = out[ne + k], out[ne + nh + k]
            for i in range(n):
                ck[i] = cp[i] * c1[i] - sp[i] * s1[i]
                sk[i] = cp[i] * s1[i] + sp[i] * c1[i]
    # the weighted blocks from the first, which is weighted last
    for q in range(nq - 1, -1, -1):
        for r in range(2 * nh):
            src = out[ne + r]
            dst = out[ne + q * 2 * nh + r]
            for i in range(n):
                dst[i] = weights[i, q] * src[i]


@jit(_A3, _A2, _A2, _C1, _C1, _C1, _A2, _A2, _A2)
def mode_steps(Phi, G0, G1, x, dx, up, u, xo, dxo):
    """Real modes' recurrences over the rows of ``u`` [n x S], continuing from the state x, dx
    [S] with the previous input ``up`` [S] (all three updated to the last row): xo[k], dxo[k]
    the states at row k, x_{k} = Phi_s x_{k-1} + G0_s u_{k-1} + G1_s u_k.  The inputs' part
    G0_s u_{k-1} + G1_s u_k first, every row at once (it waits on no state, and lands in xo,
    dxo); then the recurrence four modes at a time, their states and coefficients in
    registers (each mode's chain is sequential in k alone, so four of them overlap)."""
    n, S = u.shape
    if n == 0:
        return
    for s in range(S):
        g0, g1, h0, h1 = G0[s, 0], G0[s, 1], G1[s, 0], G1[s, 1]
        xo[0, s] = g0 * up[s] + h0 * u[0, s]
        dxo[0, s] = g1 * up[s] + h1 * u[0, s]
        for k in range(1, n):
            xo[k, s] = g0 * u[k - 1, s] + h0 * u[k, s]
        for k in range(1, n):
            dxo[k, s] = g1 * u[k - 1, s] + h1 * u[k, s]
        up[s] = u[n - 1, s]
    for g in range(0, S, 4):
        # a last group of fewer modes repeats its last one (the same values written twice)
        s0, s1, s2, s3 = g, min(g + 1, S - 1), min(g + 2, S - 1), min(g + 3, S - 1)
        x0, x1, x2, x3 = x[s0], x[s1], x[s2], x[s3]
        d0, d1, d2, d3 = dx[s0], dx[s1], dx[s2], dx[s3]
        a0, a1, a2, a3 = Phi[s0, 0, 0], Phi[s1, 0, 0], Phi[s2, 0, 0], Phi[s3, 0, 0]
        b0, b1, b2, b3 = Phi[s0, 0, 1], Phi[s1, 0, 1], Phi[s2, 0, 1], Phi[s3, 0, 1]
        c0, c1, c2, c3 = Phi[s0, 1, 0], Phi[s1, 1, 0], Phi[s2, 1, 0], Phi[s3, 1, 0]
        e0, e1, e2, e3 = Phi[s0, 1, 1], Phi[s1, 1, 1], Phi[s2, 1, 1], Phi[s3, 1, 1]
        for k in range(n):
            y0 = a0 * x0 + b0 * d0 + xo[k, s0]
            z0 = c0 * x0 + e0 * d0 + dxo[k, s0]
            y1 = a1 * x1 + b1 * d1 + xo[k, s1]
            z1 = c1 * x1 + e1 * d1 + dxo[k, s1]
            y2 = a2 * x2 + b2 * d2 + xo[k, s2]
            z2 = c2 * x2 + e2 * d2 + dxo[k, s2]
            y3 = a3 * x3 + b3 * d3 + xo[k, s3]
            z3 = c3 * x3 + e3 * d3 + dxo[k, s3]
            x0, x1, x2, x3, d0, d1, d2, d3 = y0, y1, y2, y3, z0, z1, z2, z3
            xo[k, s0], xo[k, s1], xo[k, s2], xo[k, s3] = y0, y1, y2, y3
            dxo[k, s0], dxo[k, s1], dxo[k, s2], dxo[k, s3] = z0, z1, z2, z3
        x[s0], x[s1], x[s2], x[s3] = x0, x1, x2, x3
        dx[s0], dx[s1], dx[s2], dx[s3] = d0, d1, d2, d3


@jit(_A3, _A3, _A3, _C1, _C1, _A2, _A2, _A2)
def pair_steps(Phi, G0, G1, x, up, u, xo, dxo):
    """Complex pairs' realified recurrences (state [Re x, Re x', Im x, Im x'], inputs
    [Re u, Im u]) over the rows of ``u``
    [n x 2 S], continuing from the states x [4 S] (pair s: [Re x, Re x', Im x, Im x'] at
    4 s..4 s + 3) with the previous inputs ``up`` [2 S] (both updated to the last row)."""
    n = u.shape[0]
    y = np.empty(4)
    for k in range(n):
        for s in range(Phi.shape[0]):
            u0, u1 = up[2 * s], up[2 * s + 1]
            v0, v1 = u[k, 2 * s], u[k, 2 * s + 1]
            for a in range(4):
                acc = 0.0
                for b in range(4):
                    acc += Phi[s, a, b] * x[4 * s + b]
                acc += G0[s, a, 0] * u0 + G0[s, a, 1] * u1 + G1[s, a, 0] * v0 + G1[s, a, 1] * v1
                y[a] = acc
            for a in range(4):
                x[4 * s + a] = y[a]
            up[2 * s], up[2 * s + 1] = v0, v1
            xo[k, 2 * s], xo[k, 2 * s + 1] = y[0], y[2]
            dxo[k, 2 * s], dxo[k, 2 * s + 1] = y[1], y[3]


@jit(_A1, numba.float64, numba.int64, numba.int64, numba.int64, numba.int64, _A2, numba.int64,
     _C2)  # fmt: skip
def rotated_factors(t, omega, i0, L, nh, ne, R, nq, out):
    """The right factors of the blocks of L samples from t[i0 + b L] on, for the table of
    cos k phi_i, sin k phi_i (phi_i = i w_F h; ``modal_forces``): with theta_b = w_F t[i0 +
    b L], C_k cos k(theta_b + phi) + S_k sin k(theta_b + phi) = cos k phi (C_k cos k theta_b +
    S_k sin k theta_b) + sin k phi (S_k cos k theta_b - C_k sin k theta_b).  R [ne + 2 nh Q x
    m] (``extra``'s rows, then per weight q the cosines' and the sines'), out [B Q m x 2 nh -
    1]: row (b Q + q) m + c the rotated factor of block b, weight q, column c, the cosines'
    k = 0..K then the sines' k = 1..K (sin 0 = 0), transposed: out @ table gives each
    column's samples contiguous."""
    m = R.shape[1]
    nb = out.shape[0] // (nq * m)
    for b in range(nb):
        th = omega * t[i0 + b * L]
        cb, sb = math.cos(th), math.sin(th)
        a, s = 1.0, 0.0  # cos, sin k theta_b by e^{j k theta} = e^{j (k-1) theta} e^{j theta}
        for k in range(nh):
            for q in range(nq):
                rc = ne + q * 2 * nh + k
                o = (b * nq + q) * m
                for c in range(m):
                    C, S = R[rc, c], R[rc + nh, c]
                    out[o + c, k] = C * a + S * s
                    if k > 0:
                        out[o + c, nh + k - 1] = S * a - C * s
            a, s = a * cb - s * sb, a * sb + s * cb


@jit(_C2, numba.int64, numba.int64, _C2, numba.int64, _C2, numba.int64, _A2, _A3, _A2, _A2,
     _A3, _A3, _A3, _A2, _C1, numba.int64, _C2, _A2, _A2)  # fmt: skip
def modal_chain(Yw, L, nq, wT, w0, exT, e0, Re, Phi, G0, G1, Pp, G0p, G1p, Rx, state, first,
                work, f, xo):  # fmt: skip
    """One group of blocks of ``modal_forces``, rows r = g L + i (block g, i < L): the
    series y = extra @ Re + sum_q w_q Yw_(g, q) (Yw [G Q m x L]: block g, weight q, column c
    at row (g Q + q) m + c; the weights' samples wT[q, w0 + r] (``wT`` without rows:
    unweighted), the extra columns' exT[e, e0 + r]), u its first nu columns; the real modes
    (``mode_steps``: Phi, G0, G1) and the pairs (``pair_steps``: Pp, G0p, G1p) driven by u,
    continued from ``state`` = [x | x' | u_prev of the real modes | the pairs' states | their
    u_prev] (``first``: x_0 = 0 from rest, u_0 the first step's start); f = y's last columns
    + [x | x'] @ Rx [n x N_A]; ``xo`` [n x nu], when it has rows, receives x.  ``work``
    [m + 2 nu + N_A x >= n]: each column's samples contiguous."""
    n, na = f.shape
    nr, npairs = Phi.shape[0], Pp.shape[0]
    nu = nr + 2 * npairs
    m = nu + na
    ne = exT.shape[0]
    y = work[:m]  # y[c, r]
    X = work[m : m + 2 * nu]  # X[j, r]: x, then x'
    F = work[m + 2 * nu : m + 2 * nu + na]
    ng = (n + L - 1) // L
    for c in range(m):
        yc = y[c]
        # the extra columns' part, then each block's harmonics: one pass for h, h', h''
        if ne == 3:
            a0, a1, a2 = Re[0, c], Re[1, c], Re[2, c]
            x0, x1, x2 = exT[0, e0 : e0 + n], exT[1, e0 : e0 + n], exT[2, e0 : e0 + n]
            for r in range(n):
                yc[r] = x0[r] * a0 + x1[r] * a1 + x2[r] * a2
        else:
            for r in range(n):
                yc[r] = 0.0
            for e in range(ne):
                w = Re[e, c]
                xe = exT[e, e0 : e0 + n]
                for r in range(n):
                    yc[r] += xe[r] * w
        for g in range(ng):
            r0 = g * L
            cnt = min(L, n - r0)
            yg = yc[r0 : r0 + cnt]
            if wT.shape[0] > 0:
                for q in range(nq):
                    src = Yw[(g * nq + q) * m + c]
                    wq = wT[q, w0 + r0 : w0 + r0 + cnt]
                    for i in range(cnt):
                        yg[i] += wq[i] * src[i]
            else:
                src = Yw[g * m + c]
                for i in range(cnt):
                    yg[i] += src[i]
    k0 = 0
    xr, dxr, upr = state[:nr], state[nr : 2 * nr], state[2 * nr : 3 * nr]
    xp, upp = state[3 * nr : 3 * nr + 4 * npairs], state[3 * nr + 4 * npairs :]
    if first:  # x_0 = 0 from rest, u_0 the first step's start
        for s in range(nr):
            upr[s] = y[s, 0]
        for p in range(2 * npairs):
            upp[p] = y[nr + p, 0]
        for j in range(2 * nu):
            X[j, 0] = 0.0
        k0 = 1
    mode_steps(Phi, G0, G1, xr, dxr, upr, y[:nr, k0:n].T, X[:nr, k0:n].T,
               X[nu : nu + nr, k0:n].T)  # fmt: skip
    pair_steps(Pp, G0p, G1p, xp, upp, y[nr:nu, k0:n].T, X[nr:nu, k0:n].T,
               X[nu + nr : 2 * nu, k0:n].T)  # fmt: skip
    for a in range(na):
        Fa, ya = F[a], y[nu + a]
        for r in range(n):
            Fa[r] = 0.0
        for j in range(2 * nu):
            w = Rx[j, a]
            Xj = X[j]
            for r in range(n):
                Fa[r] += Xj[r] * w
        for r in range(n):
            f[r, a] = Fa[r] + ya[r]
    if xo.shape[0] > 0:
        for r in range(n):
            for j in range(nu):
                xo[r, j] = X[j, r]


# the table's length: a group's series and states stay in the core's cache
_BLOCK = 256


def modal_forces(t, omega, nh, extra, pieces, Phi, G0, G1, Rx, f, chunk, x_out=None,
                 block=_BLOCK) -> None:  # fmt: skip
    """The modal inversion's forces, block by block (``pipeline.motion._modal_inversion``).

    For each piece (i0, i1, weights, R) of the uniform grid ``t``: Y = [u | f_series] =
    basis @ R (R [e + 2 nh Q x nu + N_A]), basis = [``extra`` | w_q cos k w_F t |
    w_q sin k w_F t] (k < nh, q < Q; weights [i1 - i0 x Q], None: one block unweighted);
    then the modes driven by u from rest (Phi, G0, G1 of the real modes and of the pairs,
    ``motion._mode_discretizations``; u's first columns the real modes', then each pair's
    Re and Im) give X = [x | x'], and f = f_series + X @ Rx, written into ``f``
    [K+1 x N_A]; ``x_out`` [K+1 x nu], when given, receives x.

    The harmonics (Eq. 10's drive and the modes' inputs in Eq. 9) of a block of ``block``
    samples from t_b are one table of cos k w_F (t - t_b), sin k w_F (t - t_b), the same for
    every block, times the block's factor rotated by w_F t_b (``rotated_factors``): about
    ``chunk`` rows at a time, every block's and every weight's factors side by side in one
    product, then the weights, the modes and the forces row by row (``modal_chain``)."""
    nr, npairs = Phi[0].shape[0], Phi[1].shape[0]
    nu = nr + 2 * npairs
    na = f.shape[1]
    m = nu + na
    ne = extra.shape[1]
    L = max(1, min(block, chunk, len(t)))
    kk = 2 * nh - 1  # the table's rows: cos k phi for k = 0..K, sin k phi for k = 1..K
    step = omega * (t[1] - t[0]) * np.arange(L) if len(t) > 1 else np.zeros(L)
    table = np.empty((2 * nh, L))
    none = np.empty((L, 0))
    chunk_basis(1.0, 0.0, np.cos(step), np.sin(step), nh, none, none, table)
    table[nh:kk] = table[nh + 1 :]  # sin 0 phi = 0 dropped
    table = table[:kk]
    # blocks a group (G, of Q weights each): about ``chunk`` rows, or as many columns
    nq = [1 if w is None else w.shape[1] for _, _, w, _ in pieces]
    G = [max(1, max(chunk, L) // (L * q)) for q in nq]
    cols = max(g * q for g, q in zip(G, nq, strict=True)) * m
    flat = np.empty(cols * (kk + L))
    # rows a few cache lines longer than a group: its columns' streams never 4 KiB apart
    work = np.empty((m + 2 * nu + na, max(g * L for g in G) + 8))
    state = np.zeros(3 * nr + 6 * npairs)
    exT = np.ascontiguousarray(extra.T)  # each extra column's samples contiguous
    unweighted, no_x = np.empty((0, 1)), np.empty((0, nu))
    first = 1
    for (i0, i1, weights, R), q, g in zip(pieces, nq, G, strict=True):
        wT = unweighted if weights is None else np.ascontiguousarray(weights.T)
        Re = R[:ne]
        for c0 in range(i0, i1, g * L):
            c1 = min(c0 + g * L, i1)
            nb = -(-(c1 - c0) // L)
            rows = min(L, c1 - c0)
            rot = flat[: nb * q * m * kk].reshape(nb * q * m, kk)
            rotated_factors(t, omega, c0, L, nh, ne, R, q, rot)
            Yw = flat[cols * kk : cols * kk + nb * q * m * rows].reshape(nb * q * m, rows)
            np.matmul(rot, table[:, :rows], out=Yw)
            xo = no_x if x_out is None else x_out[c0:c1]
            modal_chain(Yw, L, q, wT, c0 - i0, exT, c0, Re, Phi[0], G0[0], G1[0], Phi[1],
                        G0[1], G1[1], Rx, state, first, work, f[c0:c1], xo)  # fmt: skip
            first = 0


def modal_response(Phi, G0, G1, BmT, VT, f, z, zdot, chunk) -> None:
    """Eq. 1 in the plant's own modes from rest (``simulation.ModalPlant``), chunk by chunk,
    every intermediate in cache: the modal inputs u = f @ ``BmT`` [m x S], each real mode's
    recurrence (``mode_steps``; Phi [S x 2 x 2], G0, G1 [S x 2]) carried across the chunks,
    then z = q @ ``VT`` and z' = q' @ ``VT`` ([S x N]) written into ``z`` and ``zdot``
    [K+1 x N]."""
    n, S = len(f), BmT.shape[1]
    rows = min(chunk, n)
    # one mode a row, each mode's samples contiguous; rows a few cache lines longer than a
    # chunk, so that the three streams are never 4 KiB apart
    work = np.empty((3 * S, rows + 8))
    UT, QT, DT = work[:S], work[S : 2 * S], work[2 * S :]
    B = np.ascontiguousarray(BmT.T)
    x, dx, up = np.zeros(S), np.zeros(S), np.zeros(S)
    for c0 in range(0, n, chunk):
        c1 = min(c0 + chunk, n)
        u, q, d = UT[:, : c1 - c0], QT[:, : c1 - c0], DT[:, : c1 - c0]
        np.matmul(B, f[c0:c1].T, out=u)
        k0 = 0
        if c0 == 0:  # from rest, u_0 the first step's start
            q[:, 0], d[:, 0], up[:] = 0.0, 0.0, u[:, 0]
            k0 = 1
        mode_steps(Phi, G0, G1, x, dx, up, u[:, k0:].T, q[:, k0:].T, d[:, k0:].T)
        np.matmul(q.T, VT, out=z[c0:c1])
        np.matmul(d.T, VT, out=zdot[c0:c1])
