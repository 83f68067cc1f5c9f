"""The study never recommends a less uniform design (issue 18): DSM candidates measured by the
steady uniformity they give, the best kept, the original kept when nothing beats it."""

from dataclasses import replace

import numpy as np
import pytest

from workbench.solver.dsm.damped import damped_model, uniformity_residual
from workbench.solver.dsm.problem import dsm_problem
from workbench.solver.dsm.selection import periodic_nonuniformity, select_modification
from workbench.solver.model.family import random_feeder


def test_uniformity_residual_gradient_matches_finite_differences(paper_design):
    prob = dsm_problem(paper_design)
    model = damped_model(paper_design, prob)
    rng = np.random.default_rng(5)
    p = 0.3 * (prob.lower + (prob.upper - prob.lower) * rng.random(prob.n_p))
    u, g = uniformity_residual(model, p, grad=True)
    assert u == pytest.approx(uniformity_residual(model, p), rel=1e-12)
    for j in rng.choice(prob.n_p, 5, replace=False):
        h = 1e-5 * (prob.upper[j] - prob.lower[j])
        e = np.zeros(prob.n_p)
        e[j] = h
        fd = (uniformity_residual(model, p + e) - uniformity_residual(model, p - e)) / (2 * h)
        assert g[j] == pytest.approx(fd, rel=1e-4, abs=1e-8 * abs(u) / h)


def test_the_winner_is_the_candidate_with_the_most_uniform_steady_motion(paper_design):
    res, rec = select_modification(paper_design)
    measures = {c["objective"]: c["nonuniformity_rms"] for c in rec["candidates"]}
    assert set(measures) == {"eq21", "uniformity"}
    assert rec["winner"] == min(measures, key=measures.get) == "eq21"
    # the measure is recomputed from the returned design alone: the exact periodic inverse
    assert periodic_nonuniformity(res.design) == pytest.approx(measures["eq21"], rel=1e-12)
    assert rec["original"] == pytest.approx(periodic_nonuniformity(paper_design), rel=1e-12)
    assert rec["variation_pct"] == pytest.approx(100 * (measures["eq21"] / rec["original"] - 1))
    assert not rec["kept_original"]


def test_eq_21_that_makes_a_feeder_worse_is_not_recommended():
    """A generated feeder on which Eq. 21's optimum leaves the tray less uniform (+63 %, the
    periodic inverse's steady non-uniformity): the uniformity objective wins, and the winner
    is better than the original."""
    d = random_feeder(4)
    res, rec = select_modification(d)
    c = {x["objective"]: x["nonuniformity_rms"] for x in rec["candidates"]}
    assert c["eq21"] > 1.2 * rec["original"]
    assert rec["winner"] == "uniformity" and c["uniformity"] < rec["original"]
    assert periodic_nonuniformity(res.design) < rec["original"]


def test_nothing_better_keeps_the_original(paper_design):
    """Only the actuator mass ma1 may change: no candidate moves the steady motion, so the
    original design is kept (p = 0) and the record says so."""
    d = replace(
        paper_design,
        dsm=replace(
            paper_design.dsm, variables=paper_design.dsm.variables[:1], reduce_forces=False
        ),
    )
    res, rec = select_modification(d)
    assert rec["kept_original"] and rec["winner"] == "original"
    assert np.all(res.p == 0) and res.design == d
    assert "original design is kept" in rec["message"]
    assert all(c["nonuniformity_rms"] >= rec["original"] for c in rec["candidates"])


def test_the_6x3_feeder_study_improves_the_steady_uniformity_by_10_percent():
    """The 6-element feeder of issue 18: Eq. 21 alone gives -5 %, the uniformity objective
    -14 %; the study keeps the better one and the causal chain confirms it in steady state."""
    from pathlib import Path

    from workbench.modelfile import load_model
    from workbench.solver.dsm.study import run_study

    d = load_model(Path(__file__).resolve().parents[3] / "models" / "feeder-6x3.toml")
    st = run_study(d)
    assert st.success, (st.original.message, st.modified.message)
    sel = st.selection
    assert sel["variation_pct"] <= -10 and not sel["kept_original"]
    assert sel["causal_steady"]["variation_pct"] <= -10 and not sel["worse"]
    assert st.modified.steady["nonuniformity_rms"] < 0.9 * st.original.steady["nonuniformity_rms"]


def test_the_study_reports_the_limits_the_selection_measured(paper_study, paper_design):
    """The study reuses the selection's best-uniformity limits: they equal a fresh computation
    on each design."""
    from workbench.solver.dsm.selection import limit_nonuniformity

    lim = {r["design"]: r["limit"] for r in paper_study.distance if r["method"] == "causal"}
    assert lim["original"] == pytest.approx(limit_nonuniformity(paper_design), rel=1e-12)
    assert lim["modified"] == pytest.approx(limit_nonuniformity(paper_study.dsm.design), rel=1e-12)


def test_a_bound_selected_from_the_shared_parts_is_its_own_selection_bit_for_bit(paper_design):
    """``select_shared`` (the homotopy, the objectives' optima and the original's measures
    computed once for every bound, as a trade-off does) gives exactly what
    ``select_modification`` gives for that bound alone: p, the steps, the figures, the record
    and the modified design with its own settings.  A design that differs in more than the
    bound is refused."""
    from workbench.solver.dsm.selection import select_shared, shared_selection

    d = paper_design.with_changes(dsm=replace(paper_design.dsm, homotopy_steps=2))
    bounded = d.with_floor_ratio(1.2)  # binds: the unbounded floor ratio is about 1.4
    alone, record = select_modification(bounded)
    shared, shared_record = select_shared(shared_selection(d), bounded)
    assert (
        alone.comparison["floor"]["unconstrained_ratio"]
        > 1.2
        >= alone.comparison["floor"]["ratio"] * (1 - 1e-6)
    )
    np.testing.assert_array_equal(shared.p, alone.p)
    np.testing.assert_array_equal(shared.z_f, alone.z_f)
    assert len(shared.steps) == len(alone.steps)
    for a, b in zip(shared.steps, alone.steps, strict=True):
        np.testing.assert_array_equal(a.p, b.p)
        assert (a.lam, a.cost, a.true_cost, a.stage, a.evaluations) == (
            b.lam,
            b.cost,
            b.true_cost,
            b.stage,
            b.evaluations,
        )
    assert (shared.cost_final, shared.comparison) == (alone.cost_final, alone.comparison)
    assert shared_record == record and shared.design == alone.design
    assert shared.design.dsm.max_floor_ratio == 1.2
    with pytest.raises(ValueError, match="only in dsm.max_floor_ratio"):
        select_shared(shared_selection(d), paper_design)
