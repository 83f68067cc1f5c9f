"""The method's settings: reference, redefinition, simulation, DSM, yardsticks and conveying.

The reference motion (SPEC §2, Eq. 11), the output redefinition (Eqs. 8-9), the verification
simulation of Eq. 1, the DSM problem with its design variables (Eqs. 11-23, Table 1), the
yardsticks and the conveyed parts, each a frozen record of :func:`~.schema.setting` fields.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from .schema import AT_LEAST_1, NONNEGATIVE, POSITIVE, DesignError, check_fields, setting

__all__ = [
    "ConveyingSettings",
    "DSMSettings",
    "DesignVariable",
    "RedefinitionSettings",
    "ReferenceSettings",
    "SETTINGS_TABLES",
    "SimulationSettings",
    "YardstickSettings",
]


REFERENCE_KINDS = ("rise-drop", "sine", "samples")
STATIC_CHOICES = ("imposed", "free")
GAIN_SPECS = ("vertical", "horizontal", "throw", "zero")


@dataclass(frozen=True)
class ReferenceSettings:
    """Reference motion (SPEC §2): the desired motion of a coordinate is ``gain * h(t)``,
    h going 0 -> 1 -> 0 each period; ``[reference.harmonics]`` selects the dominant
    harmonics (Eq. 11)."""

    kind: str = setting(
        "rise-drop",
        choices=REFERENCE_KINDS,
        label="Reference shape",
        help="the shape h(t): rise-drop (quintic rise over rise_fraction of the period, then "
        "quintic drop), sine (h = (1 - cos wt)/2) or samples (one period given as samples in "
        "samples_file, spectrally differentiated)",
    )
    frequency_hz: float = setting(
        35.0,
        unit="Hz",
        bounds=POSITIVE,
        magnitude=(1e-3, 1e4),
        label="Feed frequency 1/T_F",
        write="always",
        help="the feed frequency; a sampled reference without it takes its period from the samples",
    )
    rise_fraction: float = setting(
        0.4,
        unit="-",
        bounds="[0.01, 0.99]",
        label="Rise share of the period",
        help="share of the period the rise of a rise-drop shape takes",
    )
    amplitude: float = setting(
        5e-3,
        unit="m",
        bounds=NONNEGATIVE,
        magnitude=(1e-9, 10.0),
        label="Throw amplitude s_max",
        help="s_max: the motion's peak along the throw direction (an amplitude from rest, not "
        "peak-to-peak: the shape h goes 0 -> 1 -> 0)",
    )
    throw_angle_deg: float = setting(
        20.0,
        unit="deg",
        bounds="[-360, 360]",
        label="Throw angle of the motion α_f",
        help="throw angle alpha of the desired motion",
    )
    samples_t: tuple[float, ...] = setting(
        (), type="numbers", unit="s", file=False, help="sample times (from samples_file)"
    )
    samples_h: tuple[float, ...] = setting(
        (), type="numbers", unit="-", file=False, help="sampled h (from samples_file)"
    )
    samples_file: str = setting(
        "",
        help="a CSV with columns t,h: one closed period, uniformly spaced from t = 0 (the last "
        "row t = T repeats the first value); required with kind = samples; relative to the "
        "model file",
    )
    desired: Mapping[str, object] = setting(
        {},
        type="mapping",
        choices=GAIN_SPECS,
        unit="m or rad",
        help="coordinate label -> gain: vertical = amplitude sin(pi - alpha), horizontal = "
        "amplitude cos(pi - alpha), throw = amplitude, zero, or a number; a label not listed "
        "defaults by kind: y -> vertical, phi -> zero, xt -> horizontal",
    )
    harmonics_count: int | None = setting(
        3,
        type="integer",
        bounds=AT_LEAST_1,
        limit=100,
        optional=True,
        key="harmonics.count",
        one_of="harmonics",
        label="Dominant harmonics N_H",
        help="N_H dominant harmonics (Eq. 11); give count or energy",
    )
    harmonics_energy: float | None = setting(
        None,
        type="number",
        unit="-",
        bounds="(0, 1]",
        key="harmonics.energy",
        one_of="harmonics",
        help="the share of the reference's energy the dominant harmonics carry (instead of count)",
    )
    static: str = setting(
        "imposed",
        choices=STATIC_CHOICES,
        label="Static part of the motion",
        help="h has a mean of about 1/2: imposed commands it (the motion gain * h(t) from "
        "rest); free commands the zero-mean motion gain * (h(t) - mean h), which the DSM "
        "(Eq. 13 ff.) and a vibratory drive ignore anyway (SPEC §2)",
    )
    soft_start_periods: float = setting(
        0.0,
        unit="periods",
        bounds="[0, 1000]",
        label="Soft start",
        help="> 0: the motion is multiplied by a smooth envelope w(t) going 0 -> 1 over that "
        "many periods (the quintic 10u^3 - 15u^4 + 6u^5: w, w', w'' continuous, so the chain's "
        "eta, eta', eta'' stay continuous); 0 starts at full amplitude",
    )

    def __post_init__(self):
        check_fields(self, "reference")
        if self.kind == "samples" and len(self.samples_h) < 4:
            raise DesignError(
                "reference.samples", "a sampled reference needs at least 4 samples per period"
            )
        if (self.harmonics_count is None) == (self.harmonics_energy is None):
            raise DesignError("reference.harmonics", "give exactly one of 'count' or 'energy'")

    def gains(self, labels) -> tuple[float, ...]:
        """``gain`` of each of ``labels``."""
        return tuple(self.gain(lab) for lab in labels)

    def gain(self, label: str) -> float:
        """Gain of coordinate ``label``: its desired motion is gain * h(t)."""
        spec = self.desired.get(label)
        if spec is None:
            if label.startswith("phi"):
                spec = "zero"
            elif label.startswith("y"):
                spec = "vertical"
            elif label == "xt":
                spec = "horizontal"
            else:
                raise DesignError(
                    f"reference.desired.{label}",
                    "no default desired motion for this coordinate; give one",
                )
        if not isinstance(spec, str):
            return float(spec)
        a = math.radians(self.throw_angle_deg)
        return {
            "vertical": self.amplitude * math.sin(math.pi - a),
            "horizontal": self.amplitude * math.cos(math.pi - a),
            "throw": self.amplitude,
            "zero": 0.0,
        }[spec]


@dataclass(frozen=True)
class RedefinitionSettings:
    """Output redefinition (Eqs. 8-9, SPEC §3 item 4): when the exact internal dynamics is
    singular or too slow, a fictitious output eta~ = matrix @ z with a stable internal
    dynamics is imposed instead."""

    mode: str = setting(
        "auto",
        choices=("auto", "none", "manual"),
        label="Output redefinition",
        help="auto (redefine when the exact internal dynamics is singular or has a pole with "
        "real part > -sigma), none (exact inversion, refused when impossible) or manual "
        "(matrix)",
    )
    sigma: float = setting(
        30.0,
        unit="1/s",
        bounds="[0, 1e5]",
        label="Stability margin σ",
        help="every stabilized pole must have real part <= -sigma",
    )
    max_pole: float | None = setting(
        None,
        type="number",
        unit="rad/s",
        bounds="[1, 1e15]",
        label="Bound on |pole|",
        help="bound on |pole| so the integration step can follow; empty: derived from "
        "simulation.ts and the integrator's stability region (0.9 x RK4's real-axis limit "
        "2.785 / ts); a set bound the assignment cannot meet is relaxed to the derived one, and "
        "the result says so",
    )
    matrix: tuple[tuple[float, ...], ...] | None = setting(
        None,
        type="matrix",
        help="mode = manual: the N_A x N physical map of the fictitious output, eta~ = matrix z",
    )
    harmonics: int = setting(
        12,
        bounds=AT_LEAST_1,
        limit=500,
        label="Redefinition harmonics",
        help="how many harmonics of the reference the predicted error accounts for",
    )
    min_damping: float = setting(
        0.3,
        unit="-",
        bounds="[0, 1)",
        label="Least damping of fast poles",
        help="least damping ratio of the poles faster than fast_pole",
    )
    fast_pole: float | None = setting(
        None,
        type="number",
        unit="rad/s",
        bounds="[1, 1e15]",
        help="poles faster than this need min_damping (empty: max_pole / 10)",
    )
    max_force_gain: float | None = setting(
        None,
        type="number",
        unit="kg",
        bounds="(0, 1e12]",
        help="bound on the fictitious output's high-frequency force gain (empty: 50 x the "
        "translating mass); the infinite zeros go to the fastest w that meets it",
    )
    ramp_periods: float = setting(
        0.4,
        unit="periods",
        bounds="[0.05, 20]",
        help="without a soft start, the exact periodic motion the assigned output follows is "
        "ramped in over this many periods (with one, the soft start's envelope is used)",
    )
    zero_spread: float = setting(
        2.0,
        unit="-",
        bounds="[1.01, 100]",
        help="ratio between the w (squared frequencies) a moved complex pair of zeros is "
        "assigned to: |w_0| and this times |w_0|",
    )
    fallback: str = setting(
        "collocated",
        choices=("collocated", "none"),
        help="what the automatic redefinition does when the zeros cannot be assigned within the "
        "limits: collocated takes eta~ = B^T z (its internal dynamics is the structure with the "
        "actuator coordinates held: always regular and stable), driven by the exact periodic "
        "motion; none refuses.  With collocated the fallback is also taken when the assigned "
        "output misses steady_tolerance (predicted or over the verification run's last period) or "
        "run_tolerance over a soft-started run",
    )
    steady_tolerance: float = setting(
        0.05,
        unit="-",
        bounds="(0, 100]",
        help="the steady error RMS, as a share of an imposed output's desired RMS, above which "
        "the collocated fallback is taken",
    )
    run_tolerance: float = setting(
        0.05,
        unit="-",
        bounds="(0, 100]",
        help="the same share over the whole run under a soft start",
    )

    def __post_init__(self):
        check_fields(self, "redefinition")
        if self.mode == "manual" and self.matrix is None:
            raise DesignError("redefinition.matrix", "required when mode = 'manual'")


@dataclass(frozen=True)
class SimulationSettings:
    """Verification simulation of Eq. 1 from rest."""

    duration: float = setting(
        0.3,
        unit="s",
        bounds=POSITIVE,
        label="Simulated time",
        help="simulated time from rest",
    )
    ts: float = setting(
        1e-5,
        unit="s",
        bounds=POSITIVE,
        magnitude=(1e-9, 1.0),
        label="Time step Ts",
        help="integration and force sampling step",
    )
    integrator: str = setting(
        "rk4",
        choices=("rk4", "exact"),
        label="Integrator",
        help="rk4 (the paper's ODE4) or exact (exact discretization)",
    )
    hold: str = setting(
        "foh",
        choices=("foh", "zoh"),
        label="Force hold between steps",
        help="how the sampled force is held between samples: foh linear, zoh constant",
    )

    def __post_init__(self):
        check_fields(self, "simulation")
        d, ts = float(self.duration), float(self.ts)
        if ts >= d:
            raise DesignError(
                "simulation.ts", f"must be shorter than the duration ({d:g} s), got {ts:g}"
            )
        if d / ts > 5e7:
            raise DesignError(
                "simulation.ts", f"{d / ts:.3g} steps is more than the 5e7 this tool allows"
            )

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.ts))


VARIABLE_KINDS = (
    "actuator_mass",
    "actuator_stiffness",
    "nodal_mass",
    "support_stiffness",
    "EI",
    "rhoA",
)


@dataclass(frozen=True)
class DesignVariable:
    """One DSM design variable p_j (Table 1): a change added to a model parameter."""

    name: str = setting(type="string", help="the variable's name")
    kind: str = setting(choices=VARIABLE_KINDS, help="the model parameter it changes")
    lower: float = setting(type="number", help="lower bound of the change (the parameter's unit)")
    upper: float = setting(type="number", help="upper bound of the change")
    weight: float = setting(
        type="number", bounds="[0, 1e12]", help="its Tikhonov entry in Lambda (Eq. 21)"
    )
    target: object = setting(
        None,
        type="name-or-node",
        help="actuator name, node number or support name (none for EI and rhoA)",
    )
    paper: float | None = setting(
        None, type="number", help="the paper's optimal change, for comparison"
    )

    def __post_init__(self):
        p = f"dsm.variables.{self.name}"
        check_fields(self, p)
        if self.lower > self.upper:
            raise DesignError(
                f"{p}.lower", f"lower bound {self.lower:g} is above the upper bound {self.upper:g}"
            )


@dataclass(frozen=True)
class DSMSettings:
    """DSM problem settings (Eqs. 11-23): variables, harmonic weights Omega, z_f bounds."""

    variables: tuple[DesignVariable, ...] = setting(
        (),
        type="records",
        record=DesignVariable,
        limit=200,
        help="the design variables (Table 1)",
    )
    omega: tuple[float, ...] = setting(
        (1e5, 1e3, 1.0),
        type="numbers",
        unit="-",
        bounds="[0, 1e12]",
        label="Omega: one weight per harmonic",
        write="always",
        help="Omega: the weight of each harmonic's sub-problem; not given: weights that mean "
        "the same on any reference (solver.dsm.problem.default_omega)",
    )
    unassigned_bound: float = setting(
        0.02, unit="m", bounds="(0, 10]", help="|z_f| bound on the unassigned amplitudes"
    )
    homotopy_steps: int = setting(10, bounds=AT_LEAST_1, limit=1000, help="steps of the homotopy")
    objective: str = setting(
        "eq21",
        choices=("eq21", "uniformity"),
        help="eq21: Eq. 21 by homotopy; uniformity: p minimises the residual the "
        "best-uniformity forces leave (started from Eq. 21's optimum and from p = 0)",
    )
    max_floor_ratio: float | None = setting(
        None,
        type="number",
        bounds="[1, 1e6]",
        label="Max floor ratio",
        help="when set, the modified design's non-minimum-phase floor (the least imposed error "
        "any causal forces from rest leave, limits) may be at most this multiple of the "
        "original's; the optimum is then refined under that constraint (empty: no bound)",
    )
    reduce_forces: bool = setting(
        False,
        help="then, among the designs whose objective is within (1 + cost_slack) of that "
        "optimum, take the one that needs the least drive force",
    )
    cost_slack: float = setting(
        1e-10, unit="-", bounds="(0, 1]", help="the objective's slack for reduce_forces"
    )

    def __post_init__(self):
        check_fields(self, "dsm")
        if not self.omega:
            raise DesignError("dsm.omega", "needs one weight per harmonic")
        names = [v.name for v in self.variables]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise DesignError("dsm.variables", f"duplicate variable name {sorted(dup)[0]!r}")


@dataclass(frozen=True)
class YardstickSettings:
    """Exact periodic inverse, best-uniformity forces and the least-squares forces from rest
    (``optimal``): the yardsticks of the causal method."""

    tolerance: float = setting(
        1e-7,
        unit="-",
        bounds="(0, 1)",
        help="the reference's omitted harmonic tail, relative to its peak, that sets how many "
        "harmonics the forces carry",
    )
    ramp_periods: float = setting(
        3.0, unit="periods", bounds="(0, 1000]", help="length of the smooth ramp-in from rest"
    )
    force_penalty: float = setting(
        0.0,
        unit="m²/N²",
        bounds="[0, 1e12]",
        help="mu: limits the best-uniformity forces",
    )
    force_rms_bound: float | None = setting(
        None,
        type="number",
        unit="N",
        bounds="(0, 1e9]",
        help="bound on the best-uniformity forces' RMS (empty: none)",
    )
    rotation_length: float | None = setting(
        None,
        type="number",
        unit="m",
        bounds="(0, 1000]",
        help="weighs rotations as displacements (empty: the element length)",
    )
    knot_spacing: float = setting(
        1e-3,
        unit="s",
        bounds=POSITIVE,
        help="the least-squares forces from rest are piecewise linear on knots this far apart",
    )
    optimal_force_weight: float = setting(
        1e-6,
        unit="-",
        bounds="[0, 1e12]",
        help="Tikhonov weight of their mean square against that of the exact periodic inverse",
    )
    output_tolerances: tuple[float, ...] | None = setting(
        None,
        type="numbers",
        unit="m or rad",
        bounds="(0, 10]",
        index_from=1,
        help="one per imposed output: each output's error is weighed by 1/tolerance (empty: "
        "all equal)",
    )
    force_bound: float | None = setting(
        None,
        type="number",
        unit="N",
        bounds="(0, 1e9]",
        label="Force bound",
        help="the actuators' force limit for the least-squares forces from rest (empty: none)",
    )

    def __post_init__(self):
        check_fields(self, "yardsticks")


@dataclass(frozen=True)
class ConveyingSettings:
    """The conveyed parts (``conveying.py``): a point part on the tray surface at each node."""

    enabled: bool = setting(True, help="compute the conveying figures with every run")
    mu_s: float = setting(
        0.3, unit="-", bounds="[0, 10]", help="static Coulomb friction coefficient"
    )
    mu_k: float = setting(
        0.3,
        unit="-",
        bounds="[0, 10]",
        help="kinetic Coulomb friction coefficient (at most mu_s)",
    )
    inclination_deg: float = setting(
        0.0,
        unit="deg",
        bounds="(-90, 90)",
        help="the track's inclination, positive uphill in the conveying direction",
    )
    restitution: float = setting(
        0.0,
        unit="-",
        bounds="[0, 1)",
        help="the share of the normal relative velocity a landing part keeps (0: it stays on "
        "the tray)",
    )
    gravity: float = setting(9.80665, unit="m/s²", bounds="(0, 1000]", help="gravity")
    nodes: tuple[int, ...] = setting(
        (),
        type="integers",
        bounds=AT_LEAST_1,
        help="the tray nodes (1-based) that carry a part (empty: every node)",
    )
    steady_periods: int = setting(
        3,
        bounds="[1, 10000]",
        help="the last so many reference periods of the run are the steady state the figures "
        "are taken over (as many whole periods as a shorter run has, or the whole run if "
        "shorter than a period)",
    )
    direction: str = setting(
        "throw",
        choices=("throw", "+x", "-x"),
        help="the conveying direction along the tray: throw (the horizontal sense of the throw "
        "when the tray rises, from the reference's desired motion), +x or -x",
    )
    event_tolerance: float = setting(
        1e-8,
        unit="s",
        bounds="(0, 1]",
        help="how closely phase changes are located between samples",
    )
    velocity_tolerance: float = setting(
        1e-6,
        unit="m/s",
        bounds="(0, 1000]",
        help="a relative velocity below it counts as zero (a rebound that small ends the bouncing)",
    )
    impact_friction: bool = setting(
        True,
        help="a landing's Coulomb impulse (mu_k times the normal one) also acts on the sliding "
        "velocity",
    )

    def __post_init__(self):
        check_fields(self, "conveying")
        if self.mu_k > self.mu_s:
            raise DesignError(
                "conveying.mu_k",
                f"the kinetic coefficient must not exceed the static one ({self.mu_s:g}), "
                f"got {self.mu_k:g}",
            )
        if len(set(self.nodes)) != len(self.nodes):
            raise DesignError("conveying.nodes", "a node is listed twice")


#: the settings tables of a model file: table name -> class (the field ``FeederDesign.<name>``)
SETTINGS_TABLES = {
    "reference": ReferenceSettings,
    "redefinition": RedefinitionSettings,
    "simulation": SimulationSettings,
    "dsm": DSMSettings,
    "yardsticks": YardstickSettings,
    "conveying": ConveyingSettings,
}
