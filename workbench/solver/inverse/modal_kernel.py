"""Compiled loops of the modal inversion (``pipeline.motion``, Eqs. 6-10 mode by mode).

* ``harmonic_basis``: the columns w_q(t) cos(k w_F t), w_q(t) sin(k w_F t), k = 0..K, of the
  exact periodic motion's series (``motion.motion_drive``), e^{j k w_F t} by the recurrence
  e^{j k w_F t} = e^{j (k-1) w_F t} e^{j w_F t} (one cosine and sine a sample);
* ``mode_scan``, ``pair_scan``: the per-mode recurrences x_{k+1} = Phi_s x_k + G0_s u_k +
  G1_s u_{k+1} of the assigned kernel's modes (Eq. 9 in modal form, each mode exactly
  discretized with its input held linearly), 2 states a real mode, 4 a complex pair
  realified, all from rest;
* ``series_products`` and ``scan_modes``: the loops over the series' row chunks and over
  the two kinds of modes that call them, in one call each.

Compiled with numba for one signature each (``cache=True``: the machine code is kept beside
this file and loaded by later processes; ``scripts/setup.sh`` compiles it once); the solver
imports this module at its first modal inversion or verification, not before.
"""

from __future__ import annotations

import numba
import numpy as np

# one signature a kernel (any layout of its arrays: views and contiguous arrays alike), so
# that a process loads one cached compilation and never compiles another
_A1, _A2, _A3 = numba.float64[:], numba.float64[:, :], numba.float64[:, :, :]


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


@jit(_A3, _A2, _A2, _A2, _A2, _A2)
def mode_scan(Phi, G0, G1, u, xo, dxo):
    """Real modes' recurrences from rest: xo[k, s], dxo[k, s] = x_s(k), x_s'(k).

    Phi [S x 2 x 2], G0, G1 [S x 2] (the input held linearly), u [K+1 x S] the inputs,
    xo, dxo [K+1 x S], written.  Step by step over all modes (independent chains side by
    side, each sample's row written once)."""
    K1 = u.shape[0]
    S = Phi.shape[0]
    x0 = np.zeros(S)
    x1 = np.zeros(S)
    for s in range(S):
        xo[0, s] = 0.0
        dxo[0, s] = 0.0
    for k in range(K1 - 1):
        for s in range(S):
            uk, un = u[k, s], u[k + 1, s]
            y0 = Phi[s, 0, 0] * x0[s] + Phi[s, 0, 1] * x1[s] + (G0[s, 0] * uk + G1[s, 0] * un)
            y1 = Phi[s, 1, 0] * x0[s] + Phi[s, 1, 1] * x1[s] + (G0[s, 1] * uk + G1[s, 1] * un)
            x0[s] = y0
            x1[s] = y1
            xo[k + 1, s] = y0
            dxo[k + 1, s] = y1


@jit(_A3, _A3, _A3, _A2, _A2, _A2)
def pair_scan(Phi, G0, G1, u, xo, dxo):
    """Complex pairs' realified recurrences from rest (state [Re x, Re x', Im x, Im x'],
    inputs [Re u, Im u]): xo[k, 2 s], xo[k, 2 s + 1] = Re, Im x_s(k); dxo likewise x_s'.

    Phi [S x 4 x 4], G0, G1 [S x 4 x 2], u [K+1 x 2 S] (pair s: columns 2 s, 2 s + 1),
    xo, dxo [K+1 x 2 S], written."""
    K1 = u.shape[0]
    x = np.zeros(4)
    y = np.zeros(4)
    for s in range(Phi.shape[0]):
        x[:] = 0.0
        for c in range(2):
            xo[0, 2 * s + c] = 0.0
            dxo[0, 2 * s + c] = 0.0
        for k in range(K1 - 1):
            u0, u1 = u[k, 2 * s], u[k, 2 * s + 1]
            v0, v1 = u[k + 1, 2 * s], u[k + 1, 2 * s + 1]
            for a in range(4):
                acc = 0.0
                for b in range(4):
                    acc += Phi[s, a, b] * x[b]
                acc += G0[s, a, 0] * u0 + G0[s, a, 1] * u1 + G1[s, a, 0] * v0 + G1[s, a, 1] * v1
                y[a] = acc
            for a in range(4):
                x[a] = y[a]
            xo[k + 1, 2 * s], xo[k + 1, 2 * s + 1] = y[0], y[2]
            dxo[k + 1, 2 * s], dxo[k + 1, 2 * s + 1] = y[1], y[3]


def series_products(c1, s1, nh, extra, pieces, Y, buf, chunk: int) -> None:
    """Y[i0:i1] = basis @ R for each piece (i0, i1, weights, R), the basis (``harmonic_basis``
    of rows i0..i1, ``extra`` its first columns) built ``chunk`` rows at a time in ``buf``."""
    for i0, i1, weights, R in pieces:
        for c0 in range(i0, i1, chunk):
            c_1 = min(c0 + chunk, i1)
            basis = buf[: c_1 - c0, : R.shape[0]]
            harmonic_basis(
                c1[c0:c_1], s1[c0:c_1], weights[c0 - i0 : c_1 - i0], nh, extra[c0:c_1], basis
            )
            np.matmul(basis, R, out=Y[c0:c_1])


def scan_modes(Phi, G0, G1, u, X, nr: int, nu: int) -> None:
    """``mode_scan`` of the ``nr`` real modes and ``pair_scan`` of the pairs from rest, driven
    by u [K+1 x nu]: X [K+1 x 2 nu] = [x | x'] (each pair's Re and Im adjacent)."""
    mode_scan(Phi[0], G0[0], G1[0], u[:, :nr], X[:, :nr], X[:, nu : nu + nr])
    pair_scan(Phi[1], G0[1], G1[1], u[:, nr:nu], X[:, nr:nu], X[:, nu + nr :])
