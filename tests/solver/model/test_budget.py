"""solver/model/budget.py called directly: each refusal at its documented boundary (accepted on it,
refused just past it, naming the setting), the estimate against figures SPEC §1 and §3 give,
and the conditioning check against an independent eigenvalue computation.

(The model-file, CLI and dashboard side of the same limits is tests/test_budget_refusals.py.)"""

from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import eigh

from workbench.solver import DesignError
from workbench.solver.model.assembly import assemble
from workbench.solver.model.budget import (
    LIMITS,
    MAX_SERIES_BYTES,
    MIN_STEPS_PER_PERIOD,
    SERIES_COPIES,
    check_budget,
    check_count,
    estimate,
)


def refused(design) -> DesignError:
    with pytest.raises(DesignError) as info:
        check_budget(design)
    return info.value


def with_support(design, name, stiffness):
    supports = tuple(
        replace(s, stiffness=stiffness) if s.name == name else s for s in design.supports
    )
    # the DSM variable on this support would take it below zero: left out
    variables = tuple(v for v in design.dsm.variables if v.target != name)
    return replace(design, supports=supports, dsm=replace(design.dsm, variables=variables))


def test_the_estimate_of_the_paper_feeder_is_spec_s_run(paper_design):
    # SPEC §1 and §3: 14 coordinates, 3 forces, 0.3 s at Ts = 0.01 ms
    est = estimate(paper_design)
    assert est["states"] == 14 and est["forces"] == 3
    assert est["steps"] == 30001
    assert est["series_bytes"] == 30001 * (14 + 3) * 8 * SERIES_COPIES
    sim = paper_design.simulation
    assert est["knots"] == pytest.approx(0.3 / paper_design.yardsticks.knot_spacing)
    # the states are the assembled model's, not a separate count
    system = assemble(paper_design)
    assert (est["states"], est["forces"]) == system.B.shape
    assert est["steps_per_period"] == pytest.approx(1 / (est["highest_harmonic_hz"] * sim.ts))


def test_the_shipped_feeder_passes_and_gets_its_estimate(paper_design):
    assert check_budget(paper_design) == estimate(paper_design)


@pytest.mark.parametrize("name", sorted(LIMITS))
def test_a_count_on_its_limit_passes_and_one_more_is_refused_by_name(name):
    check_count(name, LIMITS[name])
    with pytest.raises(DesignError) as info:
        check_count(name, LIMITS[name] + 1)
    assert info.value.field == name
    assert f"more than the {LIMITS[name]}" in info.value.reason


def test_the_series_memory_boundary_is_exact(paper_design):
    """steps x (states + forces) x 8 bytes x copies <= 4 GB: the last accepted step count and
    the first refused one, from the documented rule."""
    per_step = (14 + 3) * 8 * SERIES_COPIES
    last = MAX_SERIES_BYTES // per_step  # the most steps that fit
    ts = paper_design.simulation.ts

    def run(steps):
        sim = replace(paper_design.simulation, duration=(steps - 1) * ts)
        return replace(paper_design, simulation=sim)

    assert estimate(run(last))["steps"] == last
    check_budget(run(last))
    err = refused(run(last + 1))
    assert err.field == "simulation.duration" and "GB of time series" in err.reason


def test_too_few_steps_per_period_of_the_highest_harmonic_names_the_step(paper_design):
    f_max = estimate(paper_design)["highest_harmonic_hz"]
    edge = 1.0 / (MIN_STEPS_PER_PERIOD * f_max)  # ts giving exactly the minimum

    def step(ts):
        return replace(paper_design, simulation=replace(paper_design.simulation, ts=ts))

    check_budget(step(0.99 * edge))
    err = refused(step(1.01 * edge))
    assert err.field == "simulation.ts" and "steps per period" in err.reason
    # more redefinition harmonics raise the highest harmonic and refuse the same step
    more = replace(
        step(0.99 * edge),
        redefinition=replace(
            paper_design.redefinition, harmonics=2 * paper_design.redefinition.harmonics
        ),
    )
    assert refused(more).field == "simulation.ts"


def test_a_run_shorter_than_one_period_is_refused(paper_design):
    period = 1.0 / paper_design.reference.frequency_hz

    def lasting(duration):
        sim = replace(paper_design.simulation, duration=duration)
        ref = replace(paper_design.reference, soft_start_periods=0.0)
        return replace(paper_design, simulation=sim, reference=ref)

    check_budget(lasting(1.01 * period))
    err = refused(lasting(0.99 * period))
    assert err.field == "simulation.duration" and "shorter than one period" in err.reason


def test_a_physical_value_on_its_range_passes_and_past_it_is_refused(paper_design):
    def amplitude(a):
        return replace(paper_design, reference=replace(paper_design.reference, amplitude=a))

    check_budget(amplitude(10.0))  # RANGES["amplitude"] = (0, 10) m
    err = refused(amplitude(10.001))
    assert err.field == "reference.amplitude" and "outside the range" in err.reason


def test_an_ill_conditioned_stiffness_matrix_is_refused_as_the_eigenvalues_say(paper_design):
    """k_x = 1e-3 N/m (inside RANGES, not zero) leaves an almost free x_t: the natural
    frequencies then span more than 1e5, checked here with scipy's eigh directly."""

    def w2_ratio(design):
        s = assemble(design)
        w2 = eigh(np.asarray(s.K), np.asarray(s.M), eigvals_only=True)
        return w2.min() / w2.max()

    soft = with_support(paper_design, "kx", 1e-3)
    held = with_support(paper_design, "kx", 1e2)
    assert w2_ratio(soft) < 1e-10 < w2_ratio(held)
    check_budget(held)
    err = refused(soft)
    assert err.field == "beam" and "span more than 1e5" in err.reason


def test_a_zero_spring_is_named_as_the_rigid_body_mode(paper_design):
    err = refused(with_support(paper_design, "kx", 0.0))
    assert err.field == "supports.kx.stiffness"
    assert "rigid-body mode" in err.reason and "lowest natural frequency" in err.reason


def test_the_budget_reads_its_limits_and_ranges_from_the_settings():
    """Each count's limit and each value's range is declared once, in its ``setting``."""
    from dataclasses import fields

    from workbench.solver.model.budget import RANGES
    from workbench.solver.model.structure import Beam, Support

    def md(cls, name):
        return next(f for f in fields(cls) if f.name == name).metadata

    assert LIMITS["beam.elements"] == md(Beam, "elements")["limit"] == 200
    assert RANGES["EI"] == md(Beam, "EI")["magnitude"] == (1e-2, 1e12)
    assert RANGES["support_stiffness"] == md(Support, "stiffness")["magnitude"]
    assert {"dsm.variables", "reference.harmonics.count", "redefinition.harmonics"} <= set(LIMITS)
