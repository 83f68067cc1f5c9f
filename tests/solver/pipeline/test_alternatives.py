"""The alternatives of the causal chain: each one stabilizing within the bound and driven by the
exact periodic motion, the collocated output B^T z, and the relative error of a run."""

import numpy as np
import pytest

from workbench.solver.pipeline.alternatives import (
    Plant,
    alternatives,
    collocated,
    last_period_relative,
)


@pytest.fixture(scope="module")
def plant(paper_solve):
    r = paper_solve
    return Plant(
        design=r.design, system=r.system, ref=r.reference, part=r.partition, actual=r.output_map
    )


def test_the_collocated_output_is_b_transpose_and_stabilizing(plant):
    bound = 1e5
    red = collocated(plant, bound, "a test")
    assert red.success, red.message
    np.testing.assert_array_equal(red.S_tilde, plant.system.B.T)
    poles = red.stabilized_poles
    assert poles.real.max() < 0 and np.abs(poles).max() <= bound


def test_every_alternative_is_stabilizing_within_the_bound_and_driven_by_the_motion(
    plant, paper_solve
):
    bound = 1e5
    fig = (np.array([0.5]), np.array([0.5]))
    alts = alternatives(plant, paper_solve.redefinition, fig, bound)
    assert alts, "the verification has something to compare with"
    for alt in alts:
        assert alt.success and alt.drive == "motion", alt.message
        poles = alt.stabilized_poles
        assert poles.real.max() < 0 and np.abs(poles).max() <= bound * (1 + 1e-12)
    collocated_ones = [
        a
        for a in alts
        if a.S_tilde.shape == plant.system.B.T.shape and np.array_equal(a.S_tilde, plant.system.B.T)
    ]
    first_is_collocated = np.array_equal(paper_solve.redefinition.S_tilde, plant.system.B.T)
    assert len(collocated_ones) == (0 if first_is_collocated else 1)


def test_the_relative_error_over_the_last_period_against_a_direct_computation():
    t = np.linspace(0.0, 1.0, 1001)
    desired = np.stack([np.sin(2 * np.pi * 4 * t), np.cos(2 * np.pi * 4 * t)], axis=1)
    achieved = desired * np.array([0.9, 1.0]) + np.array([0.0, 0.01])
    rel = last_period_relative(t, desired, achieved, 0.25)
    last = t > 0.75  # the last period, its first instant belonging to the one before
    want0 = np.sqrt(np.mean((0.1 * desired[last, 0]) ** 2) / np.mean(desired[last, 0] ** 2))
    want1 = 0.01 / np.sqrt(np.mean(desired[last, 1] ** 2))
    np.testing.assert_allclose(rel, [want0, want1], rtol=1e-12)


def _failing_search(plant, paper_solve, monkeypatch, seen):
    from dataclasses import replace

    import workbench.solver.pipeline.alternatives as alt_mod

    failed = replace(paper_solve.redefinition, success=False, message="no zeros", evaluations=7)

    def search(*args, max_pole, **kw):
        seen.append(max_pole)
        return replace(failed, message=f"no zeros under {max_pole:g}")

    monkeypatch.setattr(alt_mod, "output_redefinition", search)


def _with(plant, **rd):
    from dataclasses import replace

    d = plant.design
    design = d.with_changes(redefinition=replace(d.redefinition, **rd))
    return replace(plant, design=design)


def test_the_ways_are_tried_in_order_and_the_collocated_output_comes_last(
    plant, paper_solve, monkeypatch
):
    from workbench.solver.pipeline.alternatives import redefine

    seen = []
    _failing_search(plant, paper_solve, monkeypatch, seen)
    # a set bound below the integrator's: assigned, relaxed, then the collocated output
    red = redefine(_with(plant, max_pole=1e3), 1e3, 5e4, 10.0)
    assert seen == [1e3, 5e4]
    assert red.success and np.array_equal(red.S_tilde, plant.system.B.T)
    assert "the zero assignment failed (no zeros under 50000)" in red.fallback
    assert red.bound.startswith("integrator (the set bound 1000 rad/s")
    assert red.evaluations == 7 and red.max_pole == 5e4
    # no set bound: no relaxed way; without the fallback the last failure is the answer
    seen.clear()
    red = redefine(_with(plant, max_pole=None, fallback="none"), 5e4, 5e4, 10.0)
    assert seen == [5e4] and not red.success and red.message == "no zeros under 50000"
    assert red.bound == "integrator"


def test_the_steady_check_reads_the_redefinitions_prediction_as_it_would_compute_it(
    plant, paper_solve
):
    """A steady check that fails follows every harmonic; with the redefinition's own check
    figure it says what it says with one computed afresh (``harmonic_chain``)."""
    from dataclasses import replace

    from workbench.solver.pipeline.alternatives import steady_check

    red = paper_solve.redefinition
    strict = _with(plant, steady_tolerance=1e-9)
    K = min(plant.samples.tolerance_harmonics, 400)
    assert red.check_harmonics == K and red.check_rms.shape == (len(plant.design.outputs),)
    read = steady_check(red, strict, 5e4)
    fresh = steady_check(replace(red, check_rms=None), strict, 5e4)
    assert read.drive_harmonics is None and fresh.drive_harmonics is None
    assert read.message == fresh.message and "followed over all 186 harmonics" in read.message
    # the prediction at its orders stands; the old drive's check figure does not
    assert read.check_rms is None and np.array_equal(read.steady_z, red.steady_z)
    assert steady_check(red, plant, 5e4) is red  # within the tolerance: kept as it is
