"""solver/model/family.py: the generated feeders are reproducible, have the structure the module
promises, and are physically valid models of Eq. 1 whose imposed outputs the actuators can
impose (Gamma_A of Eq. 5 regular, checked against its closed form)."""

import math

import numpy as np
import pytest

from workbench.solver.inverse.partition import output_map, partition
from workbench.solver.model.assembly import assemble
from workbench.solver.model.budget import check_budget
from workbench.solver.model.family import random_feeder

SEEDS = range(40)


def test_the_same_seed_gives_the_same_feeder_and_another_seed_another():
    for seed in (0, 7, 19):
        assert random_feeder(seed) == random_feeder(seed)
    drawn = {repr(random_feeder(seed)) for seed in range(10)}
    assert len(drawn) == 10


@pytest.mark.parametrize("seed", SEEDS)
def test_a_feeder_has_the_promised_structure(seed):
    d = random_feeder(seed)
    nb, nodes = d.beam.elements, d.beam.nodes
    assert d.name == f"family-{seed}" and 4 <= nb <= 12 and nodes == nb + 1
    at = [a.node for a in d.actuators]
    assert 2 <= len(at) <= min(5, nb - 1)
    assert at == sorted(set(at)) and all(2 <= n <= nodes - 1 for n in at)
    assert len({a.throw_angle_deg for a in d.actuators}) == 1  # a common throw
    ys = {(s.direction, s.node) for s in d.supports if s.direction == "y"}
    assert {("y", 1), ("y", nodes)} <= ys
    assert [s.direction for s in d.supports].count("x") == 1
    # the paper's pattern: x_t and N_A - 1 actuator nodes' vertical motion
    assert d.outputs[-1] == "xt" and len(d.outputs) == len(at)
    assert all(o.startswith("y") and int(o[1:]) in at for o in d.outputs[:-1])
    every = {f"y{i}" for i in range(1, nodes + 1)} | {f"phi{i}" for i in range(1, nodes + 1)}
    assert set(d.interest) == every | {"xt"}
    ref = d.reference
    assert ref.kind == "rise-drop" and ref.static == "free" and ref.soft_start_periods == 3.0
    assert d.simulation.integrator == "exact"


def test_the_ranges_are_inclusive_and_honoured():
    for seed in range(5):
        d = random_feeder(seed, elements=(6, 6), actuators=(3, 3))
        assert d.beam.elements == 6 and len(d.actuators) == 3
    # actuators are capped at N_b - 1, the inner nodes
    counts = {
        len(random_feeder(seed, elements=(4, 4), actuators=(2, 5)).actuators) for seed in range(20)
    }
    assert counts == {2, 3}


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"elements": (4, 4), "actuators": (5, 5)}, "actuators"),
        ({"elements": (8, 6)}, "elements"),
        ({"actuators": (0, 3)}, "actuators"),
    ],
)
def test_impossible_ranges_are_refused_naming_the_argument(kw, field):
    with pytest.raises(ValueError, match=rf"^{field}: "):
        random_feeder(0, **kw)


@pytest.mark.parametrize("seed", SEEDS)
def test_a_feeder_is_a_valid_model_within_the_budget(seed):
    d = random_feeder(seed)
    check_budget(d)
    s = assemble(d)
    for X in (s.M, s.K):
        assert np.allclose(X, X.T)
        assert np.linalg.eigvalsh(X).min() > 0  # held by springs, no rigid-body mode


@pytest.mark.parametrize("seed", SEEDS)
def test_the_imposed_outputs_can_be_imposed(seed):
    """S B for eta = (y at N_A - 1 actuator nodes, x_t), forces from the frame (Eq. 24):
    rows y_n hold sin(theta_f) in their actuator's column only, the x_t row cos(theta_f) in
    every column, so |det S B| = |sin theta_f|^(N_A - 1) |cos theta_f|.  Since B = Q_A B_A,
    det(S B) = det(Gamma_A) det(B_A)."""
    d = random_feeder(seed)
    s = assemble(d)
    S = s.selection(d.outputs)
    SB = S @ np.asarray(s.B)
    th = d.actuators[0].theta_f
    na = len(d.actuators)
    closed = abs(math.sin(th)) ** (na - 1) * abs(math.cos(th))
    assert abs(np.linalg.det(SB)) == pytest.approx(closed, rel=1e-9)
    part = partition(s)
    gamma_a = output_map(part, S).Gamma_A
    assert abs(np.linalg.det(gamma_a) * np.linalg.det(part.B_A)) == pytest.approx(closed, 1e-9)


@pytest.mark.parametrize("seed", range(10))
def test_the_dsm_bounds_are_relative_to_the_drawn_values(seed):
    d = random_feeder(seed)
    mass = {a.name: a.mass for a in d.actuators}
    leaf = {a.name: a.stiffness for a in d.actuators}
    support = {s.name: s for s in d.supports}
    kinds = {v.kind for v in d.dsm.variables}
    assert kinds == {"actuator_mass", "nodal_mass", "actuator_stiffness", "support_stiffness"}
    for v in d.dsm.variables:
        if v.kind == "actuator_mass":
            assert (v.lower, v.upper) == pytest.approx(
                (-0.2 * mass[v.target], 0.2 * mass[v.target])
            )
        elif v.kind == "actuator_stiffness":
            assert (v.lower, v.upper) == pytest.approx((-0.5 * leaf[v.target], leaf[v.target]))
        elif v.kind == "support_stiffness":
            k = support[v.target].stiffness
            assert v.lower == pytest.approx(-0.5 * k)
            assert v.upper == pytest.approx(3 * k if support[v.target].direction == "x" else k)
        # no bound takes a parameter below zero
        assert d.parameter_value(v) + v.lower >= 0
