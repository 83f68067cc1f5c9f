"""Immutable, validated description of a linear vibratory feeder (SPEC §1, §2, §5).

A :class:`FeederDesign` holds every quantity of the paper's model (Section "Dynamic
Model" and Table 1): the Euler-Bernoulli tray, its supports, the suspended actuators with
their leaf springs and throw angle, nodal lumped masses, Rayleigh damping, the outputs to
impose (Eq. 5), the coordinates of interest with their desired motion (Eq. 20), the DSM
design variables with bounds and Tikhonov weights (Eq. 21, Table 1), and the reference,
redefinition and simulation settings.

Each field of a settings class is defined once, by :func:`setting`: its type, default,
unit, bounds or choices, label and help.  The model file's schema, reader and writer
(``modelfile``), its reference (``docs/model-file.md``) and the dashboard's state and
widgets (``app.state``, ``app.dashboard``) are derived from these definitions.

Values are checked on construction, generically from the definitions (:func:`check_fields`)
and by hand across fields; a bad value raises :class:`DesignError` naming the field, so that
the model-file loader can add the file's line. Modified copies are made
with :meth:`FeederDesign.with_changes` and :meth:`FeederDesign.with_modification`, never
by mutation.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields, replace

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
    "SETTINGS_TABLES",
    "Support",
    "TABLES",
    "check_fields",
    "check_value",
    "coordinate_labels",
    "field_default",
    "field_key",
    "setting",
    "settings_fields",
]


class DesignError(ValueError):
    """Invalid model input.  ``field`` is the dotted name of the offending field."""

    def __init__(self, field: str, reason: str):
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


# ---------------------------------------------------------------- field definitions
#: the value types a setting can have (``setting(type=...)``), with their wording
TYPES = {
    "number": "number",
    "integer": "integer",
    "bool": "true or false",
    "string": "string",
    "choice": "one of the choices",
    "numbers": "list of numbers",
    "integers": "list of integers",
    "strings": "list of strings",
    "matrix": "list of rows of numbers",
    "mapping": "table: label -> choice or number",
    "records": "array of tables",
    "name-or-node": "string or integer",
}


def _interval(text: str) -> tuple[float, float, bool, bool]:
    """``"(0, 1]"`` -> (0.0, 1.0, lower open, upper open)."""
    lo, hi = (x.strip() for x in text.strip()[1:-1].split(","))
    return float(lo), float(hi), text.strip()[0] == "(", text.strip()[-1] == ")"


def setting(
    default=MISSING,
    *,
    type: str | None = None,
    unit: str | None = None,
    bounds: str | None = None,
    choices: tuple[str, ...] | None = None,
    label: str = "",
    help: str = "",
    ui: str | None = None,
    attr: str | None = None,
    key: str | None = None,
    one_of: str | None = None,
    write: str = "changed",
    file: bool = True,
    index_from: int = 0,
    record: type | None = None,
    optional: bool | None = None,
):
    """A dataclass field with its whole definition in ``metadata`` (the one place it is made).

    ``type`` (one of :data:`TYPES`; found from the default when it says), ``unit``,
    ``bounds`` (an interval, ``"(0, inf)"``: positive, ``"[0, 1)"``, ...: a number's value or
    each entry of a list; an integer's least value), ``choices``, ``label`` and ``help``
    (the dashboard's and the model-file reference's wording).  The model file: ``key`` the
    spelling in its table (``"harmonics.count"``: a sub-table), ``one_of`` a group of
    alternatives (giving one makes the others None), ``write`` ``"always"`` when absence
    means something else than the default, ``file=False`` not in the file (derived),
    ``index_from`` the first index in an entry's error name, ``optional`` None allowed (by
    default when the default is None).  The dashboard: ``ui``
    ``"sidebar"`` (a widget of the sidebar) or ``"state"`` (edited by the state, with a
    widget of its own), ``attr`` the state's attribute (default: the field's name).
    Generic checks (type, finite, bounds, choice, None when optional) are made from this by
    :func:`check_fields`; only cross-field checks are written by hand."""
    if type is None:
        if choices is not None:
            type = "choice"
        elif isinstance(default, bool):
            type = "bool"
        elif isinstance(default, int):
            type = "integer"
        elif isinstance(default, float):
            type = "number"
        elif isinstance(default, str):
            type = "string"
        else:
            raise TypeError(f"setting({default!r}): give its type")
    if type not in TYPES:
        raise TypeError(f"unknown setting type {type!r}")
    md = {
        "type": type,
        "unit": unit,
        "bounds": bounds,
        "interval": _interval(bounds) if bounds else None,
        "choices": tuple(choices) if choices else None,
        "optional": default is None if optional is None else optional,
        "label": label,
        "help": " ".join(help.split()),
        "ui": ui,
        "attr": attr,
        "key": key,
        "one_of": one_of,
        "write": write,
        "file": file,
        "index_from": index_from,
        "record": record,
    }
    if isinstance(default, (dict, list)):
        kind = dict if isinstance(default, dict) else tuple
        return field(default_factory=kind, metadata=md)
    return field(default=default, metadata=md)


def settings_fields(cls) -> list:
    """The dataclass fields of ``cls`` that carry a :func:`setting` definition."""
    return [f for f in fields(cls) if "type" in f.metadata]


def field_key(f) -> str:
    """The field's spelling in its model-file table (and in its error names)."""
    return f.metadata["key"] or f.name


def field_default(f):
    """The default value of a dataclass field."""
    return (
        f.default_factory()
        if f.default is MISSING and f.default_factory is not MISSING
        else (f.default)
    )


def _number(name: str, value, md) -> float:
    v = _finite(name, value)
    if md["interval"]:
        lo, hi, lo_open, hi_open = md["interval"]
        low = v <= lo if lo_open else v < lo
        high = v >= hi if hi_open else v > hi
        if low or high:
            if low:
                reason = {
                    (0.0, True): "must be positive",
                    (0.0, False): "must not be negative",
                }.get((lo, lo_open), f"must be {'above' if lo_open else 'at least'} {lo:g}")
            else:
                reason = f"must be {'below' if hi_open else 'at most'} {hi:g}"
            if math.isfinite(lo) and math.isfinite(hi):
                reason += f" (range {md['bounds']})"
            raise DesignError(name, f"{reason}, got {v:g}")
    return v


def _integral(name: str, value, md) -> int:
    v = _integer(name, value, minimum=int(md["interval"][0]) if md["interval"] else None)
    if md["interval"] and v > md["interval"][1]:
        raise DesignError(name, f"must be at most {md['interval'][1]:g}, got {v}")
    return v


def _sequence(name: str, value, what: str) -> tuple:
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__iter__"):
        raise DesignError(name, f"expected a list of {what}, got {value!r}")
    return tuple(value)


def check_value(name: str, value, md):
    """``value`` checked against definition ``md`` (a field's metadata); returns it, a list
    made a tuple.  Raises :class:`DesignError` naming ``name``."""
    t = md["type"]
    if value is None and md["optional"]:
        return None
    first = md["index_from"]
    if t == "number":
        _number(name, value, md)
    elif t == "integer":
        _integral(name, value, md)
    elif t == "bool":
        if not isinstance(value, bool):
            raise DesignError(name, f"expected true or false, got {value!r}")
    elif t == "string":
        if not isinstance(value, str):
            raise DesignError(name, f"expected a string, got {_tname(value)}")
    elif t == "choice":
        _choice(name, value, md["choices"])
    elif t == "name-or-node":
        if isinstance(value, bool) or not isinstance(value, (str, int)):
            raise DesignError(name, f"expected a string or an integer, got {_tname(value)}")
    elif t in ("numbers", "integers", "strings"):
        value = _sequence(name, value, t)
        one = {"numbers": _number, "integers": _integral}.get(t)
        for i, v in enumerate(value):
            if one is not None:
                one(f"{name}[{i + first}]", v, md)
            elif not isinstance(v, str):
                raise DesignError(f"{name}[{i + first}]", f"expected a string, got {_tname(v)}")
    elif t == "matrix":
        rows = _sequence(name, value, "rows")
        value = tuple(_sequence(f"{name}[{i}]", r, "numbers") for i, r in enumerate(rows))
        for i, row in enumerate(value):
            for j, v in enumerate(row):
                _finite(f"{name}[{i}][{j}]", v)
    elif t == "mapping":
        if not isinstance(value, Mapping):
            raise DesignError(name, f"expected a table, got {_tname(value)}")
        for label, spec in value.items():
            if isinstance(spec, str) and md["choices"]:
                _choice(f"{name}.{label}", spec, md["choices"])
            else:
                _finite(f"{name}.{label}", spec)
    elif t == "records":
        value = _sequence(name, value, "tables")
        for i, v in enumerate(value):
            if not isinstance(v, md["record"]):
                raise DesignError(f"{name}[{i}]", f"expected a {md['record'].__name__}")
    return value


def check_fields(obj, prefix: str) -> None:
    """The generic checks of every :func:`setting` field of ``obj`` (errors named
    ``prefix.key``); a list is stored as a tuple."""
    for f in settings_fields(type(obj)):
        value = getattr(obj, f.name)
        checked = check_value(f"{prefix}.{field_key(f)}", value, f.metadata)
        if checked is not value and isinstance(checked, tuple):
            object.__setattr__(obj, f.name, checked)


def _tname(value) -> str:
    return type(value).__name__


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


POSITIVE, NONNEGATIVE, AT_LEAST_1 = "(0, inf)", "[0, inf)", "[1, inf)"


@dataclass(frozen=True)
class Beam:
    """The tray: ``elements`` Hermite beam elements over ``length``."""

    elements: int = setting(
        type="integer",
        bounds=AT_LEAST_1,
        label="Beam elements N_b",
        ui="sidebar",
        help="N_b Hermite beam elements of the tray",
    )
    length: float = setting(
        type="number",
        unit="m",
        bounds=POSITIVE,
        label="Tray length L",
        ui="sidebar",
        help="length L of the tray",
    )
    EI: float = setting(
        type="number",
        unit="N m²",
        bounds=POSITIVE,
        ui="sidebar",
        label="Bending stiffness EI",
        help="bending stiffness of the tray",
    )
    rhoA: float = setting(
        type="number",
        unit="kg/m",
        bounds=POSITIVE,
        ui="sidebar",
        label="Mass per length ρA",
        help="mass per unit length of the tray",
    )

    def __post_init__(self):
        check_fields(self, "beam")

    @property
    def nodes(self) -> int:
        return self.elements + 1


@dataclass(frozen=True)
class Support:
    """A grounded spring on ``y`` or ``phi`` of ``node``, or on ``x`` (x_t)."""

    name: str = setting(type="string", help="the support's name (a DSM variable's target)")
    direction: str = setting(
        choices=("y", "phi", "x"), help="the coordinate it acts on: y, phi of its node, or x_t"
    )
    stiffness: float = setting(
        type="number", unit="N/m or N m/rad", bounds=NONNEGATIVE, help="spring stiffness"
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
    mass: float = setting(type="number", unit="kg", bounds=POSITIVE, help="actuator mass m_a")
    stiffness: float = setting(
        type="number", unit="N/m", bounds=NONNEGATIVE, help="leaf-spring stiffness k_a"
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

    def __post_init__(self):
        check_fields(self, f"actuators.{self.name}")

    @property
    def theta_f(self) -> float:
        """Direction of the leaf spring [rad]: theta_f = 2 pi - alpha_f."""
        return 2.0 * math.pi - math.radians(self.throw_angle_deg)


@dataclass(frozen=True)
class Damping:
    """Rayleigh damping C = alpha M + beta K."""

    alpha: float = setting(
        type="number",
        unit="1/s",
        bounds=NONNEGATIVE,
        label="Rayleigh α",
        ui="sidebar",
        help="mass-proportional Rayleigh coefficient",
    )
    beta: float = setting(
        type="number",
        unit="s",
        bounds=NONNEGATIVE,
        label="Rayleigh β",
        ui="sidebar",
        help="stiffness-proportional Rayleigh coefficient",
    )

    def __post_init__(self):
        check_fields(self, "damping")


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
        ui="state",
        attr="ref_kind",
        help="the shape h(t): rise-drop (quintic rise over rise_fraction of the period, then "
        "quintic drop), sine (h = (1 - cos wt)/2) or samples (one period given as samples in "
        "samples_file, spectrally differentiated)",
    )
    frequency_hz: float = setting(
        35.0,
        unit="Hz",
        bounds=POSITIVE,
        label="Feed frequency 1/T_F",
        ui="sidebar",
        write="always",
        help="the feed frequency; a sampled reference without it takes its period from the samples",
    )
    rise_fraction: float = setting(
        0.4,
        unit="-",
        bounds="[0.01, 0.99]",
        label="Rise share of the period",
        ui="sidebar",
        help="share of the period the rise of a rise-drop shape takes",
    )
    amplitude: float = setting(
        5e-3,
        unit="m",
        bounds=NONNEGATIVE,
        label="Throw amplitude s_max",
        ui="sidebar",
        help="s_max: the motion's peak along the throw direction (an amplitude from rest, not "
        "peak-to-peak: the shape h goes 0 -> 1 -> 0)",
    )
    throw_angle_deg: float = setting(
        20.0,
        unit="deg",
        bounds="[-360, 360]",
        label="Throw angle of the motion α_f",
        ui="sidebar",
        attr="ref_throw_angle_deg",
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
        optional=True,
        key="harmonics.count",
        one_of="harmonics",
        label="Dominant harmonics N_H",
        ui="sidebar",
        attr="n_harmonics",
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
        ui="sidebar",
        attr="ref_static",
        help="h has a mean of about 1/2: imposed commands it (the motion gain * h(t) from "
        "rest); free commands the zero-mean motion gain * (h(t) - mean h), which the DSM "
        "(Eq. 13 ff.) and a vibratory drive ignore anyway (SPEC §2)",
    )
    soft_start_periods: float = setting(
        0.0,
        unit="periods",
        bounds="[0, 1000]",
        label="Soft start",
        ui="sidebar",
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
        ui="sidebar",
        attr="red_mode",
        help="auto (redefine when the exact internal dynamics is singular or has a pole with "
        "real part > -sigma), none (exact inversion, refused when impossible) or manual "
        "(matrix)",
    )
    sigma: float = setting(
        30.0,
        unit="1/s",
        bounds="[0, 1e5]",
        label="Stability margin σ",
        ui="sidebar",
        help="every stabilized pole must have real part <= -sigma",
    )
    max_pole: float | None = setting(
        None,
        type="number",
        unit="rad/s",
        bounds="[1, 1e15]",
        label="Bound on |pole|",
        ui="sidebar",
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
        label="Redefinition harmonics",
        ui="sidebar",
        attr="red_harmonics",
        help="how many harmonics of the reference the predicted error accounts for",
    )
    min_damping: float = setting(
        0.3,
        unit="-",
        bounds="[0, 1)",
        label="Least damping of fast poles",
        ui="sidebar",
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
        ui="sidebar",
        help="simulated time from rest",
    )
    ts: float = setting(
        1e-5,
        unit="s",
        bounds=POSITIVE,
        label="Time step Ts",
        ui="sidebar",
        help="integration and force sampling step",
    )
    integrator: str = setting(
        "rk4",
        choices=("rk4", "exact"),
        label="Integrator",
        ui="sidebar",
        help="rk4 (the paper's ODE4) or exact (exact discretization)",
    )
    hold: str = setting(
        "foh",
        choices=("foh", "zoh"),
        label="Force hold between steps",
        ui="sidebar",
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
        (), type="records", record=DesignVariable, help="the design variables (Table 1)"
    )
    omega: tuple[float, ...] = setting(
        (1e5, 1e3, 1.0),
        type="numbers",
        unit="-",
        bounds="[0, 1e12]",
        label="Omega: one weight per harmonic",
        ui="state",
        write="always",
        help="Omega: the weight of each harmonic's sub-problem; not given: weights that mean "
        "the same on any reference (solver.dsm.default_omega)",
    )
    unassigned_bound: float = setting(
        0.02, unit="m", bounds="(0, 10]", help="|z_f| bound on the unassigned amplitudes"
    )
    homotopy_steps: int = setting(10, bounds=AT_LEAST_1, help="steps of the homotopy")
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
        ui="sidebar",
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
        ui="sidebar",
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
#: every table with field definitions: name -> (class, an array of tables?)
TABLES = {
    "beam": (Beam, False),
    "supports": (Support, True),
    "actuators": (Actuator, True),
    "damping": (Damping, False),
    **{k: (c, False) for k, c in SETTINGS_TABLES.items()},
    "dsm.variables": (DesignVariable, True),
}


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
                f"the soft start ({soft:.4g} s) must end at least one period before the end "
                "of the simulated run "
                f"(simulation.duration = {self.simulation.duration:g} s)",
            )
        labels = self.labels
        if len(self.outputs) != len(self.actuators):
            raise DesignError(
                "outputs",
                f"needs as many outputs as actuators ({len(self.actuators)}), "
                f"got {len(self.outputs)}",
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
        """A copy whose DSM keeps the NMP floor within ``ratio`` x the original's (None: no
        bound)."""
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
        # Only values change: each changed record checked its own (``replace``) and the nodal
        # masses are checked here; what ``__post_init__`` checks of the whole (names, nodes,
        # outputs, settings) holds as it did.  The DSM's floor constraint asks for a modified
        # design at every step, and the whole check took most of that.
        for i, m in enumerate(nodal):
            _finite(f"nodal_masses[{i + 1}]", m, nonnegative=True)
        new = copy.copy(self)
        for name, value in (
            ("actuators", tuple(acts)),
            ("supports", tuple(sups)),
            ("nodal_masses", tuple(nodal)),
            ("beam", beam),
        ):
            object.__setattr__(new, name, value)
        return new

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
