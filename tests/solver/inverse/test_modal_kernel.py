"""The modal inversion's compiled loops (solver/inverse/modal_kernel.py) against numpy."""

import numpy as np

from workbench.solver.inverse.modal_kernel import (
    harmonic_basis,
    mode_scan,
    pair_scan,
    scan_modes,
    series_products,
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


def test_the_series_products_are_the_basis_times_each_pieces_map():
    rng = np.random.default_rng(3)
    n, nh = 37, 4
    theta = rng.uniform(0, 2 * np.pi, n)
    extra = rng.standard_normal((n, 3))
    pieces, want = [], np.zeros((n, 5))
    for i0, i1, nq in ((0, 11, 2), (11, 37, 1)):
        w = rng.standard_normal((i1 - i0, nq))
        R = rng.standard_normal((3 + 2 * nh * nq, 5))
        k = np.arange(nh)
        cols = [extra[i0:i1]]
        for q in range(nq):
            cols += [w[:, q : q + 1] * np.cos(np.outer(theta[i0:i1], k))]
            cols += [w[:, q : q + 1] * np.sin(np.outer(theta[i0:i1], k))]
        want[i0:i1] = np.hstack(cols) @ R
        pieces.append((i0, i1, w, R))
    Y = np.empty((n, 5))
    buf = np.empty((8, 3 + 2 * nh * 2))
    series_products(np.cos(theta), np.sin(theta), nh, extra, pieces, Y, buf, 8)  # chunks of 8
    np.testing.assert_allclose(Y, want, rtol=1e-11, atol=1e-11 * np.abs(want).max())


def test_the_modes_scanned_are_each_modes_recurrence_from_rest():
    rng = np.random.default_rng(4)
    K1, nr, npairs = 30, 2, 1
    nu = nr + 2 * npairs
    Phi = 0.5 * rng.standard_normal((nr, 2, 2)), 0.3 * rng.standard_normal((npairs, 4, 4))
    G0 = rng.standard_normal((nr, 2)), rng.standard_normal((npairs, 4, 2))
    G1 = rng.standard_normal((nr, 2)), rng.standard_normal((npairs, 4, 2))
    u = rng.standard_normal((K1, nu))
    X = np.empty((K1, 2 * nu))
    scan_modes(Phi, G0, G1, u, X, nr, nu)
    for s in range(nr):  # x_{k+1} = Phi x_k + G0 u_k + G1 u_{k+1}, x_0 = 0
        x = np.zeros(2)
        for k in range(K1 - 1):
            x = Phi[0][s] @ x + G0[0][s] * u[k, s] + G1[0][s] * u[k + 1, s]
            np.testing.assert_allclose([X[k + 1, s], X[k + 1, nu + s]], x, rtol=1e-12, atol=1e-12)
    x = np.zeros(4)  # the pair: state [Re x, Re x', Im x, Im x'], inputs [Re u, Im u]
    for k in range(K1 - 1):
        x = Phi[1][0] @ x + G0[1][0] @ u[k, nr : nr + 2] + G1[1][0] @ u[k + 1, nr : nr + 2]
        got = [X[k + 1, nr], X[k + 1, nu + nr], X[k + 1, nr + 1], X[k + 1, nu + nr + 1]]
        np.testing.assert_allclose(got, x, rtol=1e-11, atol=1e-11 * max(1.0, np.abs(x).max()))
    assert np.all(X[0] == 0.0)
