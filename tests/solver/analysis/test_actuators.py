"""Each actuator's stroke, peak force and mean power against its ratings
(``solver.analysis.actuators``), checked against hand computations and the energy balance."""

from dataclasses import replace

import numpy as np
import pytest

from workbench.solver.analysis.actuators import actuator_duty, actuator_duty_of_run


def test_a_harmonic_drive_against_a_hand_computation():
    """Two actuators on a 3-coordinate toy plant: x_t and y move too, so the force's power
    is f (cos(theta) x_t' + sin(theta) y' + s'), as column b of Eq. 24 says."""
    w, T = 2 * np.pi * 35.0, 1 / 35.0
    t = np.linspace(0.0, 4 * T, 40001)
    A = {"x": 1e-3, "y": 2e-3, "s1": 5e-3, "s2": 3e-3}
    z = np.column_stack(
        [
            A["x"] * np.sin(w * t),
            A["y"] * np.sin(w * t + 0.3),
            A["s1"] * np.sin(w * t - 0.2),
            A["s2"] * np.cos(w * t),
        ]
    )
    zd = np.column_stack(
        [
            A["x"] * w * np.cos(w * t),
            A["y"] * w * np.cos(w * t + 0.3),
            A["s1"] * w * np.cos(w * t - 0.2),
            -A["s2"] * w * np.sin(w * t),
        ]
    )
    F1, F2, ph1 = 2e3, 5e2, 0.7
    f = np.column_stack([F1 * np.sin(w * t + ph1), -F2 * np.sin(w * t)])
    th = 2 * np.pi - np.radians(20.0)
    B = np.array([[np.cos(th), 0.0], [np.sin(th), 0.0], [1.0, 0.0], [0.0, 1.0]])

    class Act:
        def __init__(self, name, max_force, max_stroke):
            self.name, self.max_force, self.max_stroke = name, max_force, max_stroke

    d1, d2 = actuator_duty(t, z, zd, f, B, [2, 3], T, [Act("a1", 4e3, 4e-3), Act("a2", None, None)])
    # mean of F sin(wt + a) * V cos(wt + b) over whole periods: F V sin(a - b) / 2
    hand1 = (
        F1 * A["x"] * w * np.cos(th) * np.sin(ph1) / 2
        + F1 * A["y"] * w * np.sin(th) * np.sin(ph1 - 0.3) / 2
        + F1 * A["s1"] * w * np.sin(ph1 + 0.2) / 2
    )
    hand2 = F2 * A["s2"] * w / 2  # -F2 sin(wt) times -A w sin(wt)
    assert d1.mean_power == pytest.approx(hand1, rel=1e-6)
    assert d2.mean_power == pytest.approx(hand2, rel=1e-6)
    assert d1.stroke == pytest.approx(A["s1"], rel=1e-6) and d2.stroke == pytest.approx(A["s2"])
    assert d1.peak_force == pytest.approx(F1, rel=1e-6) and d2.peak_force == pytest.approx(F2)
    # against the ratings: 5 mm of a 4 mm stroke, 2 kN of a 4 kN force; unrated: None
    assert d1.stroke_share == pytest.approx(1.25, rel=1e-6) and d1.force_share == pytest.approx(
        0.5, rel=1e-6
    )
    assert d2.stroke_share is None and d2.force_share is None
    doc = d1.as_dict()
    assert doc["actuator"] == "a1" and doc["max_force"] == 4e3 and doc["max_stroke"] == 4e-3


def test_the_mean_power_is_taken_over_the_last_period_only():
    """A start-up transient before the last period does not enter the mean power."""
    w, T = 2 * np.pi * 10.0, 0.1
    t = np.linspace(0.0, 0.5, 50001)
    ramp = np.where(t < 0.4, 0.0, 1.0)  # the drive runs in the last period only
    z = (1e-3 * np.sin(w * t))[:, None]
    zd = (1e-3 * w * np.cos(w * t))[:, None]
    f = (ramp * 10.0 * np.cos(w * t) + (1 - ramp) * 99.0)[:, None]
    (d,) = actuator_duty(t, z, zd, f, np.ones((1, 1)), [0], T)
    assert d.mean_power == pytest.approx(10.0 * 1e-3 * w / 2, rel=1e-3)
    assert d.peak_force == pytest.approx(99.0)  # the peak over the whole run


def test_bad_shapes_are_refused():
    t = np.linspace(0, 1, 11)
    with pytest.raises(ValueError, match="must match"):
        actuator_duty(
            t, np.zeros((11, 2)), np.zeros((10, 2)), np.zeros((11, 1)), np.ones((2, 1)), [0], 1.0
        )
    with pytest.raises(ValueError, match="one stroke row per force"):
        actuator_duty(
            t, np.zeros((11, 2)), np.zeros((11, 2)), np.zeros((11, 1)), np.ones((2, 1)), [0, 1], 1.0
        )


def test_the_paper_solve_balances_input_and_dissipated_power(paper_solve):
    """Over the steady last period the actuators' mean powers add up to the mean power the
    damping dissipates, z'^T C z' (the stored energy returns to its value: a periodic run)."""
    res = paper_solve
    duty = actuator_duty_of_run(res)
    assert [d.name for d in duty] == [a.name for a in res.design.actuators]
    sim, sys_ = res.simulation, res.system
    T = 1 / res.design.reference.frequency_hz
    k = sim.t >= sim.t[-1] - T
    diss = np.einsum("ti,ij,tj->t", sim.zdot[k], sys_.C, sim.zdot[k])
    mean_diss = np.trapezoid(diss, sim.t[k]) / (sim.t[k][-1] - sim.t[k][0])
    total = sum(d.mean_power for d in duty)
    assert total > 0 and total == pytest.approx(mean_diss, rel=1e-4)
    # stroke and peak force read from the run's own series
    for i, d in enumerate(duty):
        s = sim.z[:, sys_.index(f"s{i + 1}")]
        assert d.stroke == pytest.approx(np.abs(s).max(), rel=1e-12)
        assert d.peak_force == pytest.approx(res.metrics.forces[f"f{i + 1}"]["max"], rel=1e-9)


def test_the_ratings_come_from_the_model(paper_solve):
    """``max_force`` and ``max_stroke`` of each actuator (the model file's) are the ratings."""
    res = paper_solve
    acts = tuple(replace(a, max_force=2e5, max_stroke=1.5e-2) for a in res.design.actuators)
    design = replace(res.design, actuators=acts)
    duty = actuator_duty_of_run(replace(res, design=design))
    for d in duty:
        assert d.force_share == pytest.approx(d.peak_force / 2e5, rel=1e-12)
        assert d.stroke_share == pytest.approx(d.stroke / 1.5e-2, rel=1e-12)
    # the paper's middle actuator pushes past 200 kN, the outer ones stay below
    assert [d.force_share > 1 for d in duty] == [False, True, False]


def test_an_actuator_without_a_force_rating_is_rated_at_the_force_bound(paper_solve):
    """The model's force bound (the yardstick's actuator force limit) rates the actuators that
    have no rating of their own, and says so; without it they are not rated."""
    res = paper_solve
    bound = res.design.yardsticks.force_bound
    assert bound == 4.3e5  # the paper's model file: the largest force peak of Table 2
    first = replace(res.design.actuators[0], max_force=2e5)
    design = replace(res.design, actuators=(first, *res.design.actuators[1:]))
    duty = actuator_duty_of_run(replace(res, design=design))
    assert [(d.max_force, d.force_rated_by) for d in duty] == [
        (2e5, "actuator"),
        (bound, "force bound"),
        (bound, "force bound"),
    ]
    assert duty[1].force_share == pytest.approx(duty[1].peak_force / bound, rel=1e-12)
    unbounded = replace(design, yardsticks=replace(design.yardsticks, force_bound=None))
    duty = actuator_duty_of_run(replace(res, design=unbounded))
    assert [d.force_rated_by for d in duty] == ["actuator", None, None]
    assert duty[2].max_force is None and duty[2].force_share is None
