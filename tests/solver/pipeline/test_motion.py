"""The motion drive's inversion mode by mode against scipy's lsim."""

import numpy as np


def test_each_mode_is_integrated_like_a_continuous_second_order_system():
    """The modal deviation's per-mode recurrences against scipy's lsim of the same
    x'' + (alpha + beta w) x' + w x = u, for real and complex w (first-order hold)."""
    from scipy.signal import lsim

    from workbench.solver.pipeline.motion import _mode_states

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
