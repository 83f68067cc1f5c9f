"""Compiled scan of the block-lifted simulation (``simulation.LiftedResponse``, Eq. 1 lifted).

* ``start_scan``: the block starts c_{b+1} = Phi^L c_b + v_b of a stack of plants, the
  two-level scan's first level, one plant after another (each plant's starts its own: the
  same sums whatever else is in the stack).

Compiled with numba for one signature (``cache=True``: kept beside this file; ``scripts/
setup.sh`` compiles it once); ``simulation`` imports it at the first lifted run.
"""

from __future__ import annotations

import numba
import numpy as np

_C2, _C3 = numba.float64[:, ::1], numba.float64[:, :, ::1]


@numba.njit(numba.void(_C3, _C3, _C2, _C3), cache=True, nogil=True)
def start_scan(PhiLT, v, x0, out):
    """out[s, 0] = x0[s], out[s, b + 1] = Phi_s^L out[s, b] + v[s, b] for PhiLT [S x n x n]
    = (Phi_s^L)^T, v [S x nb x n], x0 [S x n], out [S x nb + 1 x n]."""
    S, nb, n = v.shape
    c = np.empty(n)
    acc = np.empty(n)  # a local accumulator: no aliasing with the output, so the update vectorizes
    for s in range(S):
        P = PhiLT[s].copy()
        for i in range(n):
            c[i] = x0[s, i]
            out[s, 0, i] = c[i]
        for b in range(nb):
            for i in range(n):
                acc[i] = 0.0
            # column by column: the rows of Phi^T are contiguous
            for j in range(n):
                cj = c[j]
                for i in range(n):
                    acc[i] += P[j, i] * cj
            vb = v[s, b]
            o = out[s, b + 1]
            for i in range(n):
                y = acc[i] + vb[i]
                c[i] = y
                o[i] = y
