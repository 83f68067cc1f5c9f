"""The refinements' scaled objective and floor constraint (``scaled``), on the paper's feeder."""

from types import SimpleNamespace

import numpy as np
import pytest

from workbench.solver import assemble
from workbench.solver.dsm.damped import damped_model, uniformity_cost
from workbench.solver.dsm.problem import dsm_problem
from workbench.solver.dsm.scaled import floor_margin, floor_ratio, scaled_objective
from workbench.solver.yardsticks.limits import design_floor


@pytest.fixture(scope="module")
def uniformity(paper_design):
    """The damped model and a stand-in first optimum of the uniformity objective (only its
    objective and cost at p = 0 are read)."""
    prob = dsm_problem(paper_design)
    model = damped_model(paper_design, prob)
    first = SimpleNamespace(objective="uniformity", cost_initial=2.5e-9)
    lo, hi = prob.lower, prob.upper
    return model, first, lo, np.where(hi > lo, hi - lo, 1.0)


def test_the_uniformity_gradient_by_stacked_differences_is_the_analytic_one(uniformity):
    """The scaled uniformity cost's finite-difference gradient (its points in one stacked
    evaluation) against the envelope-theorem gradient of ``uniformity_cost`` (chain rule
    through p = lo + y span and the scale), inside the box and at a bound."""
    model, first, lo, span = uniformity
    fun, jac, scale, _ = scaled_objective(model, first, lo, span)
    cost = uniformity_cost(model, first.cost_initial)
    rng = np.random.default_rng(7)
    for y in (rng.uniform(0.2, 0.8, len(lo)), np.where(np.arange(len(lo)) % 2, 0.0, 1.0)):
        c, g = cost(lo + y * span, grad=True)
        assert fun(y) == pytest.approx(scale * c, rel=1e-12)
        want = scale * g * span
        assert np.allclose(jac(y), want, rtol=1e-4, atol=1e-6 * np.abs(want).max())


def test_partials_are_the_gradients_components_bit_for_bit(uniformity):
    """``partials`` differences only the coordinates asked for: each value is exactly the
    full gradient's component (the force reduction's curvature and constraint rely on it)."""
    model, first, lo, span = uniformity
    _, jac, _, partials = scaled_objective(model, first, lo, span)
    rng = np.random.default_rng(8)
    ys = [rng.uniform(0.0, 1.0, len(lo)) for _ in range(3)]
    ys[1][2] = 1.0  # a one-sided difference at the upper bound
    pairs = [(y, i) for y in ys for i in (0, 2, len(lo) - 1)]
    np.testing.assert_array_equal(partials(pairs), [jac(y)[i] for y, i in pairs])


def test_the_floor_margin_is_the_bound_less_the_ratio_with_its_gradient(paper_imposed):
    """The margin ratio - floor(p) / floor0 and its analytic gradient in y, against Richardson
    differences of the margin along the gradient and along a random direction (with the
    static part imposed the floor is nonzero); the gradient's call keeps the margin it met."""
    d = paper_imposed
    prob = dsm_problem(d)
    model = damped_model(d, prob)
    floor0 = design_floor(assemble(d), d, model.ref).rms
    assert floor0 > 0
    lo, hi = prob.lower, prob.upper
    span = np.where(hi > lo, hi - lo, 1.0)
    margin, margin_jac = floor_margin(d, model.ref, 3.0, floor0, lo, span, model)
    y = np.random.default_rng(1).uniform(0.2, 0.8, len(lo))
    g = margin_jac(y)
    assert margin(y) == 3.0 - floor_ratio(d, model.ref, lo + y * span, floor0)

    def along(u, t=2e-3):
        def central(h):
            return (margin(y + h * u) - margin(y - h * u)) / (2 * h)

        return (4 * central(t / 2) - central(t)) / 3

    for u in (g / np.linalg.norm(g), np.random.default_rng(2).standard_normal(len(lo))):
        u = u / np.linalg.norm(u)
        assert along(u) == pytest.approx(g @ u, abs=1e-4 * np.linalg.norm(g))
