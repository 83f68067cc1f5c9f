"""Reading feeder model files (TOML) into :class:`~workbench.solver.design.FeederDesign`.

Every field of the file is checked against a schema: a missing required field, an unknown
field or a wrong type raises :class:`ModelFileError` whose message names the field and, when
it can be found, the line of the file.  Value checks (negative mass, node out of range,
bounds) come from the design's own validation and get the same treatment.
"""

from __future__ import annotations

import csv
import json
import math
import re
import tomllib
from pathlib import Path

from .solver.design import (
    Actuator,
    Beam,
    ConveyingSettings,
    Damping,
    DesignError,
    DesignVariable,
    DSMSettings,
    FeederDesign,
    RedefinitionSettings,
    ReferenceSettings,
    SimulationSettings,
    Support,
    YardstickSettings,
)

__all__ = [
    "ModelFileError",
    "load_model",
    "loads_model",
    "dumps_model",
    "samples_csv",
    "read_samples_csv",
    "read_limited",
]

NUM = (int, float)
MAX_MODEL_BYTES = 4 * 2**20  # the paper's model file: 7 kB
MAX_SAMPLES_BYTES = 32 * 2**20
MAX_SAMPLES_ROWS = 1_000_000


def read_limited(path, limit: int) -> str:
    """The UTF-8 text of the regular file ``path``, refused above ``limit`` bytes (a device,
    a FIFO or a huge file is never read whole)."""
    import os
    import stat as _stat

    p = Path(path)
    st = p.stat()  # FileNotFoundError for the caller
    if not _stat.S_ISREG(st.st_mode):
        raise OSError(f"{path}: not a regular file")
    if st.st_size > limit:
        raise OSError(f"{path}: {st.st_size} bytes is more than the {limit // 2**20} MB allowed")
    fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        raw = fh.read(limit + 1)
    if len(raw) > limit:
        raise OSError(f"{path}: more than the {limit // 2**20} MB allowed")
    return raw.decode("utf-8")


class ModelFileError(ValueError):
    """A model file that cannot be used; ``str()`` is a one-line message."""

    def __init__(self, path: str, field: str, reason: str, line: int | None = None):
        self.path, self.field, self.reason, self.line = path, field, reason, line
        where = f"{path}:{line}" if line else path
        super().__init__(f"{where}: {field}: {reason}")


# field -> (types, required)
SCHEMA = {
    "": {"name": (str, True), "description": (str, False)},
    "beam": {
        "elements": (int, True),
        "length": (NUM, True),
        "EI": (NUM, True),
        "rhoA": (NUM, True),
    },
    "supports": {
        "name": (str, True),
        "node": (int, False),
        "direction": (str, True),
        "stiffness": (NUM, True),
    },
    "actuators": {
        "name": (str, True),
        "node": (int, True),
        "mass": (NUM, True),
        "stiffness": (NUM, True),
        "throw_angle_deg": (NUM, True),
        "force_on": (str, False),
    },
    "nodal_masses": {"values": (list, True)},
    "damping": {"alpha": (NUM, True), "beta": (NUM, True)},
    "outputs": {"coordinates": (list, True)},
    "interest": {"coordinates": (list, True)},
    "reference": {
        "kind": (str, False),
        "frequency_hz": (NUM, False),
        "rise_fraction": (NUM, False),
        "amplitude": (NUM, False),
        "throw_angle_deg": (NUM, False),
        "samples_file": (str, False),
        "static": (str, False),
        "soft_start_periods": (NUM, False),
        "harmonics": (dict, False),
        "desired": (dict, False),
    },
    "reference.harmonics": {"count": (int, False), "energy": (NUM, False)},
    "redefinition": {
        "mode": (str, False),
        "sigma": (NUM, False),
        "max_pole": (NUM, False),
        "allowed": (list, False),
        "matrix": (list, False),
        "harmonics": (int, False),
        "force_weight": (NUM, False),
        "min_damping": (NUM, False),
        "fast_pole": (NUM, False),
        "max_force_gain": (NUM, False),
        "transient": (bool, False),
        "candidates": (int, False),
        "max_iterations": (int, False),
        "polish_iterations": (int, False),
        "score_tolerance": (NUM, False),
        "fallback": (str, False),
        "steady_tolerance": (NUM, False),
        "run_tolerance": (NUM, False),
    },
    "simulation": {
        "duration": (NUM, False),
        "ts": (NUM, False),
        "integrator": (str, False),
        "hold": (str, False),
    },
    "dsm": {
        "omega": (list, False),
        "unassigned_bound": (NUM, False),
        "homotopy_steps": (int, False),
        "variables": (list, False),
        "objective": (str, False),
        "max_floor_ratio": (NUM, False),
        "reduce_forces": (bool, False),
        "cost_slack": (NUM, False),
    },
    "yardsticks": {
        "tolerance": (NUM, False),
        "ramp_periods": (NUM, False),
        "force_penalty": (NUM, False),
        "force_rms_bound": (NUM, False),
        "rotation_length": (NUM, False),
        "knot_spacing": (NUM, False),
        "optimal_force_weight": (NUM, False),
        "output_tolerances": (list, False),
        "force_bound": (NUM, False),
    },
    "conveying": {
        "enabled": (bool, False),
        "mu_s": (NUM, False),
        "mu_k": (NUM, False),
        "inclination_deg": (NUM, False),
        "restitution": (NUM, False),
        "gravity": (NUM, False),
        "nodes": (list, False),
        "steady_periods": (int, False),
        "direction": (str, False),
        "event_tolerance": (NUM, False),
        "velocity_tolerance": (NUM, False),
        "impact_friction": (bool, False),
    },
    "published": {"table2": (dict, False)},
    "dsm.variables": {
        "name": (str, True),
        "kind": (str, True),
        "target": ((str, int), False),
        "lower": (NUM, True),
        "upper": (NUM, True),
        "weight": (NUM, True),
        "paper": (NUM, False),
    },
}
TOP_TABLES = {
    "beam",
    "supports",
    "actuators",
    "nodal_masses",
    "damping",
    "outputs",
    "interest",
    "reference",
    "redefinition",
    "simulation",
    "dsm",
    "yardsticks",
    "conveying",
    "published",
}
REQUIRED_TABLES = {"beam", "supports", "actuators", "damping", "outputs"}


def _typename(t) -> str:
    if t is NUM:
        return "a number"
    if isinstance(t, tuple):
        return " or ".join(_typename(x) for x in t)
    return {
        int: "an integer",
        str: "a string",
        list: "a list",
        dict: "a table",
        float: "a number",
        bool: "true or false",
    }[t]


class _Lines:
    """Finds the line where a dotted field is written (best effort)."""

    def __init__(self, text: str):
        self.lines = text.splitlines()

    def find(self, field: str) -> int | None:
        parts = [p for p in re.split(r"\.|\[\d+\]", field) if p]
        if not parts:
            return None
        key = parts[-1]
        header = None
        idx = None
        m = re.match(r"^([\w.]+)\[(\d+)\]", field)
        if m:
            header, idx = m.group(1), int(m.group(2))
        elif len(parts) > 1:
            header = ".".join(parts[:-1])
        start = 0
        end = len(self.lines)
        if header is not None:
            seen = -1
            found = None
            for i, line in enumerate(self.lines):
                s = line.strip()
                if s in (f"[{header}]", f"[[{header}]]"):
                    seen += 1
                    if idx is None or seen == idx:
                        found = i
                        break
            if found is None:
                return None
            start = found + 1
            for j in range(start, len(self.lines)):
                if self.lines[j].strip().startswith("["):
                    end = j
                    break
        else:
            for j, line in enumerate(self.lines):
                if line.strip().startswith("["):
                    end = j
                    break
        pat = re.compile(rf"^\s*{re.escape(key)}\s*=")
        for i in range(start, end):
            if pat.match(self.lines[i]):
                return i + 1
        return start if header is not None else None


def _check_table(table: dict, schema_key: str, prefix: str, err) -> None:
    schema = SCHEMA[schema_key]
    for key, value in table.items():
        name = f"{prefix}.{key}" if prefix else key
        if key not in schema:
            if schema_key == "" and key in TOP_TABLES:
                continue
            known = ", ".join(sorted(schema))
            if schema_key == "":
                known += "; tables: " + ", ".join(sorted(TOP_TABLES))
            else:
                subs = sorted(k.split(".", 1)[1] for k in SCHEMA if k.startswith(schema_key + "."))
                if subs:
                    known += "; tables: " + ", ".join(f"{schema_key}.{t}" for t in subs)
            err(name, f"unknown field (known here: {known})")
        types, _ = schema[key]
        if (isinstance(value, bool) and types is not bool) or not isinstance(value, types):
            err(name, f"expected {_typename(types)}, got {type(value).__name__}")
    for key, (_, required) in schema.items():
        if required and key not in table:
            err(f"{prefix}.{key}" if prefix else key, "missing required field")


def _number_list(value, name: str, err, *, kind=NUM) -> tuple:
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, kind):
            err(f"{name}[{i}]", f"expected {_typename(kind)}, got {type(v).__name__}")
        out.append(v)
    return tuple(out)


def read_samples_csv(
    path: Path, field: str = "reference.samples_file"
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Read one closed period of a shape from a CSV with columns ``t,h``.

    The samples must be uniformly spaced from t = 0, and the last row must close the period
    (t = T with h equal to the first row).  Returns (t, h) without the closing row.
    """
    try:
        text = read_limited(path, MAX_SAMPLES_BYTES)
    except (OSError, UnicodeDecodeError) as exc:
        raise DesignError(field, f"cannot read {path}: {exc}") from None
    rows = []
    header_allowed = True
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        first, header_allowed = header_allowed, False
        if len(row) < 2:
            raise DesignError(field, f"{path} line {lineno}: expected two columns t,h")
        try:
            rows.append((float(row[0]), float(row[1]), lineno))
        except ValueError:
            if first:
                continue  # a header row
            raise DesignError(
                field, f"{path} line {lineno}: not a number: {','.join(row)}"
            ) from None
        if not (math.isfinite(rows[-1][0]) and math.isfinite(rows[-1][1])):
            raise DesignError(field, f"{path} line {lineno}: not a finite number: {','.join(row)}")
        if len(rows) > MAX_SAMPLES_ROWS:
            raise DesignError(field, f"{path}: more than {MAX_SAMPLES_ROWS} rows")
    if len(rows) < 5:
        raise DesignError(
            field, f"{path}: needs at least 5 rows (one closed period), got {len(rows)}"
        )
    t = [r[0] for r in rows]
    h = [r[1] for r in rows]
    if abs(t[0]) > 1e-12:
        raise DesignError(field, f"{path} line {rows[0][2]}: the first sample must be at t = 0")
    dt = (t[-1] - t[0]) / (len(t) - 1)
    if dt <= 0:
        raise DesignError(field, f"{path}: times must increase")
    for (ti, _, ln), k in zip(rows, range(len(rows)), strict=False):
        if abs(ti - k * dt) > 1e-6 * dt + 1e-12:
            raise DesignError(
                field,
                f"{path} line {ln}: samples must be uniformly spaced (expected t = {k * dt:.9g})",
            )
    span = max(h) - min(h)
    if abs(h[-1] - h[0]) > 1e-6 * max(span, 1e-30):
        raise DesignError(
            field,
            f"{path} line {rows[-1][2]}: not periodic: the last row (t = T) must repeat the first value ({h[0]:g}), got {h[-1]:g}",
        )
    return tuple(t[:-1]), tuple(h[:-1])


def loads_model(text: str, path: str = "<model>", base: Path | None = None) -> FeederDesign:
    """Parse and validate model-file ``text``; ``base`` resolves relative file names."""
    lines = _Lines(text)

    def err(field, reason):
        raise ModelFileError(path, field, reason, lines.find(field))

    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise ModelFileError(path, "syntax", str(exc), int(m.group(1)) if m else None) from None
    except RecursionError:
        raise ModelFileError(path, "syntax", "nested too deeply") from None

    _check_table(doc, "", "", err)
    for t in REQUIRED_TABLES:
        if t not in doc:
            err(t, "missing required table")
    for key in (
        "beam",
        "nodal_masses",
        "damping",
        "outputs",
        "interest",
        "reference",
        "redefinition",
        "simulation",
        "dsm",
        "yardsticks",
        "conveying",
        "published",
    ):
        if key in doc:
            if not isinstance(doc[key], dict):
                err(key, "expected a table")
            _check_table(doc[key], key, key, err)
    for key in ("supports", "actuators"):
        if not isinstance(doc[key], list) or not all(isinstance(x, dict) for x in doc[key]):
            err(key, "expected an array of tables ([[...]])")
        for i, item in enumerate(doc[key]):
            _check_table(item, key, f"{key}[{i}]", err)
    ref = doc.get("reference", {})
    if "harmonics" in ref:
        _check_table(ref["harmonics"], "reference.harmonics", "reference.harmonics", err)
    dsm = doc.get("dsm", {})
    for i, item in enumerate(dsm.get("variables", [])):
        if not isinstance(item, dict):
            err(f"dsm.variables[{i}]", "expected a table")
        _check_table(item, "dsm.variables", f"dsm.variables[{i}]", err)

    try:
        design = _build(doc, base, err)
        from .solver.budget import check_budget

        check_budget(design)  # work, memory and numbers within bounds before anything runs
    except DesignError as exc:
        field = exc.field
        for design_name, file_name in (
            ("outputs", "outputs.coordinates"),
            ("interest", "interest.coordinates"),
            ("nodal_masses", "nodal_masses.values"),
        ):
            if field == design_name or field.startswith(design_name + "["):
                field = file_name + field[len(design_name) :]
        raise ModelFileError(
            path, field, exc.reason, lines.find(_field_to_file(field, doc))
        ) from None
    return design


def _field_to_file(field: str, doc: dict) -> str:
    """Map a design field name (actuators.a1.mass) to its file spelling (actuators[0].mass)."""
    m = re.match(r"^(actuators|supports|dsm\.variables)\.([^.]+)\.(.+)$", field)
    if not m:
        return field
    table, name, rest = m.groups()
    items = (
        doc.get("dsm", {}).get("variables", []) if table == "dsm.variables" else doc.get(table, [])
    )
    for i, item in enumerate(items):
        if isinstance(item, dict) and item.get("name") == name:
            return f"{table}[{i}].{rest}"
    return field


def _build(doc: dict, base: Path | None, err) -> FeederDesign:
    b = doc["beam"]
    beam = Beam(elements=b["elements"], length=b["length"], EI=b["EI"], rhoA=b["rhoA"])
    supports = tuple(
        Support(
            name=s["name"], direction=s["direction"], stiffness=s["stiffness"], node=s.get("node")
        )
        for s in doc["supports"]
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
        for a in doc["actuators"]
    )
    nodal = ()
    if "nodal_masses" in doc:
        nodal = _number_list(doc["nodal_masses"]["values"], "nodal_masses.values", err)
    d = doc["damping"]
    damping = Damping(alpha=d["alpha"], beta=d["beta"])
    outputs = tuple(_strings(doc["outputs"]["coordinates"], "outputs.coordinates", err))
    interest = tuple(
        _strings(doc.get("interest", {}).get("coordinates", []), "interest.coordinates", err)
    )

    r = dict(doc.get("reference", {}))
    h = r.pop("harmonics", {"count": 3})
    desired = r.pop("desired", {})
    for k, v in desired.items():
        if isinstance(v, bool) or not isinstance(v, (str, int, float)):
            err(f"reference.desired.{k}", "expected a string or a number")
    rkw = dict(r)
    if r.get("kind") == "samples":
        if "samples_file" not in r:
            err("reference.samples_file", "required when kind = 'samples'")
        p = Path(r["samples_file"])
        if not p.is_absolute() and base is not None:
            p = base / p
        t, hs = read_samples_csv(p)
        rkw["samples_t"], rkw["samples_h"] = t, hs
        if "frequency_hz" not in r:
            rkw["frequency_hz"] = 1.0 / (len(t) * (t[1] - t[0]))
    reference = ReferenceSettings(
        **rkw,
        desired=desired,
        harmonics_count=h.get("count", None if "energy" in h else 3),
        harmonics_energy=h.get("energy"),
    )

    rd = dict(doc.get("redefinition", {}))
    if "allowed" in rd:
        rd["allowed"] = tuple(_strings(rd["allowed"], "redefinition.allowed", err))
    if "matrix" in rd:
        rows = rd["matrix"]
        if not all(isinstance(row, list) for row in rows):
            err("redefinition.matrix", "expected a list of rows")
        rd["matrix"] = tuple(
            _number_list(row, f"redefinition.matrix[{i}]", err) for i, row in enumerate(rows)
        )
    redefinition = RedefinitionSettings(**rd)
    simulation = SimulationSettings(**doc.get("simulation", {}))
    dkw = dict(dsm := doc.get("dsm", {}))
    dkw.pop("variables", None)
    if "omega" in dkw:
        dkw["omega"] = _number_list(dkw["omega"], "dsm.omega", err)
    else:  # weights that mean the same on any reference (solver.dsm.default_omega)
        from .solver.dsm import default_omega

        dkw["omega"] = default_omega(reference)
    variables = tuple(DesignVariable(**v) for v in dsm.get("variables", []))
    dsm_settings = DSMSettings(variables=variables, **dkw)
    yardsticks = YardstickSettings(**doc.get("yardsticks", {}))
    conveying = _conveying_settings(doc.get("conveying", {}), err)
    published = {
        str(k): tuple(_number_list(v, f"published.table2.{k}", err)) if isinstance(v, list) else v
        for k, v in doc.get("published", {}).get("table2", {}).items()
    }
    return FeederDesign(
        name=doc["name"],
        description=doc.get("description", ""),
        beam=beam,
        supports=supports,
        actuators=actuators,
        damping=damping,
        outputs=outputs,
        interest=interest,
        nodal_masses=nodal,
        reference=reference,
        redefinition=redefinition,
        simulation=simulation,
        dsm=dsm_settings,
        yardsticks=yardsticks,
        conveying=conveying,
        published_table2=published,
    )


def _conveying_settings(table: dict, err) -> ConveyingSettings:
    """The [conveying] table (the parts on the tray, ``solver/conveying.py``)."""
    kw = dict(table)
    if "nodes" in kw:
        kw["nodes"] = _number_list(kw["nodes"], "conveying.nodes", err, kind=int)
    return ConveyingSettings(**kw)


def _strings(value, name, err):
    for i, v in enumerate(value):
        if not isinstance(v, str):
            err(f"{name}[{i}]", f"expected a string, got {type(v).__name__}")
    return value


def load_model(path) -> FeederDesign:
    """Load and validate the model file at ``path``."""
    p = Path(path)
    try:
        text = read_limited(p, MAX_MODEL_BYTES)
    except FileNotFoundError:
        raise ModelFileError(str(path), "file", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelFileError(str(path), "file", f"cannot read: {exc}") from None
    return loads_model(text, str(path), base=p.parent)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return (
            repr(v)
            if v == v and v not in (float("inf"), float("-inf"))
            else ("nan" if v != v else ("inf" if v > 0 else "-inf"))
        )
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps_model(design: FeederDesign, samples_file: str | None = None) -> str:
    """The model file (TOML) of ``design``: ``loads_model(dumps_model(d)) == d``.

    A sampled reference cannot be written inline: its samples go to ``samples_file`` (a CSV
    the caller writes from ``samples_csv``), which the file names.
    """
    lines = [f"name = {_toml_value(design.name)}"]
    if design.description:
        lines.append(f"description = {_toml_value(design.description)}")
    b = design.beam
    lines += [
        "",
        "[beam]",
        f"elements = {b.elements}",
        f"length = {_toml_value(float(b.length))}",
        f"EI = {_toml_value(float(b.EI))}",
        f"rhoA = {_toml_value(float(b.rhoA))}",
    ]
    for s in design.supports:
        lines += ["", "[[supports]]", f"name = {_toml_value(s.name)}"]
        if s.node is not None:
            lines.append(f"node = {s.node}")
        lines += [
            f"direction = {_toml_value(s.direction)}",
            f"stiffness = {_toml_value(float(s.stiffness))}",
        ]
    for a in design.actuators:
        lines += [
            "",
            "[[actuators]]",
            f"name = {_toml_value(a.name)}",
            f"node = {a.node}",
            f"mass = {_toml_value(float(a.mass))}",
            f"stiffness = {_toml_value(float(a.stiffness))}",
            f"throw_angle_deg = {_toml_value(float(a.throw_angle_deg))}",
            f"force_on = {_toml_value(a.force_on)}",
        ]
    lines += [
        "",
        "[nodal_masses]",
        f"values = {_toml_value([float(m) for m in design.nodal_masses])}",
    ]
    lines += [
        "",
        "[damping]",
        f"alpha = {_toml_value(float(design.damping.alpha))}",
        f"beta = {_toml_value(float(design.damping.beta))}",
    ]
    lines += ["", "[outputs]", f"coordinates = {_toml_value(list(design.outputs))}"]
    lines += ["", "[interest]", f"coordinates = {_toml_value(list(design.interest))}"]
    r = design.reference
    lines += [
        "",
        "[reference]",
        f"kind = {_toml_value(r.kind)}",
        f"frequency_hz = {_toml_value(float(r.frequency_hz))}",
        f"rise_fraction = {_toml_value(float(r.rise_fraction))}",
        f"amplitude = {_toml_value(float(r.amplitude))}",
        f"throw_angle_deg = {_toml_value(float(r.throw_angle_deg))}",
        f"static = {_toml_value(r.static)}",
        f"soft_start_periods = {_toml_value(float(r.soft_start_periods))}",
    ]
    if r.kind == "samples":
        if samples_file is None:
            raise ValueError(
                "reference.samples_file: a sampled reference needs a CSV file name to write"
            )
        lines.append(f"samples_file = {_toml_value(samples_file)}")
    lines += ["", "[reference.harmonics]"]
    lines.append(
        f"count = {r.harmonics_count}"
        if r.harmonics_count is not None
        else f"energy = {_toml_value(float(r.harmonics_energy))}"
    )
    if r.desired:
        lines += ["", "[reference.desired]"] + [
            f"{k} = {_toml_value(v if isinstance(v, str) else float(v))}"
            for k, v in r.desired.items()
        ]
    rd = design.redefinition
    lines += [
        "",
        "[redefinition]",
        f"mode = {_toml_value(rd.mode)}",
        f"sigma = {_toml_value(float(rd.sigma))}",
        f"harmonics = {rd.harmonics}",
        f"force_weight = {_toml_value(float(rd.force_weight))}",
        f"min_damping = {_toml_value(float(rd.min_damping))}",
        f"transient = {_toml_value(rd.transient)}",
        f"candidates = {rd.candidates}",
        f"max_iterations = {rd.max_iterations}",
        f"polish_iterations = {rd.polish_iterations}",
        f"score_tolerance = {_toml_value(float(rd.score_tolerance))}",
        f"fallback = {_toml_value(rd.fallback)}",
        f"steady_tolerance = {_toml_value(float(rd.steady_tolerance))}",
        f"run_tolerance = {_toml_value(float(rd.run_tolerance))}",
    ]
    for key in ("max_pole", "fast_pole", "max_force_gain"):
        v = getattr(rd, key)
        if v is not None:
            lines.append(f"{key} = {_toml_value(float(v))}")
    if rd.allowed is not None:
        lines.append(f"allowed = {_toml_value(list(rd.allowed))}")
    if rd.matrix is not None:
        lines.append(
            "matrix = ["
            + ", ".join(_toml_value([float(x) for x in row]) for row in rd.matrix)
            + "]"
        )
    sm = design.simulation
    lines += [
        "",
        "[simulation]",
        f"duration = {_toml_value(float(sm.duration))}",
        f"ts = {_toml_value(float(sm.ts))}",
        f"integrator = {_toml_value(sm.integrator)}",
        f"hold = {_toml_value(sm.hold)}",
    ]
    ys = design.yardsticks
    lines += [
        "",
        "[yardsticks]",
        f"tolerance = {_toml_value(float(ys.tolerance))}",
        f"ramp_periods = {_toml_value(float(ys.ramp_periods))}",
        f"force_penalty = {_toml_value(float(ys.force_penalty))}",
        f"knot_spacing = {_toml_value(float(ys.knot_spacing))}",
        f"optimal_force_weight = {_toml_value(float(ys.optimal_force_weight))}",
    ]
    for key in ("force_rms_bound", "rotation_length", "force_bound"):
        v = getattr(ys, key)
        if v is not None:
            lines.append(f"{key} = {_toml_value(float(v))}")
    if ys.output_tolerances is not None:
        lines.append(f"output_tolerances = {_toml_value([float(v) for v in ys.output_tolerances])}")
    lines += _conveying_lines(design.conveying)
    if design.published_table2:
        lines += ["", "[published.table2]"] + [
            f"{k} = {_toml_value([float(a), float(b)])}"
            for k, (a, b) in design.published_table2.items()
        ]
    ds = design.dsm
    lines += [
        "",
        "[dsm]",
        f"omega = {_toml_value([float(w) for w in ds.omega])}",
        f"unassigned_bound = {_toml_value(float(ds.unassigned_bound))}",
        f"homotopy_steps = {ds.homotopy_steps}",
        f"objective = {_toml_value(ds.objective)}",
        f"reduce_forces = {_toml_value(ds.reduce_forces)}",
        f"cost_slack = {_toml_value(float(ds.cost_slack))}",
    ]
    if ds.max_floor_ratio is not None:
        lines.append(f"max_floor_ratio = {_toml_value(float(ds.max_floor_ratio))}")
    for v in ds.variables:
        lines += [
            "",
            "[[dsm.variables]]",
            f"name = {_toml_value(v.name)}",
            f"kind = {_toml_value(v.kind)}",
        ]
        if v.target is not None:
            lines.append(f"target = {_toml_value(v.target)}")
        lines += [
            f"lower = {_toml_value(float(v.lower))}",
            f"upper = {_toml_value(float(v.upper))}",
            f"weight = {_toml_value(float(v.weight))}",
        ]
        if v.paper is not None:
            lines.append(f"paper = {_toml_value(float(v.paper))}")
    return "\n".join(lines) + "\n"


def _conveying_lines(c: ConveyingSettings) -> list[str]:
    """The [conveying] table of ``dumps_model``."""
    return [
        "",
        "[conveying]",
        f"enabled = {_toml_value(c.enabled)}",
        f"mu_s = {_toml_value(float(c.mu_s))}",
        f"mu_k = {_toml_value(float(c.mu_k))}",
        f"inclination_deg = {_toml_value(float(c.inclination_deg))}",
        f"restitution = {_toml_value(float(c.restitution))}",
        f"gravity = {_toml_value(float(c.gravity))}",
        f"nodes = {_toml_value(list(c.nodes))}",
        f"steady_periods = {c.steady_periods}",
        f"direction = {_toml_value(c.direction)}",
        f"event_tolerance = {_toml_value(float(c.event_tolerance))}",
        f"velocity_tolerance = {_toml_value(float(c.velocity_tolerance))}",
        f"impact_friction = {_toml_value(c.impact_friction)}",
    ]


def samples_csv(design: FeederDesign) -> str:
    """The CSV of a sampled reference (one closed period), for ``dumps_model``."""
    r = design.reference
    t = list(r.samples_t)
    T = 1.0 / r.frequency_hz
    rows = (
        ["t,h"]
        + [f"{ti!r},{hi!r}" for ti, hi in zip(t, r.samples_h, strict=True)]
        + [f"{T!r},{r.samples_h[0]!r}"]
    )
    return "\n".join(rows) + "\n"
