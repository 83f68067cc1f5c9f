"""The feeder's mechanics: the tray, its supports, the suspended actuators, the damping (Table 1).

The Euler-Bernoulli tray of Hermite elements, the grounded springs, the actuator masses on
their leaf springs with the throw angle theta_f = 2 pi - alpha_f, and Rayleigh damping
C = alpha M + beta K (Eq. 1, SPEC §1), each a frozen record checked on construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .schema import AT_LEAST_1, NONNEGATIVE, POSITIVE, DesignError, check_fields, setting

__all__ = ["Actuator", "Beam", "Damping", "Support", "coordinate_labels"]


def coordinate_labels(n_elements: int, n_actuators: int) -> tuple[str, ...]:
    """Labels of z in the SPEC §1 order: y1, phi1, ..., y_{Nb+1}, phi_{Nb+1}, xt, s1, ..."""
    labels: list[str] = []
    for i in range(1, n_elements + 2):
        labels += [f"y{i}", f"phi{i}"]
    labels.append("xt")
    labels += [f"s{i}" for i in range(1, n_actuators + 1)]
    return tuple(labels)


@dataclass(frozen=True)
class Beam:
    """The tray: ``elements`` Hermite beam elements over ``length``."""

    elements: int = setting(
        type="integer",
        bounds=AT_LEAST_1,
        limit=200,
        label="Beam elements N_b",
        help="N_b Hermite beam elements of the tray",
    )
    length: float = setting(
        type="number",
        unit="m",
        bounds=POSITIVE,
        magnitude=(1e-3, 1e3),
        label="Tray length L",
        help="length L of the tray",
    )
    EI: float = setting(
        type="number",
        unit="N m²",
        bounds=POSITIVE,
        magnitude=(1e-2, 1e12),
        label="Bending stiffness EI",
        help="bending stiffness of the tray",
    )
    rhoA: float = setting(
        type="number",
        unit="kg/m",
        bounds=POSITIVE,
        magnitude=(1e-3, 1e6),
        label="Mass per length ρA",
        help="mass per unit length of the tray",
    )

    #: N_b + 1, the tray's nodes (derived at construction)
    nodes: int = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        check_fields(self, "beam")
        object.__setattr__(self, "nodes", self.elements + 1)


@dataclass(frozen=True)
class Support:
    """A grounded spring on ``y`` or ``phi`` of ``node``, or on ``x`` (x_t)."""

    name: str = setting(type="string", help="the support's name (a DSM variable's target)")
    direction: str = setting(
        choices=("y", "phi", "x"), help="the coordinate it acts on: y, phi of its node, or x_t"
    )
    stiffness: float = setting(
        type="number",
        unit="N/m or N m/rad",
        bounds=NONNEGATIVE,
        magnitude=(1e-3, 1e12),
        help="spring stiffness",
    )
    node: int | None = setting(
        None, type="integer", bounds=AT_LEAST_1, help="tray node (1-based); not for x"
    )

    def __post_init__(self):
        check_fields(self, f"supports.{self.name}")
        if self.direction != "x" and self.node is None:
            raise DesignError(f"supports.{self.name}.node", "required for a y or phi support")


@dataclass(frozen=True)
class Actuator:
    """A suspended actuator mass on a leaf spring, hanging from a tray node along
    theta_f = 2 pi - alpha_f (alpha_f = ``throw_angle_deg``)."""

    name: str = setting(type="string", help="the actuator's name")
    node: int = setting(type="integer", bounds=AT_LEAST_1, help="tray node it hangs from")
    mass: float = setting(
        type="number", unit="kg", bounds=POSITIVE, help="actuator mass m_a", magnitude=(1e-4, 1e6)
    )
    stiffness: float = setting(
        type="number",
        unit="N/m",
        bounds=NONNEGATIVE,
        magnitude=(1e-3, 1e12),
        help="leaf-spring stiffness k_a",
    )
    throw_angle_deg: float = setting(
        type="number", unit="deg", bounds="[0, 360)", help="throw angle alpha_f of the spring"
    )
    force_on: str = setting(
        "frame",
        choices=("frame", "tray"),
        help="how the force enters: frame (SPEC §1, Eq. 24: from the frame on the actuator "
        "mass) or tray (between tray and actuator mass: only the s row)",
    )
    # the drive's ratings, read against a run's peak force and stroke (analysis.actuators);
    # the paper gives none, so an actuator is not rated unless its model file says
    max_force: float | None = setting(
        None,
        type="number",
        unit="N",
        bounds="(0, inf)",
        label="Force rating",
        help="the actuator's rated peak force |f| (empty: not rated)",
    )
    max_stroke: float | None = setting(
        None,
        type="number",
        unit="m",
        bounds="(0, inf)",
        label="Stroke rating",
        help="the rated stroke: the largest |s|, the actuator mass's displacement relative to "
        "the tray along the spring, from rest (empty: not rated)",
    )

    #: direction of the leaf spring [rad]: theta_f = 2 pi - alpha_f (derived at construction)
    theta_f: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        check_fields(self, f"actuators.{self.name}")
        object.__setattr__(self, "theta_f", 2.0 * math.pi - math.radians(self.throw_angle_deg))


@dataclass(frozen=True)
class Damping:
    """Rayleigh damping C = alpha M + beta K."""

    alpha: float = setting(
        type="number",
        unit="1/s",
        bounds=NONNEGATIVE,
        magnitude=(0.0, 1e5),
        label="Rayleigh α",
        help="mass-proportional Rayleigh coefficient",
    )
    beta: float = setting(
        type="number",
        unit="s",
        bounds=NONNEGATIVE,
        magnitude=(0.0, 10.0),
        label="Rayleigh β",
        help="stiffness-proportional Rayleigh coefficient",
    )

    def __post_init__(self):
        check_fields(self, "damping")
