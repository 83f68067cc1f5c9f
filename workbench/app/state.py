"""The dashboard's design state as ``param.Parameterized`` (usable without Panel or a browser).

:class:`DesignState` holds every editable quantity of a model: the tray, supports, actuators,
nodal masses, damping, the imposed outputs and coordinates of interest, the reference, the
redefinition and simulation settings, Omega and the DSM bounds and weights (Table 1 as rows).
The settings it edits, and their parameters (type, default, label with unit, bounds, doc),
are those ``app.fields.EDITED`` names, defined by the solver's settings
(``solver.model.schema.setting``); ``load`` and ``to_design`` are derived from the same
definitions.  Every edit is validated by building
the :class:`FeederDesign`; the reasons land in ``errors`` (field -> reason) and ``valid``, so
a view can show them at their field, and ``submit`` refuses to send an invalid design to the
worker.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, replace

import param
from param.parameterized import edit_constant

from ..modelfile import ModelFileError, dumps_model
from ..solver.model.design import TABLES, FeederDesign
from ..solver.model.schema import DesignError, field_default, field_key, settings_fields
from ..solver.model.settings import DesignVariable
from ..solver.model.structure import Actuator, Support
from .fields import EDITED
from .renode import renoded

__all__ = ["DesignState", "FIELD_ATTRS", "STATE_FIELDS", "SIDEBAR", "field_attr", "field_label"]


def field_attr(table: str, f) -> str:
    """The state's attribute that edits field ``f`` of ``table``."""
    return EDITED[f"{table}.{f.name}"][1] or f.name


def field_label(f) -> str:
    """A field's label with its unit: ``Feed frequency 1/T_F [Hz]``."""
    md = f.metadata
    return f"{md['label'] or f.name} [{md['unit']}]" if md["unit"] else md["label"] or f.name


#: (table, field) of every setting the state edits, in the order of ``design.TABLES``
STATE_FIELDS = [
    (table, f)
    for table, (cls, array) in TABLES.items()
    if not array
    for f in settings_fields(cls)
    if f"{table}.{f.name}" in EDITED
]
#: the attributes shown as the sidebar's widgets (``pn.Param``), in order
SIDEBAR = [field_attr(t, f) for t, f in STATE_FIELDS if EDITED[f"{t}.{f.name}"][0] == "sidebar"]

# the design's dotted field names (DesignError.field) -> the attribute that edits them
FIELD_ATTRS = {
    **{f"{t}.{field_key(f)}": field_attr(t, f) for t, f in STATE_FIELDS},
    **{
        f"{t}.{f.metadata['one_of']}": field_attr(t, f)
        for t, f in STATE_FIELDS
        if f.metadata["one_of"]
    },
    "outputs": "outputs",
}


# a check of a pair of fields names one of them: the error goes to the one the user edited
_PAIRED = {"simulation.ts": "simulation.duration", "simulation.duration": "simulation.ts"}


def _parameter(f) -> param.Parameter:
    """The ``param`` parameter of a field, from its definition.  Its bounds are soft (the
    widgets' range): a bad value is refused by the design's check, named at its field."""
    md, default = f.metadata, field_default(f)
    default = None if default is MISSING else default
    kw = {"label": field_label(f), "doc": md["help"] or field_label(f)}
    if md["optional"] or default is None:
        kw["allow_None"] = True
    if md["interval"] and md["type"] in ("number", "integer"):
        kind = int if md["type"] == "integer" else float
        kw["softbounds"] = tuple(kind(x) if math.isfinite(x) else None for x in md["interval"][:2])
    t = md["type"]
    if t == "number":
        return param.Number(default=default, **kw)
    if t == "integer":
        return param.Integer(default=default, **kw)
    if t == "choice":
        return param.Selector(default=default, objects=list(md["choices"]), **kw)
    if t == "bool":
        return param.Boolean(default=default, **kw)
    if t == "numbers":
        return param.List(default=list(default or ()), **kw)
    if t == "string":
        return param.String(default=default, **kw)
    raise TypeError(f"{f.name}: the state cannot edit a {t}")


_ROWS = {"supports": Support, "actuators": Actuator, "dsm_table": DesignVariable}
_NODE_BOUND = ("supports", "actuators", "nodal_masses", "outputs", "interest", "dsm_table")
_EDITABLE = (
    "supports",
    "actuators",
    "nodal_masses",
    "outputs",
    "interest",
    "dsm_table",
    *(field_attr(t, f) for t, f in STATE_FIELDS),
)


def _row(x) -> dict:
    """A table row (supports, actuators, Table 1) of a record."""
    return {f.name: getattr(x, f.name) for f in settings_fields(type(x))}


def _record(cls, row: dict):
    """The record of a table row; a missing column with a default takes it."""
    kw = {}
    for f in settings_fields(cls):
        if f.name in row:
            kw[f.name] = row[f.name]
        elif f.default is MISSING and f.default_factory is MISSING:
            raise DesignError("table", f"a row misses the column {f.name!r}")
    return cls(**kw)


class _Overlay:
    """The state's attributes, some replaced (``overrides``)."""

    def __init__(self, state, overrides):
        self._state, self._over = state, overrides

    def __getattr__(self, name):
        return self._over[name] if name in self._over else getattr(self._state, name)


_Settings = type(
    "_Settings",
    (param.Parameterized,),
    {"__module__": __name__, **{field_attr(t, f): _parameter(f) for t, f in STATE_FIELDS}},
)


class DesignState(_Settings):
    """Every editable model quantity, validated on each change (the settings' parameters
    come from their field definitions, ``STATE_FIELDS``)."""

    model_name = param.String(default="feeder")
    supports = param.List(
        default=[], item_type=dict, doc="rows: name, direction, stiffness [N/m], node"
    )
    actuators = param.List(
        default=[],
        item_type=dict,
        doc="rows: name, node, mass [kg], stiffness [N/m], throw_angle_deg, force_on",
    )
    nodal_masses = param.List(default=[], doc="m_1..m_{Nb+1} [kg]")
    outputs = param.List(default=[], item_type=str, doc="imposed outputs (Eq. 5)")
    interest = param.List(default=[], item_type=str, doc="coordinates of interest")
    dsm_table = param.List(
        default=[],
        item_type=dict,
        doc="Table 1 rows: name, kind, lower, upper, weight (Lambda), target, paper",
    )
    errors = param.Dict(default={}, constant=True, doc="field -> reason of the current edits")
    valid = param.Boolean(default=True, constant=True)

    def __init__(self, base: FeederDesign, **params):
        super().__init__(**params)
        self._base = base
        self._input_errors: dict = {}  # field -> reason of a text a widget could not read
        self.load(base)

    def describe(self, field: str) -> str:
        """A field's name as the page shows it (its label with unit), from a design's dotted
        field name (``DesignError.field``)."""
        attr = FIELD_ATTRS.get(field)
        if attr is None and field.startswith("dsm.omega"):
            attr = "omega"
        if attr is not None and attr in self.param:
            return self.param[attr].label or attr
        parts = field.split(".")
        if len(parts) == 4 and parts[:2] == ["dsm", "variables"]:
            col = {"lower": "lower change", "upper": "upper change", "weight": "Lambda"}
            return f"Table 1, {parts[2]}, {col.get(parts[3], parts[3])}"
        if len(parts) == 3 and parts[0] in ("supports", "actuators"):
            return f"{parts[0][:-1].capitalize()} {parts[1]}, {parts[2].replace('_', ' ')}"
        if field.startswith("nodal_masses"):
            return "Nodal mass " + field[len("nodal_masses") :].strip("[]") + " [kg]"
        return {"outputs": "Imposed outputs", "model": "Model"}.get(field, field)

    def set_input_error(self, field: str, reason: str | None) -> bool:
        """Record (or with None clear) that a widget's text for ``field`` could not be read,
        then validate: the error stays until that text is fixed, whatever else is edited."""
        if reason is None:
            self._input_errors.pop(field, None)
        else:
            self._input_errors[field] = reason
        return self.validate()

    # ------------------------------------------------------------- conversion
    def load(self, d: FeederDesign) -> None:
        """Show design ``d`` (replacing every editable value)."""
        self._base = d
        values = {}
        for table, f in STATE_FIELDS:
            v = getattr(getattr(d, table), f.name)
            values[field_attr(table, f)] = list(v) if f.metadata["type"] == "numbers" else v
        if values.get("n_harmonics") is None:  # harmonics by energy: one per weight
            values["n_harmonics"] = len(d.dsm.omega)
        with param.parameterized.discard_events(self):
            self.param.update(
                model_name=d.name,
                supports=[_row(s) for s in d.supports],
                actuators=[_row(a) for a in d.actuators],
                nodal_masses=list(d.nodal_masses),
                outputs=list(d.outputs),
                interest=list(d.interest),
                dsm_table=[_row(v) for v in d.dsm.variables],
                **values,
            )
        self._loaded = {a: getattr(self, a) for a in _EDITABLE}
        self._elements = d.beam.elements  # the mesh the node-bound entries are on
        self._input_errors = {}
        # events were held back so no half-loaded design is validated; the views (pn.Param's
        # widgets) and the validation now see every loaded value at once
        self.param.trigger(*_EDITABLE)

    @param.depends("elements", watch=True)
    def _renode(self) -> None:
        """A new N_b: supports, actuators, nodal masses, outputs, interest and the DSM's nodal
        masses move to the nodes nearest their places (``app.renode``), in one event."""
        old, new = self._elements, self.elements
        if not isinstance(new, int) or new < 1 or new == old:
            return
        self._elements = new
        self.param.update(**renoded({k: getattr(self, k) for k in _NODE_BOUND}, old, new))

    def to_design(self, overrides: dict | None = None) -> FeederDesign:
        """The edited design; raises :class:`DesignError` naming the field on a bad value.

        ``overrides``: attribute -> value used instead of the edited one (validation puts a
        bad field back to its loaded value to find the errors of the other fields)."""
        b = self._base
        view = _Overlay(self, overrides or {})
        rows = {k: tuple(_record(cls, r) for r in getattr(view, k)) for k, cls in _ROWS.items()}
        changes: dict[str, dict] = {"dsm": {"variables": rows["dsm_table"]}}
        for table, f in STATE_FIELDS:
            v = getattr(view, field_attr(table, f))
            kw = changes.setdefault(table, {})
            kw[f.name] = tuple(v) if f.metadata["type"] == "numbers" else v
            if f.metadata["one_of"]:  # an edited alternative holds, the others go
                if v == self._loaded[field_attr(table, f)]:  # unedited: the loaded ones stay
                    del kw[f.name]
                    continue
                cls = TABLES[table][0]
                for g in settings_fields(cls):
                    if g.metadata["one_of"] == f.metadata["one_of"] and g is not f:
                        kw[g.name] = None
        return replace(
            b,
            name=view.model_name,
            supports=rows["supports"],
            actuators=rows["actuators"],
            nodal_masses=tuple(view.nodal_masses),
            outputs=tuple(view.outputs),
            interest=tuple(view.interest),
            **{table: replace(getattr(b, table), **kw) for table, kw in changes.items()},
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
        errors = dict(getattr(self, "_input_errors", {}))
        overrides: dict = {}
        for _ in range(len(_EDITABLE) + 8):
            try:
                d = self.to_design(overrides)
                from ..solver.model.budget import check_budget

                check_budget(d)  # the same work, memory and number bounds as a model file
                if len(d.dsm.omega) != self.n_harmonics:
                    raise DesignError(
                        "dsm.omega",
                        f"needs one weight per harmonic ({self.n_harmonics}), "
                        f"got {len(d.dsm.omega)}",
                    )
                self._check_outputs(d)
                break
            except (DesignError, ModelFileError) as exc:
                field = self._edited(getattr(exc, "field", "model"), overrides)
                errors.setdefault(field, getattr(exc, "reason", str(exc)))
                if not self._put_back(field, overrides):
                    break
            except (TypeError, ValueError) as exc:
                errors["model"] = str(exc)
                break
        with edit_constant(self):
            self.param.update(errors=errors, valid=not errors)
        return not errors

    def _edited(self, field: str, overrides: dict) -> str:
        """``field``, or its pair's other field when only that one was edited."""
        other = _PAIRED.get(field)
        a, b = FIELD_ATTRS.get(field), FIELD_ATTRS.get(other or "")
        if a is None or b is None or a in overrides or b in overrides:
            return field
        if getattr(self, a) == self._loaded[a] and getattr(self, b) != self._loaded[b]:
            return other
        return field

    def _put_back(self, field: str, overrides: dict) -> bool:
        """Use the loaded value of ``field`` in ``overrides``; False if it cannot be (or
        already is)."""
        attr = FIELD_ATTRS.get(field)
        if attr is None and field.startswith("dsm.omega["):
            attr = "omega"
        if attr is not None:
            if attr in overrides:
                return False
            overrides[attr] = self._loaded[attr]
            return True
        parts = field.split(".")
        if field.startswith("nodal_masses["):  # that entry back (0 on a new mesh)
            masses = list(overrides.get("nodal_masses", self.nodal_masses))
            i, loaded = int(field[len("nodal_masses[") : -1]) - 1, self._loaded["nodal_masses"]
            back = loaded[i] if len(loaded) == len(masses) else 0.0
            if not 0 <= i < len(masses) or masses[i] == back:
                return False
            masses[i] = back
            overrides["nodal_masses"] = masses
            return True
        if len(parts) == 3 and parts[0] in ("supports", "actuators"):
            key, name, col = parts
            rows = [dict(r) for r in overrides.get(key, getattr(self, key))]
            base = {r["name"]: r for r in self._loaded[key]}
            for r in rows:
                if r.get("name") == name and name in base and r.get(col) != base[name].get(col):
                    r[col] = base[name].get(col)
                    overrides[key] = rows
                    return True
            return False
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
        from ..solver.inverse.partition import SingularOutputError, output_map, partition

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
