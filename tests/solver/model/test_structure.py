"""The tray, supports, actuators and damping: their own checks and derived figures."""

import math

import pytest

from workbench.solver.model.schema import DesignError
from workbench.solver.model.structure import Actuator, Beam, Damping, Support, coordinate_labels


def test_coordinate_labels_follow_the_spec_order():
    assert coordinate_labels(2, 2) == ("y1", "phi1", "y2", "phi2", "y3", "phi3", "xt", "s1", "s2")


def test_a_beam_has_one_node_more_than_elements_and_refuses_a_nonpositive_length():
    assert Beam(elements=5, length=0.5, EI=10.0, rhoA=1.0).nodes == 6
    with pytest.raises(DesignError, match=r"beam\.length: must be positive"):
        Beam(elements=5, length=0.0, EI=10.0, rhoA=1.0)


def test_the_leaf_spring_points_along_two_pi_minus_the_throw_angle():
    a = Actuator(name="a", node=1, mass=2.0, stiffness=1e4, throw_angle_deg=20.0)
    assert a.theta_f == pytest.approx(2 * math.pi - math.radians(20.0), rel=1e-15)
    with pytest.raises(DesignError, match=r"actuators\.a\.throw_angle_deg"):
        Actuator(name="a", node=1, mass=2.0, stiffness=1e4, throw_angle_deg=360.0)


def test_a_y_or_phi_support_needs_its_node_and_an_x_support_does_not():
    assert Support(name="kx", direction="x", stiffness=1.0).node is None
    with pytest.raises(DesignError, match=r"supports\.ky\.node: required"):
        Support(name="ky", direction="y", stiffness=1.0)


def test_damping_refuses_a_negative_coefficient():
    assert Damping(alpha=0.0, beta=1e-4).beta == 1e-4
    with pytest.raises(DesignError, match=r"damping\.alpha: must not be negative"):
        Damping(alpha=-1.0, beta=0.0)
