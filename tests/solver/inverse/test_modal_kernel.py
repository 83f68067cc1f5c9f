"""The modal inversion's compiled loops (solver/inverse/modal_kernel.py) against numpy."""

import numpy as np

from workbench.solver.inverse.modal_kernel import (
    harmonic_basis,
    modal_forces,
    mode_scan,
    pair_scan,
)


def test_the_harmonic_basis_is_the_weighted_cosines_and_sines():
    rng = np.random.default_rng(3)
    theta = np.linspace(0.0, 40.0, 501)
    w = rng.normal(size=(501, 3))
    extra = rng.normal(size=(501, 2))
    nh = 7
    out = np.full((501, 2 + 2 * 3 * nh), np.nan)
    harmonic_basis(np.cos(theta), np.sin(theta), w, nh, extra, out)
    k = np.arange(nh)
    want = [extra]
    for q in range(3):
        want += [
            w[:, q : q + 1] * np.cos(np.outer(theta, k)),
            w[:, q : q + 1] * np.sin(np.outer(theta, k)),
        ]
    np.testing.assert_allclose(out, np.hstack(want), rtol=0, atol=1e-12)


def _loop(Phi, G0, G1, u):
    x = np.zeros(Phi.shape[0])
    out = [x]
    for k in range(len(u) - 1):
        x = Phi @ x + G0 @ u[k] + G1 @ u[k + 1]
        out.append(x)
    return np.array(out)


def test_the_mode_scans_are_the_step_by_step_recurrences():
    """Each mode (real: 2 states, one input; a pair: 4 states, two inputs) as the plain loop,
    its states in the columns the caller gave (views of a wider array)."""
    rng = np.random.default_rng(4)
    K1, S, P = 400, 3, 2
    Phi = 0.3 * rng.normal(size=(S, 2, 2))
    G0, G1 = rng.normal(size=(S, 2)), rng.normal(size=(S, 2))
    u = rng.normal(size=(K1, S))
    X = np.full((K1, 3 * S), np.nan)
    mode_scan(Phi, G0, G1, u, X[:, :S], X[:, 2 * S :])
    for s in range(S):
        want = _loop(Phi[s], G0[s][:, None], G1[s][:, None], u[:, s : s + 1])
        np.testing.assert_allclose(X[:, s], want[:, 0], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(X[:, 2 * S + s], want[:, 1], rtol=1e-13, atol=1e-13)
    Phi4 = 0.25 * rng.normal(size=(P, 4, 4))
    H0, H1 = rng.normal(size=(P, 4, 2)), rng.normal(size=(P, 4, 2))
    v = rng.normal(size=(K1, 2 * P))
    xo, dxo = np.empty((K1, 2 * P)), np.empty((K1, 2 * P))
    pair_scan(Phi4, H0, H1, v, xo, dxo)
    for s in range(P):
        want = _loop(Phi4[s], H0[s], H1[s], v[:, 2 * s : 2 * s + 2])
        got = np.stack([xo[:, 2 * s], dxo[:, 2 * s], xo[:, 2 * s + 1], dxo[:, 2 * s + 1]], axis=1)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)


def test_the_modal_forces_are_the_series_the_modes_and_their_map_in_turn():
    """``modal_forces`` chunk by chunk (chunks of 8 across three pieces, the modes carried
    over) against the whole arrays in turn: Y = basis @ R (the weighted basis, or unweighted),
    each mode's recurrence from rest driven by Y's first columns (the plain loop), and
    f = Y's last columns + [x | x'] @ R_x; x as asked for."""
    rng = np.random.default_rng(3)
    n, nh, nr, npairs, na = 37, 4, 2, 1, 2
    nu = nr + 2 * npairs
    m = nu + na
    t = 0.013 + 1e-3 * np.arange(n)  # a uniform grid, as the kernel's angle sums assume
    omega = 220.0
    extra = rng.standard_normal((n, 3))
    k = np.arange(nh)
    cos, sin = np.cos(omega * np.outer(t, k)), np.sin(omega * np.outer(t, k))
    pieces, Y = [], np.zeros((n, m))
    for i0, i1, nq in ((0, 11, 3), (11, 20, 1), (20, 37, 1)):
        R = rng.standard_normal((3 + 2 * nh * nq, m))
        if nq == 1:
            pieces.append((i0, i1, None, R))
            Y[i0:i1] = np.hstack([extra, cos, sin])[i0:i1] @ R
            continue
        w = rng.standard_normal((i1 - i0, nq))
        pieces.append((i0, i1, w, R))
        cols = [extra[i0:i1]]
        for q in range(nq):
            cols += [w[:, q : q + 1] * cos[i0:i1], w[:, q : q + 1] * sin[i0:i1]]
        Y[i0:i1] = np.hstack(cols) @ R
    Phi = 0.5 * rng.standard_normal((nr, 2, 2)), 0.3 * rng.standard_normal((npairs, 4, 4))
    G0 = rng.standard_normal((nr, 2)), rng.standard_normal((npairs, 4, 2))
    G1 = rng.standard_normal((nr, 2)), rng.standard_normal((npairs, 4, 2))
    Rx = rng.standard_normal((2 * nu, na))
    X = np.empty((n, 2 * nu))
    for s in range(nr):
        want = _loop(Phi[0][s], G0[0][s][:, None], G1[0][s][:, None], Y[:, s : s + 1])
        X[:, s], X[:, nu + s] = want[:, 0], want[:, 1]
    for s in range(npairs):
        c = nr + 2 * s
        want = _loop(Phi[1][s], G0[1][s], G1[1][s], Y[:, c : c + 2])
        X[:, c], X[:, c + 1], X[:, nu + c], X[:, nu + c + 1] = want.T[[0, 2, 1, 3]]
    f, x = np.full((n, na), np.nan), np.full((n, nu), np.nan)
    modal_forces(t, omega, nh, extra, pieces, Phi, G0, G1, Rx, f, 8, x_out=x)
    want_f = Y[:, nu:] + X @ Rx
    np.testing.assert_allclose(f, want_f, rtol=0, atol=1e-11 * np.abs(want_f).max())
    np.testing.assert_allclose(x, X[:, :nu], rtol=0, atol=1e-11 * np.abs(X[:, :nu]).max())
    f2 = np.empty((n, na))
    modal_forces(t, omega, nh, extra, pieces, Phi, G0, G1, Rx, f2, 1000)  # one chunk a piece
    np.testing.assert_allclose(f2, f, rtol=0, atol=1e-12 * np.abs(f).max())
