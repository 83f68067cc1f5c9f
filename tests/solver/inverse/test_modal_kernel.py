"""The modal inversion's compiled loops (solver/inverse/modal_kernel.py) against numpy, and each
mode's recurrence against scipy's lsim."""

import numpy as np
import pytest

from workbench.solver.inverse.modal_kernel import (
    harmonic_basis,
    modal_forces,
    mode_steps,
    pair_steps,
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


def modes_from_rest(Phi, G0, G1, u, split=None):
    """x, x' [K+1 x S] of the real modes (``Phi`` [S x 2 x 2]) or, for 4-state ``Phi``, of
    the realified pairs (columns 2 s, 2 s + 1: Re, Im) from rest, driven by u [K+1 x m S]:
    ``mode_steps`` or ``pair_steps`` over rows 1..K, in two calls split at ``split`` (the
    state and the previous input carried from the first to the second)."""
    K1 = u.shape[0]
    xo, dxo = np.zeros((K1, u.shape[1])), np.zeros((K1, u.shape[1]))
    up = u[0].copy()  # the kernels update it in place
    pair = Phi.shape[1] == 4
    x = np.zeros(4 * Phi.shape[0] if pair else Phi.shape[0])
    dx = np.zeros(0 if pair else Phi.shape[0])
    for a, b in ((1, split or K1), (split or K1, K1)):
        if b > a:
            args = (x, up) if pair else (x, dx, up)
            (pair_steps if pair else mode_steps)(Phi, G0, G1, *args, u[a:b], xo[a:b], dxo[a:b])
    return xo, dxo


def _random_modes_run(rng, Y, nr, npairs, na):
    """Random real modes and pairs, Rx, and their states X = [x | x'] driven by Y's first
    columns from rest, each mode by the plain loop."""
    n, nu = len(Y), nr + 2 * npairs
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
    return Phi, G0, G1, Rx, X


def test_the_mode_steps_are_the_step_by_step_recurrences():
    """Each mode (real: 2 states, one input; a pair: 4 states, two inputs) as the plain loop,
    run in two pieces whose second continues the first's state."""
    rng = np.random.default_rng(4)
    K1, S, P = 400, 3, 2
    Phi = 0.3 * rng.normal(size=(S, 2, 2))
    G0, G1 = rng.normal(size=(S, 2)), rng.normal(size=(S, 2))
    u = rng.normal(size=(K1, S))
    x, dx = modes_from_rest(Phi, G0, G1, u, split=137)
    for s in range(S):
        want = _loop(Phi[s], G0[s][:, None], G1[s][:, None], u[:, s : s + 1])
        np.testing.assert_allclose(x[:, s], want[:, 0], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(dx[:, s], want[:, 1], rtol=1e-13, atol=1e-13)
    Phi4 = 0.25 * rng.normal(size=(P, 4, 4))
    H0, H1 = rng.normal(size=(P, 4, 2)), rng.normal(size=(P, 4, 2))
    v = rng.normal(size=(K1, 2 * P))
    xo, dxo = modes_from_rest(Phi4, H0, H1, v, split=250)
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
    Phi, G0, G1, Rx, X = _random_modes_run(rng, Y, nr, npairs, na)
    f, x = np.full((n, na), np.nan), np.full((n, nu), np.nan)
    modal_forces(t, omega, nh, extra, pieces, Phi, G0, G1, Rx, f, 8, x_out=x)
    want_f = Y[:, nu:] + X @ Rx
    np.testing.assert_allclose(f, want_f, rtol=0, atol=1e-11 * np.abs(want_f).max())
    np.testing.assert_allclose(x, X[:, :nu], rtol=0, atol=1e-11 * np.abs(X[:, :nu]).max())
    f2 = np.empty((n, na))
    modal_forces(t, omega, nh, extra, pieces, Phi, G0, G1, Rx, f2, 1000)  # one chunk a piece
    np.testing.assert_allclose(f2, f, rtol=0, atol=1e-12 * np.abs(f).max())


def _mode_states(w, u, alpha, beta, h):
    """x, x' of the modes x'' + (alpha + beta w) x' + w x = u from rest as the inversion runs
    them (``motion._mode_discretizations``, the kernels' recurrences): ``w`` [S] real, or
    complex with the state realified; ``u`` [S x len(t) x m] (m = 1 real, 2 the real and
    imaginary parts).  Returns x, x' [S x len(t)], or for complex w [2 x S x len(t)] each."""
    from workbench.solver.pipeline.motion import _mode_discretizations

    S, K1, m = u.shape
    if m == 1:
        Phi, G0, G1 = _mode_discretizations(np.asarray(w, float), [], alpha, beta, h)
        x, dx = modes_from_rest(Phi[0], G0[0], G1[0], np.ascontiguousarray(u[:, :, 0].T))
        return x.T, dx.T
    Phi, G0, G1 = _mode_discretizations([], np.asarray(w, complex), alpha, beta, h)
    U = np.ascontiguousarray(u.transpose(1, 0, 2).reshape(K1, 2 * S))
    x, dx = modes_from_rest(Phi[1], G0[1], G1[1], U)
    x, dx = x.reshape(K1, S, 2), dx.reshape(K1, S, 2)
    return x.transpose(2, 1, 0), dx.transpose(2, 1, 0)


def test_each_mode_is_integrated_like_a_continuous_second_order_system():
    """The modal deviation's per-mode recurrences against scipy's lsim of the same
    x'' + (alpha + beta w) x' + w x = u, for real and complex w (first-order hold)."""
    from scipy.signal import lsim

    alpha, beta, h = 2.0, 1e-4, 1e-4
    t = np.arange(3001) * h
    u = np.sin(2 * np.pi * 40 * t) + 0.3 * t / t[-1]
    w_real = np.array([3e3, 4e5])
    x, dx = _mode_states(w_real, np.stack([u, -2 * u])[:, :, None], alpha, beta, h)
    for s, (wj, g) in enumerate(zip(w_real, (1.0, -2.0), strict=True)):
        A = np.array([[0.0, 1.0], [-wj, -(alpha + beta * wj)]])
        _, _, ref = lsim((A, [[0.0], [1.0]], np.eye(2), [[0.0], [0.0]]), g * u, t)
        scale = np.abs(ref).max(axis=0)
        assert np.abs(x[s] - ref[:, 0]).max() <= 1e-9 * scale[0]
        assert np.abs(dx[s] - ref[:, 1]).max() <= 1e-9 * scale[1]
    # a complex w: x + j y with the real and imaginary parts of u as inputs, against lsim of
    # the realified 4-state system
    wc = np.array([2e4 + 5e3j])
    uc = np.stack([u, 0.5 * u[::-1]], axis=1)[None]
    X, dX = _mode_states(wc, uc, alpha, beta, h)
    Ac = np.array([[0.0, 1.0], [-wc[0], -(alpha + beta * wc[0])]])
    A4 = np.block([[Ac.real, -Ac.imag], [Ac.imag, Ac.real]])
    B4 = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    _, _, ref = lsim((A4, B4, np.eye(4), np.zeros((4, 2))), uc[0], t)
    got = np.stack([X[0, 0], dX[0, 0], X[1, 0], dX[1, 0]], axis=1)
    assert np.abs(got - ref).max() <= 1e-9 * np.abs(ref).max()


def test_the_rotated_factors_times_one_table_are_each_blocks_harmonics():
    """Each block's factor (``rotated_factors``) times the one table of cos k w_F (t - t_b),
    sin k w_F (t - t_b) (sin 0 dropped) against the block's weighted harmonics evaluated
    directly: cos k w_F t, sin k w_F t times R's rows of weight q."""
    from workbench.solver.inverse.modal_kernel import rotated_factors

    rng = np.random.default_rng(5)
    nh, ne, nq, m, L, nb = 6, 2, 3, 4, 9, 4
    h, omega = 1e-3, 230.0
    t = 0.021 + h * np.arange(50)
    i0 = 7
    R = rng.standard_normal((ne + 2 * nh * nq, m))
    out = np.full((nb * nq * m, 2 * nh - 1), np.nan)
    rotated_factors(t, omega, i0, L, nh, ne, R, nq, out)
    k = np.arange(nh)
    phi = omega * h * np.arange(L)
    table = np.vstack([np.cos(np.outer(k, phi)), np.sin(np.outer(k[1:], phi))])
    for b in range(nb):
        tb = t[i0 + b * L : i0 + (b + 1) * L]
        cos, sin = np.cos(omega * np.outer(tb, k)), np.sin(omega * np.outer(tb, k))
        for q in range(nq):
            Rq = R[ne + 2 * nh * q : ne + 2 * nh * (q + 1)]
            want = np.hstack([cos, sin]) @ Rq  # [L x m]
            got = (out[(b * nq + q) * m : (b * nq + q + 1) * m] @ table).T
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize(("chunk", "block"), [(40, 8), (24, 5), (1000, 7), (3, 3)])
def test_the_modal_forces_in_groups_of_blocks_are_the_whole_arrays_in_turn(chunk, block):
    """``modal_forces`` with several blocks a group (``chunk`` rows or as many columns of
    ``block`` rows each: the group's and the block's boundaries inside the pieces, a last
    block shorter), real modes in two groups of four and a partial one, two complex pairs,
    against the whole arrays in turn (the basis @ R, each mode's plain loop, the forces)."""
    rng = np.random.default_rng(11)
    n, nh, nr, npairs, na = 83, 5, 9, 2, 3
    nu = nr + 2 * npairs
    m = nu + na
    t = 0.004 + 2e-3 * np.arange(n)
    omega = 150.0
    extra = np.asfortranarray(rng.standard_normal((n, 3)))  # column-major, as the solver's
    k = np.arange(nh)
    cos, sin = np.cos(omega * np.outer(t, k)), np.sin(omega * np.outer(t, k))
    pieces, Y = [], np.zeros((n, m))
    for i0, i1, nq in ((0, 29, 3), (29, 30, 1), (30, 83, 1)):
        R = rng.standard_normal((3 + 2 * nh * nq, m))
        w = None if i0 == 30 else np.asfortranarray(rng.standard_normal((i1 - i0, nq)))
        pieces.append((i0, i1, w, R))
        ww = np.ones((i1 - i0, 1)) if w is None else w
        cols = [extra[i0:i1]]
        for q in range(nq):
            cols += [ww[:, q : q + 1] * cos[i0:i1], ww[:, q : q + 1] * sin[i0:i1]]
        Y[i0:i1] = np.hstack(cols) @ R
    Phi, G0, G1, Rx, X = _random_modes_run(rng, Y, nr, npairs, na)
    f, x = np.full((n, na), np.nan), np.full((n, nu), np.nan)
    modal_forces(t, omega, nh, extra, pieces, Phi, G0, G1, Rx, f, chunk, x_out=x, block=block)
    want_f = Y[:, nu:] + X @ Rx
    np.testing.assert_allclose(f, want_f, rtol=0, atol=1e-11 * np.abs(want_f).max())
    np.testing.assert_allclose(x, X[:, :nu], rtol=0, atol=1e-11 * np.abs(X[:, :nu]).max())
