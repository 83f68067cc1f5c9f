"""The method's settings: the desired motion's gains and the checks across fields."""

import math

import pytest

from workbench.solver.model.schema import DesignError
from workbench.solver.model.settings import (
    ConveyingSettings,
    DesignVariable,
    DSMSettings,
    RedefinitionSettings,
    ReferenceSettings,
    SimulationSettings,
)


def test_the_gains_of_the_desired_motion_by_kind_and_by_label():
    ref = ReferenceSettings(amplitude=2e-3, throw_angle_deg=30.0, desired={"y2": "zero", "s1": 1.5})
    a = math.radians(30.0)
    assert ref.gain("y1") == pytest.approx(2e-3 * math.sin(math.pi - a), rel=1e-15)
    assert ref.gain("xt") == pytest.approx(2e-3 * math.cos(math.pi - a), rel=1e-15)
    assert ref.gain("phi3") == 0.0 and ref.gain("y2") == 0.0 and ref.gain("s1") == 1.5
    with pytest.raises(DesignError, match=r"reference\.desired\.s2: no default"):
        ref.gain("s2")


def test_the_harmonics_are_given_by_count_or_by_energy_not_both():
    assert ReferenceSettings(harmonics_count=None, harmonics_energy=0.99).harmonics_energy == 0.99
    with pytest.raises(DesignError, match="exactly one"):
        ReferenceSettings(harmonics_count=3, harmonics_energy=0.99)


def test_the_time_step_is_shorter_than_the_run_and_gives_its_steps():
    assert SimulationSettings(duration=0.2, ts=1e-4).steps == 2000
    with pytest.raises(DesignError, match=r"simulation\.ts: must be shorter than the duration"):
        SimulationSettings(duration=0.2, ts=0.2)


def test_a_manual_redefinition_needs_its_matrix():
    with pytest.raises(DesignError, match=r"redefinition\.matrix: required"):
        RedefinitionSettings(mode="manual")


def test_dsm_variables_have_ordered_bounds_and_unique_names():
    v = DesignVariable(
        name="m", kind="actuator_mass", lower=-1.0, upper=1.0, weight=1.0, target="a"
    )
    with pytest.raises(DesignError, match="duplicate variable name 'm'"):
        DSMSettings(variables=(v, v))
    with pytest.raises(DesignError, match=r"dsm\.variables\.m\.lower: lower bound 2 is above"):
        DesignVariable(name="m", kind="EI", lower=2.0, upper=1.0, weight=1.0)


def test_the_kinetic_friction_does_not_exceed_the_static_one():
    with pytest.raises(DesignError, match=r"conveying\.mu_k: the kinetic coefficient"):
        ConveyingSettings(mu_s=0.2, mu_k=0.3)
