"""The discretizations of x' = A x + Bu u: RK4 and the exact one against independent
computations, and the recurrence's scan against the plain loop."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import cont2discrete

from workbench.solver.inverse.discretization import (
    exact_discretization,
    integrate,
    rk4_discretization,
    run_recurrence,
)


def rk4_reference(A, B, x, u0, um, u1, h):
    """One textbook RK4 step of x' = A x + B u(t), written out stage by stage."""
    k1 = A @ x + B @ u0
    k2 = A @ (x + h / 2 * k1) + B @ um
    k3 = A @ (x + h / 2 * k2) + B @ um
    k4 = A @ (x + h * k3) + B @ u1
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_rk4_as_a_linear_map_equals_the_textbook_step():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6)) * 50
    B = rng.normal(size=(6, 2))
    h = 1e-3
    d = rk4_discretization(A, B, h)
    for _ in range(5):
        x, u0, um, u1 = (
            rng.normal(size=6),
            rng.normal(size=2),
            rng.normal(size=2),
            rng.normal(size=2),
        )
        assert_allclose(
            d.Phi @ x + d.G0 @ u0 + d.Gm @ um + d.G1 @ u1,
            rk4_reference(A, B, x, u0, um, u1, h),
            rtol=1e-12,
            atol=1e-12,
        )


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_exact_discretization_matches_scipy(hold):
    rng = np.random.default_rng(4)
    A = rng.normal(size=(5, 5)) * 20
    B = rng.normal(size=(5, 2))
    h = 2e-3
    d = exact_discretization(A, B, h, hold)
    Ad, Bd, *_ = cont2discrete((A, B, np.eye(5), np.zeros((5, 2))), h, method=hold)
    assert_allclose(d.Phi, Ad, rtol=1e-10, atol=1e-12)
    if hold == "zoh":
        assert_allclose(d.G0, Bd, rtol=1e-10, atol=1e-12)
    else:
        # scipy's FOH state is shifted by the input: x~_k = x_k - Bd1 u_k; compare the step response
        u = np.ones((50, 2))
        x = integrate(d, u)
        t = np.arange(50) * h
        from scipy.signal import StateSpace, lsim

        _, _, xs = lsim(StateSpace(A, B, np.eye(5), np.zeros((5, 2))), u, t, interp=True)
        assert_allclose(x[:50], xs, rtol=1e-8, atol=1e-10)


def test_recurrence_methods_agree():
    rng = np.random.default_rng(5)
    Q, _ = np.linalg.qr(rng.normal(size=(8, 8)))
    Phi = Q @ np.diag(np.linspace(0.5, 0.999, 8)) @ Q.T + 0.01 * rng.normal(size=(8, 8))
    v = rng.normal(size=(5000, 8))
    x0 = rng.normal(size=8)
    ref = run_recurrence(Phi, v, x0, method="loop")
    for m in ("blocked", "modal"):
        assert_allclose(
            run_recurrence(Phi, v, x0, method=m), ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max()
        )


def test_exact_integrator_reproduces_an_analytic_oscillator_response():
    """x'' + 2 z w x' + w^2 x = t from rest (a ramp is held exactly by FOH)."""
    w, z = 40.0, 0.1
    A = np.array([[0, 1], [-w * w, -2 * z * w]])
    B = np.array([[0.0], [1.0]])
    h = 1e-3
    t = np.arange(2001) * h
    x = integrate(exact_discretization(A, B, h, "foh"), t[:, None])
    wd = w * np.sqrt(1 - z * z)
    # particular solution t/w^2 - 2z/w^3 plus the homogeneous part that starts from rest
    c1 = 2 * z / w**3
    c2 = (-1 / w**2 + z * w * c1) / wd
    exact = (
        t / w**2 - 2 * z / w**3 + np.exp(-z * w * t) * (c1 * np.cos(wd * t) + c2 * np.sin(wd * t))
    )
    assert_allclose(x[:, 0], exact, atol=1e-12 * np.abs(exact).max() + 1e-15)
