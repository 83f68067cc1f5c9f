"""DSM by homotopy (Eqs. 11-23): the convex start, the homotopy's optimum, bounds, bad input."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import least_squares, minimize

from workbench.solver import DesignError, assemble
from workbench.solver.dsm import dsm_problem
from workbench.solver.limits import design_floor
from workbench.solver.modification import damped_model, structural_modification


@pytest.fixture(scope="module")
def result(paper_design):
    steps = []
    res = structural_modification(
        paper_design, callback=lambda k, lam, c, p: steps.append((k, lam, c, p.copy()))
    )
    return res, steps


def test_residual_is_the_unactuated_rows_of_the_modified_undamped_system(paper_design):
    """Eq. 17 against a direct assembly of the modified design (no Delta-matrix algebra)."""
    prob = dsm_problem(paper_design)
    rng = np.random.default_rng(2)
    p = prob.lower + rng.random(prob.n_p) * (prob.upper - prob.lower)
    zf = rng.normal(size=(len(prob.orders), len(prob.free))) * 1e-3
    x = np.concatenate([p, zf.ravel()])
    s = assemble(paper_design.with_modification(p))
    from workbench.solver.partition import partition

    QU = partition(s).Q[:, 3:]
    r, _ = prob.residual(x, 1.0)
    direct = []
    for k, w in enumerate(prob.w):
        z = prob.zs[k].copy()
        z[prob.free] = zf[k]
        direct.append(np.sqrt(prob.Omega[k]) * QU.T @ (s.K - w * w * s.M) @ z)
    direct.append(prob.Lambda * p)
    np.testing.assert_allclose(r, np.concatenate(direct), rtol=1e-9, atol=1e-9 * np.abs(r).max())


def test_jacobian_matches_finite_differences(paper_design):
    prob = dsm_problem(paper_design)
    rng = np.random.default_rng(3)
    x = np.concatenate(
        [
            prob.lower + rng.random(prob.n_p) * (prob.upper - prob.lower),
            rng.normal(size=prob.n_f) * 1e-3,
        ]
    )
    for lam in (0.0, 0.4, 1.0):
        r, J = prob.residual(x, lam)
        dx = rng.normal(size=x.size) * prob.scale() * 1e-7
        fd = (prob.residual(x + dx, lam)[0] - prob.residual(x - dx, lam)[0]) / 2
        np.testing.assert_allclose(J @ dx, fd, rtol=1e-6, atol=1e-8 * np.abs(fd).max())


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


# ---------------------------------------------------------------- floor-constrained DSM
@pytest.fixture(scope="module")
def floor_limited(paper_imposed):
    # the floor matters with the static part imposed: a stiffened kx turns the RHP zero towards
    # the static step (with the zero-mean soft start the unconstrained ratio is only about 1.4)
    free = structural_modification(paper_imposed)
    d2 = paper_imposed.with_changes(dsm=replace(paper_imposed.dsm, max_floor_ratio=2.0))
    return paper_imposed, free, d2, structural_modification(d2)


def test_floor_constraint_holds_and_costs_what_it_must(floor_limited):
    """max_floor_ratio = 2: the floor of the modified design at most twice the original's;
    the unconstrained optimum (x7) violates it, so the constraint is active and the cost
    lies between the unconstrained optimum's and p = 0's."""

    d, free, d2, res = floor_limited
    f = res.comparison["floor"]
    assert f["unconstrained_ratio"] > 5
    floor0 = design_floor(assemble(d), d).rms
    floor1 = design_floor(assemble(res.design), res.design).rms
    assert floor1 <= 2.0 * floor0 * (1 + 1e-6)
    assert floor1 >= 2.0 * floor0 * (1 - 1e-3)  # active
    assert free.cost_final < res.cost_final < res.cost_initial
    prob = res.problem
    assert np.all(res.p >= prob.lower - 1e-9) and np.all(res.p <= prob.upper + 1e-9)
    assert res.converged and "floor within 2 x" in res.message
    # both starts (p = 0 and the unconstrained optimum) end at the same optimum
    a, b = f["starts"]
    assert a["feasible"] and b["feasible"] and a["cost"] == pytest.approx(b["cost"], rel=1e-5)
    assert res.cost_final == pytest.approx(min(a["cost"], b["cost"]), rel=1e-9)


def test_no_random_feasible_modification_beats_the_floor_limited_one(floor_limited):
    """An independent search: 300 random points in the bounds, kept when they meet the floor
    bound; none is cheaper than the constrained optimum (by more than 0.1 %)."""

    d, free, d2, res = floor_limited
    prob = res.problem
    floor0 = design_floor(assemble(d), d).rms
    rng = np.random.default_rng(5)
    y_opt = (res.p - prob.lower) / (prob.upper - prob.lower)
    feasible = 0
    for i in range(300):
        # half the samples near the optimum, half anywhere in the box
        y = (
            rng.uniform(size=prob.n_p)
            if i % 2
            else np.clip(y_opt + rng.normal(scale=0.05, size=prob.n_p), 0, 1)
        )
        p = prob.lower + y * (prob.upper - prob.lower)
        m = d.with_modification(p)
        if design_floor(assemble(m), m).rms > 2.0 * floor0:
            continue
        feasible += 1
        assert prob.best_unassigned(p)[1] >= res.cost_final * (1 - 1e-3)
    assert feasible >= 30


def test_a_loose_floor_bound_keeps_the_unconstrained_optimum(paper_imposed):
    free = structural_modification(paper_imposed)
    loose = structural_modification(
        paper_imposed.with_changes(dsm=replace(paper_imposed.dsm, max_floor_ratio=10.0))
    )
    np.testing.assert_array_equal(loose.p, free.p)
    assert loose.comparison["floor"]["ratio"] == pytest.approx(
        loose.comparison["floor"]["unconstrained_ratio"]
    )


def test_floor_ratio_below_one_is_refused(paper_design):
    with pytest.raises(DesignError, match="dsm.max_floor_ratio: must be at least 1"):
        replace(paper_design.dsm, max_floor_ratio=0.5)


def test_floor_ratio_round_trips_through_the_model_file(paper_design):
    from workbench.modelfile import dumps_model, loads_model

    d2 = paper_design.with_changes(dsm=replace(paper_design.dsm, max_floor_ratio=2.5))
    assert loads_model(dumps_model(d2), "x").dsm.max_floor_ratio == 2.5
    assert loads_model(dumps_model(paper_design), "x").dsm.max_floor_ratio is None


def test_drive_force_is_the_periodic_inverse_and_its_gradient_matches_differences(paper_design):
    """drive_force_ms from the DSM's matrices (M0 + sum p_j dM_j) equals the periodic inverse
    of the modified design assembled anew, over the DSM's harmonics; its analytic gradient
    matches central differences."""
    from workbench.solver.modification import drive_force_ms
    from workbench.solver.yardsticks import periodic_inverse_forces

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


def test_force_reduction_keeps_the_objective_and_beats_every_sampled_actuator_mass(
    result, paper_design
):
    """Eq. 21 does not see the actuator masses (the free strokes absorb them): the reduction
    moves only them, the cost stays within the slack (and below the paper's Table-1 design's),
    the drive force falls, and no random actuator masses within bounds need less force."""
    from workbench.solver.modification import drive_force_ms

    res, _ = result
    prob = res.problem
    info = res.comparison["forces"]
    assert info["reduced"] and info["variables"] == ["ma1", "ma2", "ma3"]
    assert info["after"] < 0.7 * info["before"]
    homotopy = [s for s in res.steps if s.stage == "homotopy"][-1]
    assert res.cost_final <= homotopy.true_cost * (1 + paper_design.dsm.cost_slack)
    ms = drive_force_ms(damped_model(paper_design, prob))
    assert ms(res.p) == pytest.approx(info["after"], rel=1e-12)
    idx = [prob.names.index(n) for n in info["variables"]]
    other = [j for j in range(prob.n_p) if j not in idx]
    np.testing.assert_allclose(
        res.p[other], homotopy.p[other], rtol=0, atol=1e-12 * np.max(prob.upper - prob.lower)
    )
    rng = np.random.default_rng(7)
    for _ in range(200):
        q = res.p.copy()
        q[idx] = prob.lower[idx] + rng.random(len(idx)) * (prob.upper[idx] - prob.lower[idx])
        assert ms(q) >= info["after"] * (1 - 1e-9)
        assert prob.best_unassigned(q)[1] <= homotopy.true_cost * (1 + paper_design.dsm.cost_slack)


def test_force_reduction_settings_are_checked(paper_design):
    from dataclasses import replace

    from workbench.solver import DesignError

    with pytest.raises(DesignError, match="dsm.cost_slack"):
        replace(paper_design.dsm, cost_slack=0.0)
    with pytest.raises(DesignError, match="dsm.reduce_forces"):
        replace(paper_design.dsm, reduce_forces="yes")
    off = structural_modification(
        paper_design.with_changes(dsm=replace(paper_design.dsm, reduce_forces=False))
    )
    assert "forces" not in off.comparison and all(s.stage == "homotopy" for s in off.steps)


def test_a_model_file_without_omega_gets_weights_from_its_own_reference(tmp_path):
    """No [dsm] omega: one weight per dominant harmonic of the feeder's own reference,
    Omega_k = 1e5 (k_1/k)^4 (the inertia-dominated residual grows as (k w)^2); with four
    harmonics the DSM runs, where the paper's three weights would be refused."""
    import re
    from pathlib import Path

    from workbench.modelfile import dumps_model, loads_model
    from workbench.solver.dsm import default_omega
    from workbench.solver.reference import Reference

    text = (Path(__file__).resolve().parents[2] / "models" / "paper-feeder.toml").read_text()
    text = re.sub(r"omega = \[.*\].*\n", "", text).replace(
        "count = 3             # N_H", "count = 4             # N_H"
    )
    d = loads_model(text, "m.toml")
    orders = Reference(d.reference).dominant_orders()
    assert len(orders) == 4 and len(d.dsm.omega) == 4
    np.testing.assert_allclose(
        d.dsm.omega, [1e5 * (orders[0] / k) ** 4 for k in orders], rtol=1e-15
    )
    assert d.dsm.omega == default_omega(d.reference)
    res = structural_modification(d)
    assert res.converged and res.cost_final < res.cost_initial
    assert loads_model(dumps_model(d), "rt.toml") == d
