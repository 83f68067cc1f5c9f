"""Hermite interpolation of the tray: nodal values and slopes, exact for cubics."""

import numpy as np
from numpy.testing import assert_allclose

from workbench.solver.model.shapes import tray_shape


def test_interpolation_matches_nodal_values_and_slopes():
    rng = np.random.default_rng(1)
    y, phi = rng.normal(size=(7, 5)), rng.normal(size=(7, 5))
    x, yy, slope = tray_shape(y, phi, 3.6, points_per_element=8)
    nodes = np.arange(5) * 8
    assert_allclose(x[nodes], np.linspace(0, 3.6, 5))
    assert_allclose(yy[:, nodes], y, atol=1e-14)
    assert_allclose(slope[:, nodes], phi, atol=1e-13)


def test_a_cubic_deflection_is_reproduced_between_the_nodes():
    L = 3.6
    f = lambda x: 0.3 * x**3 - x**2 + 0.5 * x - 0.2  # noqa: E731
    df = lambda x: 0.9 * x**2 - 2 * x + 0.5  # noqa: E731
    xn = np.linspace(0, L, 5)
    x, yy, slope = tray_shape(f(xn), df(xn), L, points_per_element=10)
    assert_allclose(yy, f(x), atol=1e-12)
    assert_allclose(slope, df(x), atol=1e-11)
    # and a straight-segment drawing would not be
    assert np.abs(np.interp(x, xn, f(xn)) - f(x)).max() > 1e-2


def test_the_element_matrices_of_eq_1_are_the_integrals_of_these_shapes():
    """m = rhoA int N^T N dx and k = EI int N''^T N'' dx with N = [H1, l H2, H3, l H4]: the
    drawn tray and the model share one interpolation (Gauss-Legendre, exact for these
    polynomials; N'' from a quadratic fit of the returned dH/du, exact too)."""
    from workbench.solver.model.assembly import element_matrices
    from workbench.solver.model.shapes import hermite_basis

    l, EI, rhoA = 0.9, 1.93e5, 22.87
    g, w = np.polynomial.legendre.leggauss(5)
    u, w = (g + 1) / 2, w / 2  # on [0, 1]
    H, dH = hermite_basis(u)
    scale = np.array([1.0, l, 1.0, l])
    N = H * scale
    ddH = np.stack([np.polyval(np.polyder(np.polyfit(u, dH[:, j], 2)), u) for j in range(4)], -1)
    B = ddH * scale / l**2  # d2/dx2
    m = rhoA * l * (N.T * w) @ N
    k = EI * l * (B.T * w) @ B
    m_ref, k_ref = element_matrices(l, EI, rhoA)
    assert_allclose(m, m_ref, rtol=1e-12, atol=1e-12 * np.abs(m_ref).max())
    assert_allclose(k, k_ref, rtol=1e-10, atol=1e-10 * np.abs(k_ref).max())
    # the basis is a partition of unity for translation (H1 + H3 = 1) and reproduces x
    assert_allclose(H[:, 0] + H[:, 2], 1.0, atol=1e-15)
    assert_allclose(H[:, 1] + H[:, 2] + H[:, 3], u, atol=1e-15)
