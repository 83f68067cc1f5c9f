"""The damped model of a modification: the drive force against the periodic inverse's."""

import numpy as np
import pytest

from workbench.solver import assemble
from workbench.solver.dsm.damped import damped_model
from workbench.solver.dsm.problem import dsm_problem


def test_drive_force_is_the_periodic_inverse_and_its_gradient_matches_differences(paper_design):
    """drive_force_ms from the DSM's matrices (M0 + sum p_j dM_j) equals the periodic inverse
    of the modified design assembled anew, over the DSM's harmonics; its analytic gradient
    matches central differences."""
    from workbench.solver.dsm.damped import drive_force_ms
    from workbench.solver.yardsticks.periodic import periodic_inverse_forces

    prob = dsm_problem(paper_design)
    ms = drive_force_ms(damped_model(paper_design, prob))
    rng = np.random.default_rng(2)
    p = prob.lower + rng.random(prob.n_p) * (prob.upper - prob.lower)
    mod = paper_design.with_modification(p)
    hf = periodic_inverse_forces(assemble(mod), mod, int(prob.orders.max()))
    expect = 0.5 * float(np.sum(np.abs(hf.f[prob.orders]) ** 2))
    F, g = ms(p, grad=True)
    assert F == pytest.approx(expect, rel=1e-9)
    span = prob.upper - prob.lower
    for j in range(prob.n_p):
        h = 1e-6 * span[j]
        e = np.zeros(prob.n_p)
        e[j] = h
        fd = (ms(p + e) - ms(p - e)) / (2 * h)
        assert g[j] == pytest.approx(fd, rel=1e-5, abs=1e-9 * abs(F) / span[j])


def test_stacked_uniformity_residuals_are_the_one_point_residuals_bit_for_bit(paper_design):
    """uniformity_residuals (every point's solves in one stacked call) gives exactly what
    uniformity_residual gives one point at a time: the SLSQP of the floor bound sees the same
    finite differences either way."""
    from workbench.solver.dsm.damped import uniformity_residual, uniformity_residuals

    prob = dsm_problem(paper_design)
    model = damped_model(paper_design, prob)
    rng = np.random.default_rng(5)
    ps = prob.lower + rng.random((12, prob.n_p)) * (prob.upper - prob.lower)
    ps[0] = 0.0
    one = np.array([uniformity_residual(model, p) for p in ps])
    assert np.array_equal(uniformity_residuals(model, ps), one)
    assert np.all(one > 0) and len(set(one)) == len(one)  # distinct points, distinct residuals
