"""Immutable, validated description of a linear vibratory feeder (SPEC §1, §2, §5).

A :class:`FeederDesign` holds every quantity of the paper's model (Section "Dynamic
Model" and Table 1): the Euler-Bernoulli tray, its supports, the suspended actuators with
their leaf springs and throw angle, nodal lumped masses, Rayleigh damping, the outputs to
impose (Eq. 5), the coordinates of interest with their desired motion (Eq. 20), the DSM
design variables with bounds and Tikhonov weights (Eq. 21, Table 1), and the reference,
redefinition and simulation settings.

Values are checked on construction; a bad value raises :class:`DesignError` naming the
field, so that the model-file loader can add the file's line. Modified copies are made
with :meth:`FeederDesign.with_changes` and :meth:`FeederDesign.with_modification`, never
by mutation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

__all__ = [
    "Actuator",
    "Beam",
    "ConveyingSettings",
    "DSMSettings",
    "Damping",
    "DesignError",
    "DesignVariable",
    "FeederDesign",
    "RedefinitionSettings",
    "ReferenceSettings",
    "SimulationSettings",
    "Support",
    "coordinate_labels",
]


class DesignError(ValueError):
    """Invalid model input.  ``field`` is the dotted name of the offending field."""

    def __init__(self, field: str, reason: str):
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


def _finite(fieldname: str, value, *, positive=False, nonnegative=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DesignError(fieldname, f"expected a number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise DesignError(fieldname, "must be finite")
    if positive and not v > 0:
        raise DesignError(fieldname, f"must be positive, got {v:g}")
    if nonnegative and v < 0:
        raise DesignError(fieldname, f"must not be negative, got {v:g}")
    return v


def _integer(fieldname: str, value, *, minimum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise DesignError(fieldname, f"expected an integer, got {type(value).__name__}")
    if minimum is not None and value < minimum:
        raise DesignError(fieldname, f"must be at least {minimum}, got {value}")
    return int(value)


def _choice(fieldname: str, value, choices) -> str:
    if value not in choices:
        raise DesignError(
            fieldname, f"must be one of {', '.join(map(repr, choices))}, got {value!r}"
        )
    return value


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
    """The tray: ``elements`` Hermite beam elements over ``length`` [m].

    ``EI`` [N m^2] bending stiffness, ``rhoA`` [kg/m] mass per unit length.
    """

    elements: int
    length: float
    EI: float
    rhoA: float

    def __post_init__(self):
        _integer("beam.elements", self.elements, minimum=1)
        _finite("beam.length", self.length, positive=True)
        _finite("beam.EI", self.EI, positive=True)
        _finite("beam.rhoA", self.rhoA, positive=True)

    @property
    def nodes(self) -> int:
        return self.elements + 1


@dataclass(frozen=True)
class Support:
    """A grounded spring [N/m or N m/rad] on ``y`` or ``phi`` of ``node``, or on ``x`` (x_t)."""

    name: str
    direction: str
    stiffness: float
    node: int | None = None

    def __post_init__(self):
        _choice(f"supports.{self.name}.direction", self.direction, ("y", "phi", "x"))
        _finite(f"supports.{self.name}.stiffness", self.stiffness, nonnegative=True)
        if self.direction != "x":
            if self.node is None:
                raise DesignError(f"supports.{self.name}.node", "required for a y or phi support")
            _integer(f"supports.{self.name}.node", self.node, minimum=1)


@dataclass(frozen=True)
class Actuator:
    """A suspended actuator mass ``mass`` [kg] on a leaf spring ``stiffness`` [N/m].

    It hangs from tray ``node`` along theta_f = 2 pi - alpha_f, alpha_f = ``throw_angle_deg``.
    ``force_on`` says how the force enters: ``"frame"`` (SPEC §1, Eq. 24: from the frame on
    the actuator mass) or ``"tray"`` (between tray and actuator mass: only the s row).
    """

    name: str
    node: int
    mass: float
    stiffness: float
    throw_angle_deg: float
    force_on: str = "frame"

    def __post_init__(self):
        p = f"actuators.{self.name}"
        _integer(f"{p}.node", self.node, minimum=1)
        _finite(f"{p}.mass", self.mass, positive=True)
        _finite(f"{p}.stiffness", self.stiffness, nonnegative=True)
        a = _finite(f"{p}.throw_angle_deg", self.throw_angle_deg)
        if not 0.0 <= a < 360.0:
            raise DesignError(f"{p}.throw_angle_deg", f"must lie in [0, 360), got {a:g}")
        _choice(f"{p}.force_on", self.force_on, ("frame", "tray"))

    @property
    def theta_f(self) -> float:
        """Direction of the leaf spring [rad]: theta_f = 2 pi - alpha_f."""
        return 2.0 * math.pi - math.radians(self.throw_angle_deg)


@dataclass(frozen=True)
class Damping:
    """Rayleigh damping C = alpha M + beta K, alpha [1/s], beta [s]."""

    alpha: float
    beta: float

    def __post_init__(self):
        _finite("damping.alpha", self.alpha, nonnegative=True)
        _finite("damping.beta", self.beta, nonnegative=True)


REFERENCE_KINDS = ("rise-drop", "sine", "samples")
STATIC_CHOICES = ("imposed", "free")


@dataclass(frozen=True)
class ReferenceSettings:
    """Reference motion (SPEC §2).

    The shape h(t) (0 -> 1 -> 0 each period) is ``"rise-drop"`` (quintic rise over
    ``rise_fraction`` of the period, then quintic drop), ``"sine"`` (h = (1 - cos wt)/2)
    or ``"samples"`` (one period given as samples, spectrally differentiated).
    The desired motion of a coordinate is ``gain * h(t)``; ``desired`` maps labels to a
    gain spec: ``"vertical"`` = amplitude sin(pi - alpha), ``"horizontal"`` = amplitude
    cos(pi - alpha), ``"throw"`` = amplitude, ``"zero"``, or a number [m or rad].
    Labels not listed default by kind: y -> vertical, phi -> zero, xt -> horizontal.
    ``harmonics_count`` or ``harmonics_energy`` selects the dominant harmonics (Eq. 11).

    The static part (SPEC §2): h has a mean of about 1/2.  ``static = "imposed"`` commands
    it (the motion gain * h(t) from rest); ``static = "free"`` commands the zero-mean motion
    gain * (h(t) - mean h), which the DSM (Eq. 13 ff.) and a vibratory drive ignore anyway.
    ``soft_start_periods`` > 0 multiplies the motion by a smooth envelope w(t) going 0 -> 1
    over that many periods (the quintic 10u^3 - 15u^4 + 6u^5: w, w', w'' continuous, so the
    chain's eta, eta', eta'' stay continuous); 0 starts at full amplitude.
    """

    kind: str = "rise-drop"
    frequency_hz: float = 35.0
    rise_fraction: float = 0.4
    amplitude: float = 5e-3
    throw_angle_deg: float = 20.0
    samples_t: tuple[float, ...] = ()
    samples_h: tuple[float, ...] = ()
    samples_file: str = ""
    desired: Mapping[str, object] = field(default_factory=dict)
    harmonics_count: int | None = 3
    harmonics_energy: float | None = None
    static: str = "imposed"
    soft_start_periods: float = 0.0

    def __post_init__(self):
        _choice("reference.kind", self.kind, REFERENCE_KINDS)
        _choice("reference.static", self.static, STATIC_CHOICES)
        ns = _finite("reference.soft_start_periods", self.soft_start_periods, nonnegative=True)
        if ns > 1000:
            raise DesignError(
                "reference.soft_start_periods", f"must be at most 1000 periods, got {ns:g}"
            )
        _finite("reference.frequency_hz", self.frequency_hz, positive=True)
        r = _finite("reference.rise_fraction", self.rise_fraction)
        if not 0.0 < r < 1.0:
            raise DesignError(
                "reference.rise_fraction", f"must lie strictly between 0 and 1, got {r:g}"
            )
        _finite("reference.amplitude", self.amplitude, nonnegative=True)
        _finite("reference.throw_angle_deg", self.throw_angle_deg)
        if self.kind == "samples" and len(self.samples_h) < 4:
            raise DesignError(
                "reference.samples", "a sampled reference needs at least 4 samples per period"
            )
        if self.harmonics_count is not None:
            _integer("reference.harmonics.count", self.harmonics_count, minimum=1)
        if self.harmonics_energy is not None:
            e = _finite("reference.harmonics.energy", self.harmonics_energy)
            if not 0.0 < e <= 1.0:
                raise DesignError("reference.harmonics.energy", f"must lie in (0, 1], got {e:g}")
        if (self.harmonics_count is None) == (self.harmonics_energy is None):
            raise DesignError("reference.harmonics", "give exactly one of 'count' or 'energy'")
        for label, spec in self.desired.items():
            if isinstance(spec, str):
                _choice(
                    f"reference.desired.{label}", spec, ("vertical", "horizontal", "throw", "zero")
                )
            else:
                _finite(f"reference.desired.{label}", spec)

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
    """Output redefinition (Eqs. 8-9, SPEC §3 item 4).

    ``mode``: ``"auto"`` (redefine when the exact internal dynamics is singular or has a
    pole with real part > -sigma), ``"none"`` (exact inversion, refused when impossible) or
    ``"manual"`` (``matrix``: the N_A x N physical map of the fictitious output,
    eta~ = matrix @ z).  ``sigma`` [1/s]: every stabilized pole must have real part <=
    -sigma.  ``max_pole`` [rad/s]: bound on |pole| so the integration step can follow;
    None (the default): derived from ``simulation.ts`` and the integrator's stability region
    (``redefinition.integrator_pole_bound``: 0.9 x RK4's real-axis limit 2.785 / ts).  A set
    bound that no candidate meets is relaxed to the derived one, and the result says so.
    ``fallback``: what the automatic search does when no candidate reaches the margin:
    ``"collocated"`` (the default) takes the collocated fictitious output eta~ = B^T z, whose
    internal dynamics is the structure with the actuator coordinates held (symmetric,
    always regular, stable with any damping), driven by the exact periodic motion so that
    the real outputs are tracked exactly in steady state; ``"none"``: refuse.  With
    ``"collocated"`` that fallback is also taken when the search's candidate predicts a
    steady error RMS above ``steady_tolerance`` (a share, default 5 %) of an imposed
    output's desired RMS, or when the verification run of the search's candidate misses that
    over its last period (the fallback is kept when its last period is better), or misses
    ``run_tolerance`` (default 5 %) over the whole run under a soft start (kept when its
    whole run is better and its last period meets ``steady_tolerance``).
    ``allowed``: labels of the coordinates that may enter the fictitious output.
    ``harmonics``: how many harmonics of the reference the predicted error accounts for.
    ``force_weight``: weight of the forces' relative deviation from the exact periodic
    forces against the relative tracking error (keeps the forces free of content the
    tray cannot follow).  ``candidates``: how many admissible fictitious outputs (from
    different starts) the automatic search collects before a time-domain run from rest picks
    one; ``max_iterations``: L-BFGS-B iterations per start and penalty round.  Both trade
    time for the chance of a better start-up transient.  ``polish_iterations``: a last
    refinement of the chosen candidate with the start-up transient in the objective
    (kept only when the run from rest scores better; 0: none; moot with ``transient``).
    ``score_tolerance``: candidates whose run from rest tracks within (1 + this) of the best
    one's mean square error count as equally good; of those the one whose forces have the
    least mean square is taken (0: the best score alone decides).
    """

    mode: str = "auto"
    sigma: float = 30.0
    max_pole: float | None = None
    allowed: tuple[str, ...] | None = None
    matrix: tuple[tuple[float, ...], ...] | None = None
    harmonics: int = 12
    force_weight: float = 0.0
    min_damping: float = 0.3
    fast_pole: float | None = None
    max_force_gain: float | None = None
    transient: bool = False
    candidates: int = 2
    max_iterations: int = 150
    polish_iterations: int = 0
    score_tolerance: float = 0.25
    fallback: str = "collocated"
    steady_tolerance: float = 0.05
    run_tolerance: float = 0.05

    def __post_init__(self):
        _finite("redefinition.run_tolerance", self.run_tolerance, positive=True)
        _finite("redefinition.steady_tolerance", self.steady_tolerance, positive=True)
        _choice("redefinition.fallback", self.fallback, ("collocated", "none"))
        _integer("redefinition.polish_iterations", self.polish_iterations, minimum=0)
        _finite("redefinition.score_tolerance", self.score_tolerance, nonnegative=True)
        _integer("redefinition.candidates", self.candidates, minimum=1)
        _integer("redefinition.max_iterations", self.max_iterations, minimum=1)
        if not isinstance(self.transient, bool):
            raise DesignError(
                "redefinition.transient", f"expected true or false, got {self.transient!r}"
            )
        if self.max_force_gain is not None:
            _finite("redefinition.max_force_gain", self.max_force_gain, positive=True)
        d = _finite("redefinition.min_damping", self.min_damping, nonnegative=True)
        if d >= 1.0:
            raise DesignError("redefinition.min_damping", f"must be below 1, got {d:g}")
        if self.fast_pole is not None:
            _finite("redefinition.fast_pole", self.fast_pole, positive=True)
        _finite("redefinition.force_weight", self.force_weight, nonnegative=True)
        _choice("redefinition.mode", self.mode, ("auto", "none", "manual"))
        _finite("redefinition.sigma", self.sigma, nonnegative=True)
        if self.max_pole is not None:
            _finite("redefinition.max_pole", self.max_pole, positive=True)
        _integer("redefinition.harmonics", self.harmonics, minimum=1)
        if self.mode == "manual" and self.matrix is None:
            raise DesignError("redefinition.matrix", "required when mode = 'manual'")


@dataclass(frozen=True)
class SimulationSettings:
    """Verification simulation of Eq. 1: ``duration`` [s] from rest, step ``ts`` [s].

    ``integrator``: ``"rk4"`` (the paper's ODE4) or ``"exact"`` (exact discretization);
    ``hold``: how the sampled force is held between samples (``"foh"`` linear, ``"zoh"``).
    """

    duration: float = 0.3
    ts: float = 1e-5
    integrator: str = "rk4"
    hold: str = "foh"

    def __post_init__(self):
        d = _finite("simulation.duration", self.duration, positive=True)
        ts = _finite("simulation.ts", self.ts, positive=True)
        if ts >= d:
            raise DesignError(
                "simulation.ts", f"must be shorter than the duration ({d:g} s), got {ts:g}"
            )
        if d / ts > 5e7:
            raise DesignError(
                "simulation.ts", f"{d / ts:.3g} steps is more than the 5e7 this tool allows"
            )
        _choice("simulation.integrator", self.integrator, ("rk4", "exact"))
        _choice("simulation.hold", self.hold, ("foh", "zoh"))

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
    """One DSM design variable p_j (Table 1): a change added to a model parameter.

    ``kind`` and ``target`` name the parameter (actuator name, node number, support name;
    none for EI and rhoA); ``lower``/``upper`` bound the change; ``weight`` is its Tikhonov
    entry in Lambda (Eq. 21); ``paper`` is the paper's optimal change, for comparison.
    """

    name: str
    kind: str
    lower: float
    upper: float
    weight: float
    target: object = None
    paper: float | None = None

    def __post_init__(self):
        p = f"dsm.variables.{self.name}"
        _choice(f"{p}.kind", self.kind, VARIABLE_KINDS)
        lo = _finite(f"{p}.lower", self.lower)
        hi = _finite(f"{p}.upper", self.upper)
        if lo > hi:
            raise DesignError(f"{p}.lower", f"lower bound {lo:g} is above the upper bound {hi:g}")
        _finite(f"{p}.weight", self.weight, nonnegative=True)
        if self.paper is not None:
            _finite(f"{p}.paper", self.paper)


@dataclass(frozen=True)
class DSMSettings:
    """DSM problem settings (Eqs. 11-23): variables, harmonic weights Omega, z_f bounds.

    ``max_floor_ratio``: when set, the modified design's non-minimum-phase floor (the least
    imposed error any causal forces from rest leave, ``limits``) may be at most this multiple
    of the original's; the objective's optimum is then refined under that constraint.
    ``reduce_forces``: then, among the designs whose objective is within (1 + ``cost_slack``)
    of that optimum, take the one that needs the least drive force (the objective leaves the
    actuator masses almost free, and they set the forces).
    """

    variables: tuple[DesignVariable, ...] = ()
    omega: tuple[float, ...] = (1e5, 1e3, 1.0)
    unassigned_bound: float = 0.02
    homotopy_steps: int = 10
    objective: str = "eq21"
    max_floor_ratio: float | None = None
    reduce_forces: bool = False
    cost_slack: float = 1e-10

    def __post_init__(self):
        _choice("dsm.objective", self.objective, ("eq21", "uniformity"))
        if not isinstance(self.reduce_forces, bool):
            raise DesignError(
                "dsm.reduce_forces", f"expected true or false, got {self.reduce_forces!r}"
            )
        _finite("dsm.cost_slack", self.cost_slack, positive=True)
        if self.max_floor_ratio is not None:
            r = _finite("dsm.max_floor_ratio", self.max_floor_ratio, positive=True)
            if r < 1.0:
                raise DesignError(
                    "dsm.max_floor_ratio",
                    f"must be at least 1 (the original design itself has ratio 1), got {r:g}",
                )
        if not self.omega:
            raise DesignError("dsm.omega", "needs one weight per harmonic")
        for i, w in enumerate(self.omega):
            _finite(f"dsm.omega[{i}]", w, nonnegative=True)
        _finite("dsm.unassigned_bound", self.unassigned_bound, positive=True)
        _integer("dsm.homotopy_steps", self.homotopy_steps, minimum=1)
        names = [v.name for v in self.variables]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise DesignError("dsm.variables", f"duplicate variable name {sorted(dup)[0]!r}")


@dataclass(frozen=True)
class YardstickSettings:
    """Exact periodic inverse and best-uniformity forces (the yardsticks of the causal method).

    ``tolerance``: the reference's omitted harmonic tail, relative to its peak, that sets how
    many harmonics the forces carry; ``ramp_periods``: length of the smooth ramp-in from rest;
    ``force_penalty`` (mu, [m^2/N^2]) or ``force_rms_bound`` [N] limit the best-uniformity
    forces; ``rotation_length`` [m] weighs rotations as displacements (default: element length).

    The least-squares forces from rest (``optimal``): piecewise linear on knots every
    ``knot_spacing`` [s]; ``optimal_force_weight`` the Tikhonov weight of their mean square
    against that of the exact periodic inverse; ``output_tolerances`` (one per imposed output,
    m or rad; default all equal) weigh each output's error by 1/tolerance; ``force_bound`` [N]
    caps every force (default: no cap).
    """

    tolerance: float = 1e-7
    ramp_periods: float = 3.0
    force_penalty: float = 0.0
    force_rms_bound: float | None = None
    rotation_length: float | None = None
    knot_spacing: float = 1e-3
    optimal_force_weight: float = 1e-6
    output_tolerances: tuple[float, ...] | None = None
    force_bound: float | None = None

    def __post_init__(self):
        t = _finite("yardsticks.tolerance", self.tolerance, positive=True)
        if t >= 1:
            raise DesignError("yardsticks.tolerance", f"must be below 1, got {t:g}")
        _finite("yardsticks.ramp_periods", self.ramp_periods, positive=True)
        _finite("yardsticks.force_penalty", self.force_penalty, nonnegative=True)
        if self.force_rms_bound is not None:
            _finite("yardsticks.force_rms_bound", self.force_rms_bound, positive=True)
        if self.rotation_length is not None:
            _finite("yardsticks.rotation_length", self.rotation_length, positive=True)
        _finite("yardsticks.knot_spacing", self.knot_spacing, positive=True)
        _finite("yardsticks.optimal_force_weight", self.optimal_force_weight, nonnegative=True)
        if self.force_bound is not None:
            _finite("yardsticks.force_bound", self.force_bound, positive=True)
        if self.output_tolerances is not None:
            if isinstance(self.output_tolerances, (str, bytes)) or not hasattr(
                self.output_tolerances, "__len__"
            ):
                raise DesignError(
                    "yardsticks.output_tolerances",
                    f"expected a list of numbers, got {self.output_tolerances!r}",
                )
            object.__setattr__(
                self,
                "output_tolerances",
                tuple(
                    _finite(f"yardsticks.output_tolerances[{i + 1}]", v, positive=True)
                    for i, v in enumerate(self.output_tolerances)
                ),
            )


@dataclass(frozen=True)
class ConveyingSettings:
    """The conveyed parts (``conveying.py``): a point part on the tray surface at each node.

    ``mu_s``, ``mu_k``: static and kinetic Coulomb friction coefficients (mu_k <= mu_s);
    ``inclination_deg`` [deg]: the track's inclination, positive uphill in the conveying
    direction; ``restitution``: the share of the normal relative velocity a landing part
    keeps (0: it stays on the tray); ``gravity`` [m/s^2]; ``nodes``: the tray nodes
    (1-based) that carry a part (empty: every node); ``steady_periods``: the last so many
    reference periods of the run are the steady state the figures are taken over (as many
    whole periods as a shorter run has, or the whole run if shorter than a period);
    ``direction``: the conveying direction along the tray, ``"throw"`` (the horizontal sense
    of the throw when the tray rises, from the reference's desired motion), ``"+x"`` or
    ``"-x"``; ``event_tolerance`` [s]: how closely phase changes are located between samples;
    ``velocity_tolerance`` [m/s]: a relative velocity below it counts as zero (a rebound
    that small ends the bouncing); ``impact_friction``: a landing's Coulomb impulse
    (mu_k times the normal one) also acts on the sliding velocity; ``enabled``: compute the
    figures with every run.
    """

    enabled: bool = True
    mu_s: float = 0.3
    mu_k: float = 0.3
    inclination_deg: float = 0.0
    restitution: float = 0.0
    gravity: float = 9.80665
    nodes: tuple[int, ...] = ()
    steady_periods: int = 3
    direction: str = "throw"
    event_tolerance: float = 1e-8
    velocity_tolerance: float = 1e-6
    impact_friction: bool = True

    def __post_init__(self):
        if not isinstance(self.impact_friction, bool):
            raise DesignError(
                "conveying.impact_friction", f"expected true or false, got {self.impact_friction!r}"
            )
        if not isinstance(self.enabled, bool):
            raise DesignError("conveying.enabled", f"expected true or false, got {self.enabled!r}")
        ms = _finite("conveying.mu_s", self.mu_s, nonnegative=True)
        mk = _finite("conveying.mu_k", self.mu_k, nonnegative=True)
        if mk > ms:
            raise DesignError(
                "conveying.mu_k",
                f"the kinetic coefficient must not exceed the static one ({ms:g}), got {mk:g}",
            )
        inc = _finite("conveying.inclination_deg", self.inclination_deg)
        if not -90.0 < inc < 90.0:
            raise DesignError(
                "conveying.inclination_deg", f"must lie strictly between -90 and 90, got {inc:g}"
            )
        e = _finite("conveying.restitution", self.restitution, nonnegative=True)
        if e >= 1.0:
            raise DesignError("conveying.restitution", f"must be below 1, got {e:g}")
        _finite("conveying.gravity", self.gravity, positive=True)
        if isinstance(self.nodes, (str, bytes)) or not hasattr(self.nodes, "__iter__"):
            raise DesignError(
                "conveying.nodes", f"expected a list of node numbers, got {self.nodes!r}"
            )
        object.__setattr__(
            self,
            "nodes",
            tuple(
                _integer(f"conveying.nodes[{i}]", n, minimum=1) for i, n in enumerate(self.nodes)
            ),
        )
        if len(set(self.nodes)) != len(self.nodes):
            raise DesignError("conveying.nodes", "a node is listed twice")
        _integer("conveying.steady_periods", self.steady_periods, minimum=1)
        _choice("conveying.direction", self.direction, ("throw", "+x", "-x"))
        _finite("conveying.event_tolerance", self.event_tolerance, positive=True)
        _finite("conveying.velocity_tolerance", self.velocity_tolerance, positive=True)


@dataclass(frozen=True)
class FeederDesign:
    """A whole feeder: mechanics, outputs, coordinates of interest and settings.

    ``published_table2`` holds a publication's Table-2 figures for this feeder (row key ->
    (original, modified), in m, deg or N), shown beside the study's own; empty for a feeder
    nobody published."""

    name: str
    beam: Beam
    supports: tuple[Support, ...]
    actuators: tuple[Actuator, ...]
    damping: Damping
    outputs: tuple[str, ...]
    interest: tuple[str, ...]
    nodal_masses: tuple[float, ...] = ()
    reference: ReferenceSettings = field(default_factory=ReferenceSettings)
    redefinition: RedefinitionSettings = field(default_factory=RedefinitionSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    dsm: DSMSettings = field(default_factory=DSMSettings)
    yardsticks: YardstickSettings = field(default_factory=YardstickSettings)
    description: str = ""
    conveying: ConveyingSettings = field(default_factory=ConveyingSettings)
    published_table2: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self):
        for key, pair in self.published_table2.items():
            if isinstance(pair, (str, bytes)) or not hasattr(pair, "__len__") or len(pair) != 2:
                raise DesignError(f"published.table2.{key}", "expected [original, modified]")
            _finite(f"published.table2.{key}[1]", pair[0])
            _finite(f"published.table2.{key}[2]", pair[1])
        nodes = self.beam.nodes
        if not self.actuators:
            raise DesignError("actuators", "at least one actuator is needed")
        names = [a.name for a in self.actuators]
        if len(set(names)) != len(names):
            raise DesignError("actuators", "actuator names must be unique")
        for a in self.actuators:
            if a.node > nodes:
                raise DesignError(
                    f"actuators.{a.name}.node",
                    f"node {a.node} does not exist (the tray has {nodes} nodes)",
                )
        snames = [s.name for s in self.supports]
        if len(set(snames)) != len(snames):
            raise DesignError("supports", "support names must be unique")
        for s in self.supports:
            if s.node is not None and s.node > nodes:
                raise DesignError(
                    f"supports.{s.name}.node",
                    f"node {s.node} does not exist (the tray has {nodes} nodes)",
                )
        if self.nodal_masses:
            if len(self.nodal_masses) != nodes:
                raise DesignError(
                    "nodal_masses",
                    f"needs {nodes} values (one per node), got {len(self.nodal_masses)}",
                )
            for i, m in enumerate(self.nodal_masses):
                _finite(f"nodal_masses[{i + 1}]", m, nonnegative=True)
        else:
            object.__setattr__(self, "nodal_masses", (0.0,) * nodes)
        soft = self.reference.soft_start_periods / self.reference.frequency_hz
        period = 1.0 / self.reference.frequency_hz
        # (a run shorter than one period is refused on its own, by the budget check)
        if (
            soft > 0
            and self.simulation.duration >= period
            and soft + period > self.simulation.duration + 1e-12
        ):
            raise DesignError(
                "reference.soft_start_periods",
                f"the soft start ({soft:.4g} s) must end at least one period before the end of the simulated run "
                f"(simulation.duration = {self.simulation.duration:g} s)",
            )
        labels = self.labels
        if len(self.outputs) != len(self.actuators):
            raise DesignError(
                "outputs",
                f"needs as many outputs as actuators ({len(self.actuators)}), got {len(self.outputs)}",
            )
        for o in self.outputs:
            if o not in labels:
                raise DesignError(
                    "outputs", f"{o!r} names no coordinate (coordinates: {', '.join(labels)})"
                )
        if len(set(self.outputs)) != len(self.outputs):
            raise DesignError("outputs", "an output is listed twice")
        for c in self.interest:
            if c not in labels:
                raise DesignError(
                    "interest", f"{c!r} names no coordinate (coordinates: {', '.join(labels)})"
                )
        for label in self.reference.desired:
            if label not in labels:
                raise DesignError(f"reference.desired.{label}", "names no coordinate")
        for o in tuple(self.outputs) + tuple(self.interest):
            self.reference.gain(o)
        if self.redefinition.allowed is not None:
            for c in self.redefinition.allowed:
                if c not in labels:
                    raise DesignError("redefinition.allowed", f"{c!r} names no coordinate")
        if self.redefinition.matrix is not None:
            m = self.redefinition.matrix
            if len(m) != len(self.actuators) or any(len(r) != len(labels) for r in m):
                raise DesignError(
                    "redefinition.matrix", f"must be {len(self.actuators)} x {len(labels)}"
                )
        if len(self.dsm.omega) < 1:
            raise DesignError("dsm.omega", "needs at least one weight")
        tols = self.yardsticks.output_tolerances
        if tols is not None and len(tols) != len(self.outputs):
            raise DesignError(
                "yardsticks.output_tolerances",
                f"needs one value per imposed output ({len(self.outputs)}), got {len(tols)}",
            )
        for v in self.dsm.variables:
            self._check_variable(v)
        self._check_conveying()

    def _check_conveying(self) -> None:
        """The conveying settings against the tray and the run (``ConveyingSettings``)."""
        for i, n in enumerate(self.conveying.nodes):
            if n > self.beam.nodes:
                raise DesignError(
                    f"conveying.nodes[{i}]",
                    f"node {n} does not exist (the tray has {self.beam.nodes} nodes)",
                )

    def _check_variable(self, v: DesignVariable) -> None:
        p = f"dsm.variables.{v.name}.target"
        if v.kind in ("actuator_mass", "actuator_stiffness"):
            if v.target not in [a.name for a in self.actuators]:
                raise DesignError(p, f"{v.target!r} names no actuator")
            a = self.actuators[self.actuator_index(v.target)]
            base = a.mass if v.kind == "actuator_mass" else a.stiffness
            if v.kind == "actuator_mass" and base + v.lower <= 0:
                raise DesignError(
                    f"dsm.variables.{v.name}.lower", f"would make the mass of {a.name} non-positive"
                )
            if v.kind == "actuator_stiffness" and base + v.lower < 0:
                raise DesignError(
                    f"dsm.variables.{v.name}.lower",
                    f"would make the stiffness of {a.name} negative",
                )
        elif v.kind == "nodal_mass":
            if (
                isinstance(v.target, bool)
                or not isinstance(v.target, int)
                or not 1 <= v.target <= self.beam.nodes
            ):
                raise DesignError(p, f"{v.target!r} is not a tray node (1..{self.beam.nodes})")
            if self.nodal_masses[v.target - 1] + v.lower < 0:
                raise DesignError(
                    f"dsm.variables.{v.name}.lower", "would make a nodal mass negative"
                )
        elif v.kind == "support_stiffness":
            if v.target not in [s.name for s in self.supports]:
                raise DesignError(p, f"{v.target!r} names no support")
            s = next(s for s in self.supports if s.name == v.target)
            if s.stiffness + v.lower < 0:
                raise DesignError(
                    f"dsm.variables.{v.name}.lower",
                    f"would make the stiffness of {s.name} negative",
                )
        elif v.kind == "EI":
            if self.beam.EI + v.lower <= 0:
                raise DesignError(f"dsm.variables.{v.name}.lower", "would make EI non-positive")
        elif v.kind == "rhoA":
            if self.beam.rhoA + v.lower <= 0:
                raise DesignError(f"dsm.variables.{v.name}.lower", "would make rhoA non-positive")

    # ------------------------------------------------------------------ views
    @property
    def labels(self) -> tuple[str, ...]:
        """Coordinate labels of z (SPEC §1 order)."""
        return coordinate_labels(self.beam.elements, len(self.actuators))

    @property
    def n_dofs(self) -> int:
        return len(self.labels)

    def actuator_index(self, name: str) -> int:
        return [a.name for a in self.actuators].index(name)

    # -------------------------------------------------------------- modified copies
    def with_changes(self, **changes) -> FeederDesign:
        """A validated copy with some top-level fields replaced."""
        return replace(self, **changes)

    def with_floor_ratio(self, ratio: float | None) -> FeederDesign:
        """A copy whose DSM keeps the NMP floor within ``ratio`` x the original's (None: no bound)."""
        return replace(
            self, dsm=replace(self.dsm, max_floor_ratio=None if ratio is None else float(ratio))
        )

    def with_modification(self, p) -> FeederDesign:
        """The design after the DSM changes ``p`` (one per ``dsm.variables``, Eq. 22)."""
        variables = self.dsm.variables
        if len(p) != len(variables):
            raise DesignError("p", f"expected {len(variables)} design variables, got {len(p)}")
        acts = list(self.actuators)
        sups = list(self.supports)
        nodal = list(self.nodal_masses)
        beam = self.beam
        for v, dv in zip(variables, p, strict=False):
            dv = float(dv)
            if v.kind == "actuator_mass":
                i = self.actuator_index(v.target)
                acts[i] = replace(acts[i], mass=acts[i].mass + dv)
            elif v.kind == "actuator_stiffness":
                i = self.actuator_index(v.target)
                acts[i] = replace(acts[i], stiffness=acts[i].stiffness + dv)
            elif v.kind == "nodal_mass":
                nodal[v.target - 1] += dv
            elif v.kind == "support_stiffness":
                i = [s.name for s in sups].index(v.target)
                sups[i] = replace(sups[i], stiffness=sups[i].stiffness + dv)
            elif v.kind == "EI":
                beam = replace(beam, EI=beam.EI + dv)
            elif v.kind == "rhoA":
                beam = replace(beam, rhoA=beam.rhoA + dv)
        return replace(
            self, actuators=tuple(acts), supports=tuple(sups), nodal_masses=tuple(nodal), beam=beam
        )

    def parameter_value(self, v: DesignVariable) -> float:
        """Current value of the model parameter that variable ``v`` changes."""
        if v.kind == "actuator_mass":
            return self.actuators[self.actuator_index(v.target)].mass
        if v.kind == "actuator_stiffness":
            return self.actuators[self.actuator_index(v.target)].stiffness
        if v.kind == "nodal_mass":
            return self.nodal_masses[v.target - 1]
        if v.kind == "support_stiffness":
            return next(s for s in self.supports if s.name == v.target).stiffness
        if v.kind == "EI":
            return self.beam.EI
        return self.beam.rhoA
