"""The modal inversion's compiled loops (solver/inverse/modal_kernel.py) against numpy."""

import numpy as np

from workbench.solver.inverse.modal_kernel import harmonic_basis, mode_scan, pair_scan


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
