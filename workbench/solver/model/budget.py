"""Work and memory budget of a design, checked before anything is allocated.

One function, :func:`check_budget`, is called by the model-file loader (so by every CLI
command, the dashboard's worker and a session's model), by the dashboard's validation of
an edit, and may be called by any other entry point.  It refuses, with a
:class:`~.schema.DesignError` naming the setting and the figure:

* counts above :data:`LIMITS` (each count setting's ``limit``: ``beam.elements``,
  ``redefinition.harmonics``, ``reference.harmonics.count``, ``dsm.homotopy_steps``, the
  number of DSM variables; and the optimal method's knots);
* a run whose time series would need more than :data:`MAX_SERIES_BYTES` (estimated as
  steps x (states + forces) x 8 bytes x :data:`SERIES_COPIES`: the simulated motion, the
  planned motion, the forces and the error histories of the two designs of a study, with
  room: a solve of the paper's feeder keeps about 12 such copies);
* physical values outside :data:`RANGES` (each setting's ``magnitude``; SI units: what a
  vibratory feeder can be, and what double precision can invert: EI, rhoA, masses,
  stiffnesses, damping, frequency, amplitude);
* meaningless runs: fewer than :data:`MIN_STEPS_PER_PERIOD` steps per period of the highest
  harmonic the run uses (``redefinition.harmonics`` or ``reference.harmonics.count`` times
  ``reference.frequency_hz``), a run shorter than one period, a desired motion that is zero on
  every imposed output, a ``sine`` reference asked for more than its one harmonic;
* a singular model: the mass matrix not positive definite, or a stiffness matrix (Eq. 1)
  with a rigid-body mode (a zero leaf or support stiffness that frees a coordinate) or with
  natural frequencies spanning more than 1e5 (w^2 ratio 1e-10): the inversion and the
  natural frequencies need K regular.

Imports numpy and scipy only (solver package rule); no I/O.
"""

from __future__ import annotations

import math

import numpy as np

from .design import TABLES, FeederDesign
from .schema import DesignError, field_key, settings_fields
from .settings import ReferenceSettings, SimulationSettings
from .structure import Actuator, Beam, Damping, Support

__all__ = [
    "LIMITS",
    "RANGES",
    "MAX_SERIES_BYTES",
    "MIN_STEPS_PER_PERIOD",
    "estimate",
    "check_budget",
    "check_count",
    "CLI_LIMITS",
    "EXPORT_MAX_SAMPLES",
    "check_cli_number",
    "check_export_samples",
    "max_workers",
]

#: largest accepted value of each count: the settings' own (``setting(limit=...)``), and two
#: counts that are no setting
LIMITS = {
    **{
        f"{table}.{field_key(f)}": f.metadata["limit"]
        for table, (cls, _) in TABLES.items()
        for f in settings_fields(cls)
        if f.metadata["limit"] is not None
    },
    # duration / yardsticks.knot_spacing, the optimal method's unknowns per force
    "yardsticks.knots": 20000,
    "tradeoff.ratios": 12,  # studies of one trade-off (each a DSM and four solves)
}
MAX_SERIES_BYTES = 4 * 2**30
SERIES_COPIES = 32
MIN_STEPS_PER_PERIOD = 10


def _magnitude(cls, name: str) -> tuple[float, float]:
    return next(f for f in settings_fields(cls) if f.name == name).metadata["magnitude"]


#: accepted (lowest, highest) magnitude of physical values [SI], read from the settings
#: (``setting(magnitude=...)``); stiffnesses and nodal masses may also be 0
RANGES = {
    "length": _magnitude(Beam, "length"),
    "EI": _magnitude(Beam, "EI"),
    "rhoA": _magnitude(Beam, "rhoA"),
    "mass": _magnitude(Actuator, "mass"),
    "stiffness": _magnitude(Actuator, "stiffness"),
    "support_stiffness": _magnitude(Support, "stiffness"),
    "alpha": _magnitude(Damping, "alpha"),
    "beta": _magnitude(Damping, "beta"),
    "frequency_hz": _magnitude(ReferenceSettings, "frequency_hz"),
    "amplitude": _magnitude(ReferenceSettings, "amplitude"),  # 0 is refused below
    "ts": _magnitude(SimulationSettings, "ts"),
}


#: (least, largest) accepted value of each command-line number, checked before any work; the
#: options' own names (``sweep.points``: the grid's size, the product of the --vary counts)
CLI_LIMITS = {
    "--rate": (1.0, 1e6),  # Hz: a drive's sample rate
    "--samples": (1, 100_000),  # robustness samples (about 10 ms each on one core)
    "--batch-size": (1, 100_000),
    "--tolerance": (0.0, 50.0),  # percent: beyond it most plants leave the model's ranges
    "--vary N": (1, 10_000),
    "sweep.points": (1, 10_000),  # each point is a solve or a study (0.1 s to 10 s)
    "--seed": (0, 2**32 - 1),  # numpy's seed range
    "--port": (0, 65535),  # 0: any free port
}
#: rows of a drive CSV (``export-forces``: rate x span), about 100 bytes a row
EXPORT_MAX_SAMPLES = 10_000_000
#: local Dask workers per core (each a process with its own copy of the problem)
WORKERS_PER_CORE = 4


def max_workers(cores: int | None) -> int:
    """The largest ``--workers`` accepted on a machine of ``cores`` cores."""
    return WORKERS_PER_CORE * max(1, cores or 1)


def check_cli_number(name: str, value, hi=None) -> None:
    """Refuse a command-line number outside :data:`CLI_LIMITS` (``hi``: another upper bound).

    Raises
    ------
    DesignError
        Naming the option, when ``value`` is not a finite number within its limits.
    """
    lo, top = CLI_LIMITS.get(name, (0, math.inf))
    top = top if hi is None else hi
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DesignError(name, f"expected a number, got {value!r}")
    if not math.isfinite(value):
        raise DesignError(name, f"must be a finite number, got {value!r}")
    shown = str(value) if isinstance(value, int) else f"{value:g}"
    if value < lo:
        raise DesignError(name, f"must be at least {lo:g}, got {shown}")
    if value > top:
        raise DesignError(name, f"must be at most {top:g}, got {shown}")


def check_export_samples(rate_hz: float, span_s: float) -> None:
    """Refuse a drive signal of more than :data:`EXPORT_MAX_SAMPLES` rows."""
    n = rate_hz * span_s
    if n > EXPORT_MAX_SAMPLES:
        raise DesignError(
            "--rate",
            f"{rate_hz:g} Hz over {span_s:.4g} s is {n:.3g} samples, more than the "
            f"{EXPORT_MAX_SAMPLES:.0e} a drive file may hold",
        )


#: largest |entry| of a manual fictitious output map (m per m, m per rad)
MAX_OUTPUT_MAP = 1e6


def _range(field: str, kind: str, value: float, *, zero_ok: bool = False) -> None:
    lo, hi = RANGES[kind]
    v = abs(float(value))
    if zero_ok and v == 0.0:
        return
    if not lo <= v <= hi:
        raise DesignError(
            field, f"{value:g} is outside the range this tool computes with ({lo:g} .. {hi:g})"
        )


def estimate(design: FeederDesign) -> dict:
    """The figures the budget is checked on, computed from the settings alone (no assembly).

    Parameters
    ----------
    design : FeederDesign
        The design whose run (Eq. 1 simulated over ``simulation.duration`` at
        ``simulation.ts``) is estimated.

    Returns
    -------
    dict
        ``states`` N and ``forces`` N_A of Eq. 1; ``steps`` duration / ts + 1;
        ``series_bytes`` steps x (N + N_A) x 8 x :data:`SERIES_COPIES`;
        ``highest_harmonic_hz`` the highest harmonic the run uses (the larger of
        ``redefinition.harmonics`` and ``reference.harmonics.count``, times f_F, Eq. 11) and
        ``steps_per_period`` of it; ``knots`` duration / ``yardsticks.knot_spacing``.
    """
    n = design.n_dofs
    na = len(design.actuators)
    sim = design.simulation
    steps = int(round(sim.duration / sim.ts)) + 1
    ref = design.reference
    k_max = max(design.redefinition.harmonics, ref.harmonics_count or 1)
    f_max = k_max * ref.frequency_hz
    return {
        "states": n,
        "forces": na,
        "steps": steps,
        "series_bytes": steps * (n + na) * 8 * SERIES_COPIES,
        "highest_harmonic_hz": f_max,
        "steps_per_period": 1.0 / (f_max * sim.ts),
        "knots": sim.duration / design.yardsticks.knot_spacing,
    }


def check_count(name: str, value: int) -> None:
    """Refuse a count above its limit (also for counts that come from elsewhere than the design).

    Parameters
    ----------
    name : str
        A key of :data:`LIMITS` (the setting's name, e.g. ``"tradeoff.ratios"``).
    value : int
        The count asked for.

    Raises
    ------
    DesignError
        Naming ``name``, when ``value > LIMITS[name]``.
    """
    if value > LIMITS[name]:
        raise DesignError(
            name, f"{value} is more than the {LIMITS[name]} this tool allows (work grows with it)"
        )


def _check_counts(design: FeederDesign) -> None:
    rd, ref, dsm = design.redefinition, design.reference, design.dsm
    counts = {
        "beam.elements": design.beam.elements,
        "redefinition.harmonics": rd.harmonics,
        "dsm.homotopy_steps": dsm.homotopy_steps,
        "dsm.variables": len(dsm.variables),
    }
    if ref.harmonics_count is not None:
        counts["reference.harmonics.count"] = ref.harmonics_count
    for name, value in counts.items():
        check_count(name, value)


def _check_ranges(design: FeederDesign) -> None:
    b = design.beam
    _range("beam.length", "length", b.length)
    _range("beam.EI", "EI", b.EI)
    _range("beam.rhoA", "rhoA", b.rhoA)
    for s in design.supports:
        _range(f"supports.{s.name}.stiffness", "support_stiffness", s.stiffness, zero_ok=True)
    for a in design.actuators:
        _range(f"actuators.{a.name}.mass", "mass", a.mass)
        _range(f"actuators.{a.name}.stiffness", "stiffness", a.stiffness, zero_ok=True)
    for i, m in enumerate(design.nodal_masses):
        _range(f"nodal_masses[{i + 1}]", "mass", m, zero_ok=True)
    _range("damping.alpha", "alpha", design.damping.alpha)
    _range("damping.beta", "beta", design.damping.beta)
    _range("reference.frequency_hz", "frequency_hz", design.reference.frequency_hz)
    _range("reference.amplitude", "amplitude", design.reference.amplitude, zero_ok=True)
    _range("simulation.ts", "ts", design.simulation.ts)
    for label, spec in design.reference.desired.items():
        if not isinstance(spec, str):  # a gain in m (or rad): the motion's own range
            _range(f"reference.desired.{label}", "amplitude", spec, zero_ok=True)
    matrix = design.redefinition.matrix or ()
    for i, row in enumerate(matrix):
        for j, v in enumerate(row):
            if abs(v) > MAX_OUTPUT_MAP:
                raise DesignError(
                    f"redefinition.matrix[{i}][{j}]",
                    f"{v:g} is outside the range this tool computes with (|entry| <= "
                    f"{MAX_OUTPUT_MAP:g})",
                )
    kinds = {
        "actuator_mass": "mass",
        "nodal_mass": "mass",
        "actuator_stiffness": "stiffness",
        "support_stiffness": "support_stiffness",
        "EI": "EI",
        "rhoA": "rhoA",
    }
    for v in design.dsm.variables:
        base = design.parameter_value(v)
        for end in ("lower", "upper"):
            _range(
                f"dsm.variables.{v.name}.{end}",
                kinds[v.kind],
                base + getattr(v, end),
                zero_ok=v.kind.endswith(("stiffness", "nodal_mass")),
            )


def _check_run(design: FeederDesign, est: dict) -> None:
    sim, ref = design.simulation, design.reference
    if est["series_bytes"] > MAX_SERIES_BYTES:
        raise DesignError(
            "simulation.duration",
            f"{est['steps']:.3g} steps (duration {sim.duration:g} s / ts {sim.ts:g} s) x "
            f"{est['states']} states need about {est['series_bytes'] / 2**30:.3g} GB of time "
            f"series, more than the {MAX_SERIES_BYTES / 2**30:g} GB this tool allows",
        )
    if est["knots"] > LIMITS["yardsticks.knots"]:
        raise DesignError(
            "yardsticks.knot_spacing",
            f"{est['knots']:.3g} knots (duration / knot_spacing) is more than the "
            f"{LIMITS['yardsticks.knots']} this tool allows",
        )
    if est["steps_per_period"] < MIN_STEPS_PER_PERIOD:
        raise DesignError(
            "simulation.ts",
            f"{sim.ts:g} s gives {est['steps_per_period']:.3g} steps per period of the "
            f"highest harmonic used ({est['highest_harmonic_hz']:.4g} Hz); "
            f"at least {MIN_STEPS_PER_PERIOD} are needed",
        )
    if sim.duration * ref.frequency_hz < 1.0:
        raise DesignError(
            "simulation.duration",
            f"{sim.duration:g} s is shorter than one period of the reference "
            f"({1 / ref.frequency_hz:.4g} s)",
        )
    omega = design.dsm.omega
    if ref.harmonics_count is not None and len(omega) != ref.harmonics_count:
        raise DesignError(
            "dsm.omega",
            f"{len(omega)} weights for {ref.harmonics_count} dominant harmonics "
            "(reference.harmonics.count): give one weight per harmonic",
        )
    if ref.kind == "sine" and ref.harmonics_count is not None and ref.harmonics_count > 1:
        raise DesignError(
            "reference.harmonics.count",
            f"{ref.harmonics_count} harmonics asked, the reference has only 1",
        )
    gains = [ref.gain(o) for o in design.outputs]
    if all(g == 0.0 for g in gains):
        why = (
            "reference.amplitude is 0"
            if ref.amplitude == 0.0
            else "every imposed output's desired gain is 0"
        )
        raise DesignError(
            "reference.amplitude",
            f"the desired motion of every imposed output is zero ({why}): nothing to track",
        )


def _check_matrices(design: FeederDesign) -> None:
    from scipy.linalg import LinAlgError, eigh

    from .assembly import assemble

    sys_ = assemble(design)
    M, K = sys_.M, sys_.K
    if not (np.all(np.isfinite(M)) and np.all(np.isfinite(K))):
        raise DesignError("beam", "the mass or stiffness matrix has non-finite entries")
    try:
        np.linalg.cholesky(M)
        w2 = eigh(K, M, eigvals_only=True)
    except (LinAlgError, np.linalg.LinAlgError, ValueError):
        raise DesignError("actuators", "the mass matrix (Eq. 1) is not positive definite") from None
    top = float(np.max(np.abs(w2)))
    if not math.isfinite(top) or top <= 0.0 or float(np.min(w2)) <= 1e-10 * top:
        zero = [f"supports.{s.name}.stiffness" for s in design.supports if s.stiffness == 0.0]
        zero += [f"actuators.{a.name}.stiffness" for a in design.actuators if a.stiffness == 0.0]
        low = math.sqrt(max(float(np.min(w2)), 0.0)) / (2 * math.pi)
        high = math.sqrt(max(top, 0.0)) / (2 * math.pi)
        if zero:
            raise DesignError(
                zero[0],
                f"the stiffness matrix is singular ({', '.join(zero)} = 0 leaves a rigid-body "
                f"mode, lowest natural frequency {low:.3g} Hz): the inversion needs every "
                f"coordinate held by a spring",
            )
        raise DesignError(
            "beam",
            f"the stiffness matrix is singular or too ill-conditioned: natural frequencies "
            f"from {low:.3g} to {high:.3g} Hz span more than 1e5 (EI, rhoA, masses and "
            f"springs out of scale with each other)",
        )


def check_budget(design: FeederDesign) -> dict:
    """Refuse a design whose work, memory or numbers are out of bounds (module docstring).

    Checked in order, cheapest first: the counts (:data:`LIMITS`), the physical values
    (:data:`RANGES`), the run (series memory, knots, steps per period of the highest
    harmonic, duration, desired motion), then M and K of Eq. 1 (M positive definite, K
    regular and not too ill-conditioned: its natural frequencies span at most 1e5).

    Parameters
    ----------
    design : FeederDesign
        The design to check.

    Returns
    -------
    dict
        :func:`estimate` of ``design``.

    Raises
    ------
    DesignError
        The first violation, naming the setting (``beam.elements``, ``simulation.ts``,
        ``supports.kx.stiffness``, ...) and the figure.
    """
    _check_counts(design)
    _check_ranges(design)
    est = estimate(design)
    _check_run(design, est)
    _check_matrices(design)
    return est
