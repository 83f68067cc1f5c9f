"""The dashboard's design state as ``param.Parameterized`` (usable without Panel or a browser).

:class:`DesignState` holds every editable quantity of a model: the tray, supports, actuators,
nodal masses, damping, the imposed outputs and coordinates of interest, the reference, the
redefinition and simulation settings, Omega and the DSM bounds and weights (Table 1 as rows).
Every edit is validated by building the :class:`FeederDesign`; the reasons land in
``errors`` (field -> reason) and ``valid``, so a view can show them at their field, and
``submit`` refuses to send an invalid design to the worker.
"""

from __future__ import annotations

from dataclasses import replace

import param
from param.parameterized import edit_constant

from ..modelfile import ModelFileError, dumps_model
from ..solver.design import (
    Actuator,
    DesignError,
    DesignVariable,
    FeederDesign,
    Support,
)

__all__ = ["DesignState", "FIELD_ATTRS"]

# the design's dotted field names (DesignError.field) -> the attribute that edits them
FIELD_ATTRS = {
    "beam.elements": "elements",
    "beam.length": "length",
    "beam.EI": "EI",
    "beam.rhoA": "rhoA",
    "damping.alpha": "alpha",
    "damping.beta": "beta",
    "reference.kind": "ref_kind",
    "reference.frequency_hz": "frequency_hz",
    "reference.rise_fraction": "rise_fraction",
    "reference.amplitude": "amplitude",
    "reference.throw_angle_deg": "ref_throw_angle_deg",
    "reference.harmonics": "n_harmonics",
    "reference.static": "ref_static",
    "reference.soft_start_periods": "soft_start_periods",
    "redefinition.mode": "red_mode",
    "redefinition.sigma": "sigma",
    "redefinition.max_pole": "max_pole",
    "redefinition.min_damping": "min_damping",
    "redefinition.harmonics": "red_harmonics",
    "simulation.duration": "duration",
    "simulation.ts": "ts",
    "simulation.integrator": "integrator",
    "simulation.hold": "hold",
    "dsm.max_floor_ratio": "max_floor_ratio",
    "yardsticks.force_bound": "force_bound",
    "dsm.omega": "omega",
    "outputs": "outputs",
}


class _Overlay:
    """The state's attributes, some replaced (``overrides``)."""

    def __init__(self, state, overrides):
        self._state, self._over = state, overrides

    def __getattr__(self, name):
        return self._over[name] if name in self._over else getattr(self._state, name)


_EDITABLE = (
    "elements",
    "length",
    "EI",
    "rhoA",
    "alpha",
    "beta",
    "supports",
    "actuators",
    "nodal_masses",
    "outputs",
    "interest",
    "ref_kind",
    "frequency_hz",
    "rise_fraction",
    "amplitude",
    "ref_throw_angle_deg",
    "n_harmonics",
    "ref_static",
    "soft_start_periods",
    "red_mode",
    "sigma",
    "max_pole",
    "min_damping",
    "red_harmonics",
    "duration",
    "ts",
    "integrator",
    "hold",
    "omega",
    "dsm_table",
    "max_floor_ratio",
    "force_bound",
)


class DesignState(param.Parameterized):
    """Every editable model quantity, validated on each change."""

    model_name = param.String(default="feeder")
    elements = param.Integer(
        default=4, label="Beam elements N_b", bounds=(1, 400), doc="N_b beam elements"
    )
    length = param.Number(default=3.6, label="Tray length L [m]", doc="tray length L [m]")
    EI = param.Number(
        default=1.93e5, label="Bending stiffness EI [N m²]", doc="bending stiffness [N m^2]"
    )
    rhoA = param.Number(
        default=22.87, label="Mass per length ρA [kg/m]", doc="mass per unit length [kg/m]"
    )
    alpha = param.Number(default=100.0, label="Rayleigh α [1/s]", doc="Rayleigh alpha [1/s]")
    beta = param.Number(default=1e-3, label="Rayleigh β [s]", doc="Rayleigh beta [s]")
    supports = param.List(
        default=[], item_type=dict, doc="rows: name, direction, node, stiffness [N/m]"
    )
    actuators = param.List(
        default=[],
        item_type=dict,
        doc="rows: name, node, mass [kg], stiffness [N/m], throw_angle_deg, force_on",
    )
    nodal_masses = param.List(default=[], doc="m_1..m_{Nb+1} [kg]")
    outputs = param.List(default=[], item_type=str, doc="imposed outputs (Eq. 5)")
    interest = param.List(default=[], item_type=str, doc="coordinates of interest")
    ref_kind = param.Selector(default="rise-drop", objects=["rise-drop", "sine", "samples"])
    frequency_hz = param.Number(default=35.0, label="Feed frequency 1/T_F [Hz]")
    rise_fraction = param.Number(default=0.4, label="Rise share of the period [-]")
    amplitude = param.Number(
        default=5e-3, label="Throw amplitude s_max [m]", doc="s_max along the throw [m]"
    )
    ref_throw_angle_deg = param.Number(default=20.0, label="Throw angle of the motion α_f [deg]")
    n_harmonics = param.Integer(
        default=3, label="Dominant harmonics N_H", bounds=(1, None), doc="N_H dominant harmonics"
    )
    ref_static = param.Selector(
        default="imposed",
        objects=["imposed", "free"],
        label="Static part of the motion",
        doc="imposed: the motion from rest as written; free: its zero-mean part (SPEC §2)",
    )
    soft_start_periods = param.Number(
        default=0.0,
        bounds=(0, None),
        label="Soft start [periods]",
        doc="the motion is ramped in over this many periods (0: none)",
    )
    red_mode = param.Selector(
        default="auto", objects=["auto", "none", "manual"], label="Output redefinition"
    )
    sigma = param.Number(
        default=30.0, label="Stability margin σ [1/s]", doc="stability margin [1/s]"
    )
    max_pole = param.Number(
        default=None,
        allow_None=True,
        label="Bound on |pole| [rad/s]",
        doc="bound on |pole| [rad/s] (empty: from the step and the integrator)",
    )
    min_damping = param.Number(default=0.3, label="Least damping of fast poles [-]")
    red_harmonics = param.Integer(default=12, bounds=(1, None), label="Redefinition harmonics")
    duration = param.Number(default=0.3, label="Simulated time [s]", doc="[s]")
    ts = param.Number(default=1e-5, label="Time step Ts [s]", doc="[s]")
    integrator = param.Selector(default="rk4", objects=["rk4", "exact"], label="Integrator")
    hold = param.Selector(default="foh", objects=["foh", "zoh"], label="Force hold between steps")
    omega = param.List(default=[1e5, 1e3, 1.0], doc="Omega: weight per harmonic")
    max_floor_ratio = param.Number(
        default=None,
        allow_None=True,
        label="Max floor ratio",
        doc="keep the modified design's NMP floor within this multiple of the original's (empty: no bound)",
    )
    force_bound = param.Number(
        default=None,
        allow_None=True,
        label="Force bound [N]",
        doc="the actuators' force limit [N] for the least-squares forces from rest (empty: none)",
    )
    dsm_table = param.List(
        default=[],
        item_type=dict,
        doc="Table 1 rows: name, kind, target, lower, upper, weight (Lambda), paper",
    )
    errors = param.Dict(default={}, constant=True, doc="field -> reason of the current edits")
    valid = param.Boolean(default=True, constant=True)

    def __init__(self, base: FeederDesign, **params):
        super().__init__(**params)
        self._base = base
        self.load(base)

    # ------------------------------------------------------------- conversion
    def load(self, d: FeederDesign) -> None:
        """Show design ``d`` (replacing every editable value)."""
        self._base = d
        r, rd, sm = d.reference, d.redefinition, d.simulation
        with param.parameterized.discard_events(self):
            self.param.update(
                model_name=d.name,
                elements=d.beam.elements,
                length=d.beam.length,
                EI=d.beam.EI,
                rhoA=d.beam.rhoA,
                alpha=d.damping.alpha,
                beta=d.damping.beta,
                supports=[
                    {
                        "name": s.name,
                        "direction": s.direction,
                        "node": s.node,
                        "stiffness": s.stiffness,
                    }
                    for s in d.supports
                ],
                actuators=[
                    {
                        "name": a.name,
                        "node": a.node,
                        "mass": a.mass,
                        "stiffness": a.stiffness,
                        "throw_angle_deg": a.throw_angle_deg,
                        "force_on": a.force_on,
                    }
                    for a in d.actuators
                ],
                nodal_masses=list(d.nodal_masses),
                outputs=list(d.outputs),
                interest=list(d.interest),
                ref_kind=r.kind,
                frequency_hz=r.frequency_hz,
                rise_fraction=r.rise_fraction,
                amplitude=r.amplitude,
                ref_throw_angle_deg=r.throw_angle_deg,
                n_harmonics=r.harmonics_count or len(d.dsm.omega),
                ref_static=r.static,
                soft_start_periods=r.soft_start_periods,
                red_mode=rd.mode,
                sigma=rd.sigma,
                max_pole=rd.max_pole,
                min_damping=rd.min_damping,
                red_harmonics=rd.harmonics,
                duration=sm.duration,
                ts=sm.ts,
                integrator=sm.integrator,
                hold=sm.hold,
                omega=list(d.dsm.omega),
                max_floor_ratio=d.dsm.max_floor_ratio,
                force_bound=d.yardsticks.force_bound,
                dsm_table=[
                    {
                        "name": v.name,
                        "kind": v.kind,
                        "target": v.target,
                        "lower": v.lower,
                        "upper": v.upper,
                        "weight": v.weight,
                        "paper": v.paper,
                    }
                    for v in d.dsm.variables
                ],
            )
        self._loaded = {a: getattr(self, a) for a in _EDITABLE}
        self.validate()

    def to_design(self, overrides: dict | None = None) -> FeederDesign:
        """The edited design; raises :class:`DesignError` naming the field on a bad value.

        ``overrides``: attribute -> value used instead of the edited one (validation puts a
        bad field back to its loaded value to find the errors of the other fields)."""
        b = self._base
        self = _Overlay(self, overrides or {})  # noqa: PLW0642 (read-only view of the edits)
        try:
            supports = tuple(
                Support(
                    name=s["name"],
                    direction=s["direction"],
                    stiffness=s["stiffness"],
                    node=s.get("node"),
                )
                for s in self.supports
            )
            actuators = tuple(
                Actuator(
                    name=a["name"],
                    node=a["node"],
                    mass=a["mass"],
                    stiffness=a["stiffness"],
                    throw_angle_deg=a["throw_angle_deg"],
                    force_on=a.get("force_on", "frame"),
                )
                for a in self.actuators
            )
            variables = tuple(
                DesignVariable(
                    name=v["name"],
                    kind=v["kind"],
                    lower=v["lower"],
                    upper=v["upper"],
                    weight=v["weight"],
                    target=v.get("target"),
                    paper=v.get("paper"),
                )
                for v in self.dsm_table
            )
        except KeyError as exc:
            raise DesignError("table", f"a row misses the column {exc}") from None
        return replace(
            b,
            name=self.model_name,
            beam=replace(
                b.beam, elements=self.elements, length=self.length, EI=self.EI, rhoA=self.rhoA
            ),
            damping=replace(b.damping, alpha=self.alpha, beta=self.beta),
            supports=supports,
            actuators=actuators,
            nodal_masses=tuple(self.nodal_masses),
            outputs=tuple(self.outputs),
            interest=tuple(self.interest),
            reference=replace(
                b.reference,
                kind=self.ref_kind,
                frequency_hz=self.frequency_hz,
                rise_fraction=self.rise_fraction,
                amplitude=self.amplitude,
                throw_angle_deg=self.ref_throw_angle_deg,
                harmonics_count=self.n_harmonics,
                static=self.ref_static,
                soft_start_periods=self.soft_start_periods,
                harmonics_energy=None,
            ),
            redefinition=replace(
                b.redefinition,
                mode=self.red_mode,
                sigma=self.sigma,
                max_pole=self.max_pole,
                min_damping=self.min_damping,
                harmonics=self.red_harmonics,
            ),
            simulation=replace(
                b.simulation,
                duration=self.duration,
                ts=self.ts,
                integrator=self.integrator,
                hold=self.hold,
            ),
            dsm=replace(
                b.dsm,
                omega=tuple(self.omega),
                variables=variables,
                max_floor_ratio=self.max_floor_ratio,
            ),
            yardsticks=replace(b.yardsticks, force_bound=self.force_bound),
        )

    def model_text(self) -> str:
        """The edited design as a model file (what a job and a session carry)."""
        d = self.to_design()
        return dumps_model(d, samples_file=d.reference.samples_file or None)

    # ------------------------------------------------------------- validation
    @param.depends(*_EDITABLE, watch=True)
    def validate(self) -> bool:
        """Rebuild the design; record the reason at its field when a value is bad.

        Every bad field is listed at once: a field found bad is put back to its loaded value
        and the design rebuilt, until it builds (or a bad field cannot be put back).  The
        imposed outputs are checked as the worker would: Gamma_A of Eq. 5 must be regular."""
        errors = {}
        overrides: dict = {}
        for _ in range(len(_EDITABLE) + 8):
            try:
                d = self.to_design(overrides)
                from ..solver.budget import check_budget

                check_budget(d)  # the same work, memory and number bounds as a model file
                if len(d.dsm.omega) != self.n_harmonics:
                    raise DesignError(
                        "dsm.omega",
                        f"needs one weight per harmonic ({self.n_harmonics}), got {len(d.dsm.omega)}",
                    )
                self._check_outputs(d)
                break
            except (DesignError, ModelFileError) as exc:
                field = getattr(exc, "field", "model")
                errors.setdefault(field, getattr(exc, "reason", str(exc)))
                if not self._put_back(field, overrides):
                    break
            except (TypeError, ValueError) as exc:
                errors["model"] = str(exc)
                break
        with edit_constant(self):
            self.param.update(errors=errors, valid=not errors)
        return not errors

    def _put_back(self, field: str, overrides: dict) -> bool:
        """Use the loaded value of ``field`` in ``overrides``; False if it cannot be (or already is)."""
        attr = FIELD_ATTRS.get(field)
        if attr is None and field.startswith("dsm.omega["):
            attr = "omega"
        if attr is not None:
            if attr in overrides:
                return False
            overrides[attr] = self._loaded[attr]
            return True
        parts = field.split(".")
        if len(parts) == 4 and parts[:2] == ["dsm", "variables"]:
            rows = [dict(r) for r in overrides.get("dsm_table", self.dsm_table)]
            base = {r["name"]: r for r in self._loaded["dsm_table"]}
            cols = (
                ("lower", "upper") if parts[3] in ("lower", "upper") else (parts[3],)
            )  # a crossed pair: both back
            for r in rows:
                b = base.get(parts[2])
                if (
                    r.get("name") == parts[2]
                    and b is not None
                    and any(r.get(c) != b.get(c) for c in cols)
                ):
                    r.update({c: b.get(c) for c in cols})
                    overrides["dsm_table"] = rows
                    return True
        return False

    @staticmethod
    def _check_outputs(d: FeederDesign) -> None:
        """The imposed outputs must be independently imposable (Gamma_A of Eq. 5 regular)."""
        from ..solver import assemble
        from ..solver.partition import SingularOutputError, output_map, partition

        try:
            system = assemble(d)
            output_map(partition(system), system.selection(d.outputs), what="outputs")
        except SingularOutputError as exc:
            raise DesignError(
                "outputs", f"{', '.join(d.outputs)}: {exc}".replace("outputs: ", "", 1)
            ) from None
        except (KeyError, IndexError, ValueError) as exc:
            raise DesignError("outputs", f"{', '.join(d.outputs)}: {exc}") from None

    def submit(self, runner, kind: str, settings: dict | None = None) -> bool:
        """Start ``kind`` on the runner if the edits are valid; an invalid design never leaves."""
        if not self.validate():
            return False
        runner.start(self.model_text(), kind, settings)
        return True
