"""DSM by homotopy (Eqs. 11-23): the convex start, the homotopy's optimum, bounds, bad input."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import least_squares, minimize

from workbench.solver import DesignError, assemble
from workbench.solver.dsm.modification import structural_modification
from workbench.solver.dsm.problem import dsm_problem


@pytest.fixture(scope="module")
def result(paper_design):
    steps = []
    res = structural_modification(
        paper_design, callback=lambda k, lam, c, p: steps.append((k, lam, c, p.copy()))
    )
    return res, steps


def test_convex_start_is_solved_to_its_optimum(result):
    """lambda = 0 is convex: an independent solver (L-BFGS-B on the quadratic) agrees."""
    res, _ = result
    prob = res.problem
    lo, hi = prob.bounds()
    sc = prob.scale()
    f = lambda y: prob.cost(y * sc, 0.0)  # noqa: E731

    def grad(y):
        r, J = prob.residual(y * sc, 0.0)
        return 2 * (J * sc).T @ r

    y0 = np.clip(np.zeros(lo.size), lo / sc, hi / sc)
    ind = minimize(
        f,
        y0,
        jac=grad,
        method="L-BFGS-B",
        bounds=list(zip(lo / sc, hi / sc, strict=True)),
        options={"maxiter": 20000, "ftol": 1e-15, "gtol": 1e-12},
    )
    assert res.steps[0].cost <= ind.fun * (1 + 1e-6)
    assert ind.fun <= res.steps[0].cost * (1 + 1e-3)


def test_homotopy_reaches_the_best_of_random_local_solves(result):
    res, _ = result
    prob = res.problem
    lo, hi = prob.bounds()
    rng = np.random.default_rng(5)
    best = np.inf
    for _ in range(12):
        x0 = lo + rng.random(lo.size) * (hi - lo)
        sol = least_squares(
            lambda y: prob.residual(y, 1.0)[0],
            x0,
            jac=lambda y: prob.residual(y, 1.0)[1],
            bounds=(lo, hi),
            x_scale=prob.scale(),
            method="trf",
        )
        best = min(best, prob.cost(sol.x, 1.0))
    assert res.cost_final <= best * 1.01


def test_bounds_hold_and_costs_improve(result, paper_design):
    res, steps = result
    prob = res.problem
    assert np.all(res.p >= prob.lower - 1e-12) and np.all(res.p <= prob.upper + 1e-12)
    assert np.all(np.abs(res.z_f) <= prob.zf_bound + 1e-15)
    assert res.cost_final < res.cost_initial
    paper = np.array([v.paper for v in paper_design.dsm.variables])
    assert res.cost_final <= prob.best_unassigned(paper)[1]
    # every homotopy step, then the force reduction's (the paper's file asks for it)
    assert paper_design.dsm.reduce_forces
    assert res.converged and len(res.steps) == paper_design.dsm.homotopy_steps + 2
    assert "drive force RMS" in res.steps[-1].message
    assert [s[1] for s in steps] == pytest.approx(np.linspace(0, 1, len(steps)))
    # Eq. 22: the modified matrices are the assembly of the modified design
    mod = assemble(res.design)
    np.testing.assert_allclose(res.M, mod.M)
    np.testing.assert_allclose(res.dK, mod.K - assemble(paper_design).K)
    for name, side in res.active.items():
        j = res.names.index(name)
        assert res.p[j] == pytest.approx(
            prob.lower[j] if side == "lower" else prob.upper[j],
            abs=1e-6 * (prob.upper[j] - prob.lower[j]),
        )


def test_a_step_that_does_not_converge_is_reported(paper_design):
    res = structural_modification(paper_design, steps=3, max_nfev=1)
    assert not res.converged and "did not converge" in res.message
    assert any(not s.success for s in res.steps)


def test_bad_dsm_input_is_refused(paper_design):
    frozen = replace(
        paper_design,
        dsm=replace(
            paper_design.dsm,
            variables=tuple(replace(v, lower=0.0, upper=0.0) for v in paper_design.dsm.variables),
        ),
    )
    with pytest.raises(DesignError, match="frozen"):
        dsm_problem(frozen)
    with pytest.raises(DesignError, match="one weight per harmonic"):
        dsm_problem(replace(paper_design, dsm=replace(paper_design.dsm, omega=(1.0, 2.0))))
    sine = replace(paper_design, reference=replace(paper_design.reference, kind="sine"))
    with pytest.raises(DesignError, match="harmonics"):
        dsm_problem(sine)
    with pytest.raises(DesignError, match="weight"):
        replace(paper_design.dsm.variables[0], weight=-1.0)
    with pytest.raises(DesignError, match="above the upper"):
        replace(paper_design.dsm.variables[0], lower=6.0)
