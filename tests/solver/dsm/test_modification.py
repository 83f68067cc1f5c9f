"""The refinements after the homotopy (``modification``): the floor bound, the drive-force
reduction and its force model, on the paper's feeder."""

from dataclasses import replace

import numpy as np
import pytest

from workbench.solver import DesignError, assemble
from workbench.solver.dsm.damped import damped_model
from workbench.solver.dsm.modification import structural_modification
from workbench.solver.yardsticks.limits import design_floor


@pytest.fixture(scope="module")
def result(paper_design):
    steps = []
    res = structural_modification(
        paper_design, callback=lambda k, lam, c, p: steps.append((k, lam, c, p.copy()))
    )
    return res, steps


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
    # both starts (p = 0 and the unconstrained optimum) end at the same optimum, to SLSQP's
    # accuracy with a finite-difference floor gradient (h = 1e-6): measured 1.9e-4 apart on
    # an AMD EPYC (AVX2 kernels), below 1e-5 on the machine this test was written on
    a, b = f["starts"]
    assert a["feasible"] and b["feasible"] and a["cost"] == pytest.approx(b["cost"], rel=1e-3)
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


def test_force_reduction_keeps_the_objective_and_beats_every_sampled_actuator_mass(
    result, paper_design
):
    """Eq. 21 does not see the actuator masses (the free strokes absorb them): the reduction
    moves only them, the cost stays within the slack (and below the paper's Table-1 design's),
    the drive force falls, and no random actuator masses within bounds need less force."""
    from workbench.solver.dsm.damped import drive_force_ms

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


def test_a_modified_design_is_the_fully_checked_one_and_refuses_a_negative_value(paper_design):
    """``with_modification`` skips the whole-design check (only values change): its result
    equals the design built and checked field by field, and a change that makes a mass or a
    stiffness negative is still refused by name."""
    import dataclasses

    from workbench.solver.model.design import FeederDesign

    d = paper_design
    names = [v.kind for v in d.dsm.variables]
    p = np.linspace(0.1, 0.3, len(names)) * [abs(d.parameter_value(v)) for v in d.dsm.variables]
    fast = d.with_modification(p)
    given = {f.name: getattr(fast, f.name) for f in dataclasses.fields(FeederDesign) if f.init}
    checked = FeederDesign(**given)  # every check of __post_init__
    assert checked == fast and fast != d and checked.labels == fast.labels
    for v, dv in zip(d.dsm.variables, p, strict=True):
        assert fast.parameter_value(v) == pytest.approx(d.parameter_value(v) + dv, rel=1e-15)
    assert assemble(fast).K.shape == assemble(d).K.shape
    bad = np.zeros(len(names))
    bad[0] = -2.0 * abs(d.parameter_value(d.dsm.variables[0]))
    with pytest.raises(DesignError):
        d.with_modification(bad)
