"""Hermite interpolation of the tray: nodal values and slopes, exact for cubics."""

import numpy as np
from numpy.testing import assert_allclose

from workbench.solver.shapes import tray_shape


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
