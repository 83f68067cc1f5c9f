"""Reading feeder model files (TOML) into :class:`~workbench.solver.model.design.FeederDesign`.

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
from dataclasses import MISSING, replace
from pathlib import Path

from .solver.model.design import TABLES, FeederDesign
from .solver.model.schema import TYPES, DesignError, field_default, field_key, settings_fields
from .solver.model.settings import SETTINGS_TABLES, DSMSettings, ReferenceSettings
from .solver.model.structure import Actuator, Beam, Damping, Support

__all__ = [
    "ModelFileError",
    "load_model",
    "loads_model",
    "dumps_model",
    "samples_csv",
    "read_samples_csv",
    "read_limited",
    "reference_markdown",
    "SCHEMA",
]

NUM = (int, float)
MAX_MODEL_BYTES = 4 * 2**20  # the paper's model file: 7 kB
#: nesting of a model's TOML (tables, dotted keys, arrays; the paper's deepest: 3) and its
#: number of keys (the paper's: about 200), checked on the text before parsing: the TOML
#: parser is quadratic in a dotted key's depth
MAX_TOML_DEPTH = 32
MAX_TOML_KEYS = 20_000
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


_TOML_TOKEN = re.compile(r"\"\"\"|'''|[\"'#\[\]{}=,.\n]")
_TOML_BASIC = re.compile(r'(?:\\.|[^\\"\n])*"')
_TOML_MULTI_BASIC = re.compile(r'(?s)(?:\\.|[^\\"]|"(?!""))*"""')


def toml_shape(text: str) -> tuple[int, int]:
    """(deepest nesting, number of keys) of TOML ``text``, from a linear scan that skips
    strings and comments (no parsing).  Nesting counts the header's table levels, the dotted
    key's parts and the enclosing arrays and inline tables.  The scan stops early once either
    figure passes :data:`MAX_TOML_DEPTH` or :data:`MAX_TOML_KEYS`; malformed text is left to
    the parser."""
    stack: list[str] = []
    deepest = keys = 0
    header_dots = key_dots = 0
    in_key, header, line_start, pos = True, False, 0, 0
    while True:
        m = _TOML_TOKEN.search(text, pos)
        if m is None:
            break
        tok, pos = m.group(), m.end()
        if tok == '"""':
            end = _TOML_MULTI_BASIC.match(text, pos)
            pos = end.end() if end else len(text)
        elif tok == "'''":
            end = text.find("'''", pos)
            pos = len(text) if end < 0 else end + 3
        elif tok == '"':
            end = _TOML_BASIC.match(text, pos)
            pos = end.end() if end else len(text)
        elif tok == "'":
            end = text.find("'", pos)
            pos = len(text) if end < 0 else end + 1
        elif tok == "#":
            end = text.find("\n", pos)
            pos = len(text) if end < 0 else end
        elif tok == "\n":
            line_start = pos
            if not stack:
                in_key, key_dots = True, 0
        elif tok in "[{":
            if tok == "[" and not stack and not text[line_start : pos - 1].strip():
                header, key_dots = True, 0
            if tok == "{":
                in_key = True
            stack.append(tok)
        elif tok in "]}":
            if not stack:
                break
            stack.pop()
            if header and not stack:
                header, header_dots, key_dots, in_key = False, key_dots, 0, False
                keys += 1
        elif tok == "=":
            keys += 1
            deepest = max(deepest, 1 + header_dots + len(stack) + key_dots)
            in_key, key_dots = False, 0
        elif tok == ",":
            if stack and stack[-1] == "{":
                in_key = True
        elif tok == "." and (in_key or header):
            key_dots += 1
        deepest = max(deepest, len(stack) + key_dots)
        if deepest > MAX_TOML_DEPTH or keys > MAX_TOML_KEYS:
            break
    return deepest, keys


def check_toml_shape(text: str, path: str = "<model>") -> None:
    """Refuse TOML text nested deeper than :data:`MAX_TOML_DEPTH` or with more than
    :data:`MAX_TOML_KEYS` keys, before it is parsed (``ModelFileError``)."""
    depth, keys = toml_shape(text)
    if depth > MAX_TOML_DEPTH:
        raise ModelFileError(
            path,
            "syntax",
            f"nested too deeply (more than {MAX_TOML_DEPTH} levels of tables, dotted keys or "
            "arrays); refused before parsing",
        )
    if keys > MAX_TOML_KEYS:
        raise ModelFileError(
            path, "syntax", f"more than {MAX_TOML_KEYS} keys; refused before parsing"
        )


# field -> (types, required)
#: a setting's type (``design.TYPES``) -> the TOML value types that hold it
TOML_TYPES = {
    "number": NUM,
    "integer": int,
    "bool": bool,
    "string": str,
    "choice": str,
    "numbers": list,
    "integers": list,
    "strings": list,
    "matrix": list,
    "mapping": dict,
    "records": list,
    "name-or-node": (str, int),
}


def _required(f) -> bool:
    return f.default is MISSING and f.default_factory is MISSING


def _derive_schema() -> dict:
    """table -> {key: (TOML types, required)}: the tables of ``design.TABLES`` from their
    field definitions, plus the top level and the tables of plain lists."""
    schema = {
        "": {"name": (str, True), "description": (str, False)},
        "nodal_masses": {"values": (list, True)},
        "outputs": {"coordinates": (list, True)},
        "interest": {"coordinates": (list, True)},
        "published": {"table2": (dict, False)},
    }
    for table, (cls, _) in TABLES.items():
        keys = schema.setdefault(table, {})
        for f in settings_fields(cls):
            if not f.metadata["file"]:
                continue
            entry = (TOML_TYPES[f.metadata["type"]], _required(f))
            sub, _, key = field_key(f).rpartition(".")
            if sub:
                keys[sub] = (dict, False)
                schema.setdefault(f"{table}.{sub}", {})[key] = entry
            else:
                keys[key] = entry
    return schema


# table -> {field: (types, required)}, derived from the field definitions (design.setting)
SCHEMA = _derive_schema()
TOP_TABLES = {t for t in SCHEMA if t and "." not in t}
ARRAY_TABLES = {t for t, (_, array) in TABLES.items() if array}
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


def _check_tables(value, schema_key: str, prefix: str, err) -> None:
    """Check a table (or an array of tables) and its sub-tables against the schema."""
    if schema_key in ARRAY_TABLES:
        if not isinstance(value, list) or not all(isinstance(x, dict) for x in value):
            err(prefix, "expected an array of tables ([[...]])")
        items = [(f"{prefix}[{i}]", item) for i, item in enumerate(value)]
    else:
        if not isinstance(value, dict):
            err(prefix, "expected a table")
        items = [(prefix, value)]
    for name, table in items:
        _check_table(table, schema_key, name, err)
        for key, sub in table.items():
            if f"{schema_key}.{key}" in SCHEMA:
                _check_tables(sub, f"{schema_key}.{key}", f"{name}.{key}", err)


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
            f"{path} line {rows[-1][2]}: not periodic: the last row (t = T) must repeat the "
            f"first value ({h[0]:g}), got {h[-1]:g}",
        )
    return tuple(t[:-1]), tuple(h[:-1])


# the multi-start search's settings, which the closed-form redefinition has no use for: a file
# that still sets them loads (they are read and dropped)
RETIRED = {
    "redefinition": (
        "allowed",
        "force_weight",
        "transient",
        "candidates",
        "max_iterations",
        "polish_iterations",
        "score_tolerance",
    )
}


def loads_model(text: str, path: str = "<model>", base: Path | None = None) -> FeederDesign:
    """Parse and validate model-file ``text``; ``base`` resolves relative file names."""
    lines = _Lines(text)

    def err(field, reason):
        raise ModelFileError(path, field, reason, lines.find(field))

    check_toml_shape(text, path)  # before the parser, which is quadratic in a key's depth
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise ModelFileError(path, "syntax", str(exc), int(m.group(1)) if m else None) from None
    except RecursionError:
        raise ModelFileError(path, "syntax", "nested too deeply") from None

    for table, keys in RETIRED.items():
        if isinstance(doc.get(table), dict):
            for k in keys:
                doc[table].pop(k, None)
    _check_table(doc, "", "", err)
    for t in REQUIRED_TABLES:
        if t not in doc:
            err(t, "missing required table")
    for key in SCHEMA:
        if key and "." not in key and key in doc:
            _check_tables(doc[key], key, key, err)

    try:
        design = _build(doc, base, err)
        from .solver.model.budget import check_budget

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


def _kwargs(cls, table: dict) -> dict:
    """The keyword arguments of ``cls`` from its model-file table (already checked against
    the schema): each field at its key, a sub-table's field under its sub-table, an array of
    tables as its records; giving one of a ``one_of`` group makes the others None."""
    kw, groups = {}, set()
    for f in settings_fields(cls):
        md = f.metadata
        if not md["file"]:
            continue
        *subs, key = field_key(f).split(".")
        src = table
        for sub in subs:
            src = src.get(sub, {})
        if key not in src:
            continue
        value = src[key]
        if md["type"] == "records":
            value = tuple(md["record"](**_kwargs(md["record"], item)) for item in value)
        kw[f.name] = value
        if md["one_of"]:
            groups.add(md["one_of"])
    for f in settings_fields(cls):
        if f.metadata["one_of"] in groups and f.name not in kw:
            kw[f.name] = None
    return kw


def _build(doc: dict, base: Path | None, err) -> FeederDesign:
    nodal = ()
    if "nodal_masses" in doc:
        nodal = _number_list(doc["nodal_masses"]["values"], "nodal_masses.values", err)
    rkw = _kwargs(ReferenceSettings, doc.get("reference", {}))
    if rkw.get("kind") == "samples":
        if "samples_file" not in rkw:
            err("reference.samples_file", "required when kind = 'samples'")
        p = Path(rkw["samples_file"])
        if not p.is_absolute() and base is not None:
            p = base / p
        t, hs = read_samples_csv(p)
        rkw["samples_t"], rkw["samples_h"] = t, hs
        rkw.setdefault("frequency_hz", 1.0 / (len(t) * (t[1] - t[0])))
    settings = {"reference": ReferenceSettings(**rkw)}
    for table, cls in SETTINGS_TABLES.items():
        if table in settings:
            continue
        kw = _kwargs(cls, doc.get(table, {}))
        if cls is DSMSettings and "omega" not in kw:
            # weights that mean the same on any reference (solver.dsm.default_omega)
            from .solver.dsm import default_omega

            kw["omega"] = default_omega(settings["reference"])
        settings[table] = cls(**kw)
    published = {
        str(k): tuple(_number_list(v, f"published.table2.{k}", err)) if isinstance(v, list) else v
        for k, v in doc.get("published", {}).get("table2", {}).items()
    }
    return FeederDesign(
        name=doc["name"],
        description=doc.get("description", ""),
        beam=Beam(**_kwargs(Beam, doc["beam"])),
        supports=tuple(Support(**_kwargs(Support, s)) for s in doc["supports"]),
        actuators=tuple(Actuator(**_kwargs(Actuator, a)) for a in doc["actuators"]),
        damping=Damping(**_kwargs(Damping, doc["damping"])),
        outputs=tuple(_strings(doc["outputs"]["coordinates"], "outputs.coordinates", err)),
        interest=tuple(
            _strings(doc.get("interest", {}).get("coordinates", []), "interest.coordinates", err)
        ),
        nodal_masses=nodal,
        published_table2=published,
        **settings,
    )


def _strings(value, name, err):
    for i, v in enumerate(value):
        if not isinstance(v, str):
            err(f"{name}[{i}]", f"expected a string, got {type(v).__name__}")
    return value


def load_model(path) -> FeederDesign:
    """Load and validate the model file at ``path``.

    Parameters
    ----------
    path : str or Path
        A model file (TOML, docs/model-file.md).

    Returns
    -------
    FeederDesign
        The frozen design.

    Raises
    ------
    ModelFileError
        A missing, unreadable or invalid file, naming the field and the reason.

    Examples
    --------
    >>> d = load_model("models/paper-feeder.toml")
    >>> d.beam.elements, d.outputs
    (4, ('y2', 'y4', 'xt'))
    >>> load_model("no-such.toml")
    Traceback (most recent call last):
    ...
    workbench.modelfile.ModelFileError: no-such.toml: file: no such file
    """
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


def _value(v, t: str) -> str:
    """A setting's value of type ``t`` as TOML (numbers written as floats)."""
    if t == "number":
        return _toml_value(float(v))
    if t == "numbers":
        return _toml_value([float(x) for x in v])
    if t == "matrix":
        return "[" + ", ".join(_toml_value([float(x) for x in row]) for row in v) + "]"
    if t in ("integers", "strings"):
        return _toml_value(list(v))
    return _toml_value(v)


def _table_lines(header: str, obj, defaults: bool) -> list[str]:
    """The lines of the table ``header`` (``[name]`` or ``[[name]]``) holding ``obj``, from
    its field definitions; None is not written, nor a default unless ``defaults``."""
    name = header.strip("[]")
    keys, subs, arrays = [], {}, []
    for f in settings_fields(type(obj)):
        md, v = f.metadata, getattr(obj, f.name)
        if not md["file"] or v is None:
            continue
        if not (defaults or _required(f) or md["write"] == "always" or v != field_default(f)):
            continue
        sub, _, key = field_key(f).rpartition(".")
        if md["type"] == "records":
            for item in v:
                arrays += _table_lines(f"[[{name}.{key}]]", item, defaults)
        elif md["type"] == "mapping":
            if v:
                subs.setdefault(key, []).extend(
                    f"{k} = {_toml_value(x if isinstance(x, str) else float(x))}"
                    for k, x in v.items()
                )
        elif sub:
            subs.setdefault(sub, []).append(f"{key} = {_value(v, md['type'])}")
        else:
            keys.append(f"{key} = {_value(v, md['type'])}")
    if not (keys or subs or arrays or defaults):
        return []
    lines = ["", header, *keys]
    for sub, body in subs.items():
        lines += ["", f"[{name}.{sub}]", *body]
    return lines + arrays


def dumps_model(
    design: FeederDesign, samples_file: str | None = None, *, defaults: bool = True
) -> str:
    """The model file (TOML) of ``design``: ``loads_model(dumps_model(d)) == d``.

    Every table is written from its field definitions (``design.setting``); ``defaults``
    False leaves out the fields equal to their default.  A sampled reference cannot be
    written inline: its samples go to ``samples_file`` (a CSV the caller writes from
    ``samples_csv``; default: the design's own), which the file names.
    """
    r = design.reference
    if samples_file is not None:
        r = replace(r, samples_file=samples_file)
    if r.kind == "samples" and not r.samples_file:
        raise ValueError(
            "reference.samples_file: a sampled reference needs a CSV file name to write"
        )
    lines = [f"name = {_toml_value(design.name)}"]
    if design.description:
        lines.append(f"description = {_toml_value(design.description)}")
    lines += _table_lines("[beam]", design.beam, defaults)
    for s in design.supports:
        lines += _table_lines("[[supports]]", s, defaults)
    for a in design.actuators:
        lines += _table_lines("[[actuators]]", a, defaults)
    values = [float(m) for m in design.nodal_masses]
    lines += ["", "[nodal_masses]", f"values = {_toml_value(values)}"]
    lines += _table_lines("[damping]", design.damping, defaults)
    lines += ["", "[outputs]", f"coordinates = {_toml_value(list(design.outputs))}"]
    lines += ["", "[interest]", f"coordinates = {_toml_value(list(design.interest))}"]
    for table in SETTINGS_TABLES:
        obj = r if table == "reference" else getattr(design, table)
        lines += _table_lines(f"[{table}]", obj, defaults)
    if design.published_table2:
        lines += ["", "[published.table2]"] + [
            f"{k} = {_toml_value([float(a), float(b)])}"
            for k, (a, b) in design.published_table2.items()
        ]
    return "\n".join(lines) + "\n"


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


def _md(text: str) -> str:
    return str(text).replace("|", "\\|")


def _shown(f) -> str:
    """A field's default as the reference shows it."""
    if _required(f):
        return "required"
    v = field_default(f)
    if v is None:
        return "none"
    if v == () or v == {}:
        return "empty"
    return f"`{_value(v, f.metadata['type'])}`"


def reference_markdown() -> str:
    """The model-file reference (Markdown): every table and field with its type, default,
    unit, bounds or choices and help, from the field definitions (``solver.model.schema.setting``).
    ``python -m workbench.modelfile --reference > docs/model-file.md`` writes it."""
    out = [
        "# Model-file reference",
        "",
        "<!-- generated by `python -m workbench.modelfile --reference > docs/model-file.md` "
        "from the field definitions in workbench/solver/model/; do not edit -->",
        "",
        "A model file is TOML.  Top level: `name` (a string, required) and `description`;",
        "`[nodal_masses] values` (one mass per tray node [kg], default all 0),",
        "`[outputs] coordinates` (the imposed outputs, Eq. 5: one per actuator, required),",
        "`[interest] coordinates` (the coordinates of interest) and `[published.table2]`",
        "(row -> [original, modified]: a publication's Table-2 figures, shown beside the",
        "study's).  Coordinates are named y1, phi1, ..., y_{Nb+1}, phi_{Nb+1}, xt, s1, ...",
        "An unknown key or a value of the wrong type is refused with the field's name and line.",
    ]
    for table, (cls, array) in TABLES.items():
        doc = " ".join((cls.__doc__ or "").split("\n\n")[0].split())
        out += [
            "",
            f"## `[[{table}]]`" if array else f"## `[{table}]`",
            "",
            _md(doc.replace("``", "`")),
            "",
        ]
        out += [
            "| key | type | default | unit | bounds / choices | description |",
            "|---|---|---|---|---|---|",
        ]
        for f in settings_fields(cls):
            md = f.metadata
            if not md["file"]:
                continue
            key = field_key(f)
            sub, _, last = key.rpartition(".")
            shown = f"`[{table}.{sub}]` `{last}`" if sub else f"`{key}`"
            if md["type"] == "mapping":
                shown = f"`[{table}.{key}]`"
            elif md["type"] == "records":
                shown = f"`[[{table}.{key}]]`"
            limits = md["bounds"] or ""
            if md["choices"]:
                limits = ", ".join(f"`{c}`" for c in md["choices"])
            help_text = md["help"]
            if md["one_of"]:
                help_text += f" (one of the `{md['one_of']}` group)"
            if md["write"] == "always":
                help_text += " (always written)"
            out.append(
                f"| {shown} | {TYPES[md['type']]} | {_md(_shown(f))} | {_md(md['unit'] or '')} "
                f"| {_md(limits)} | {_md(help_text)} |"
            )
    return "\n".join(out) + "\n"


if __name__ == "__main__":  # python -m workbench.modelfile --reference
    import sys

    if sys.argv[1:] != ["--reference"]:
        sys.exit("usage: python -m workbench.modelfile --reference > docs/model-file.md")
    sys.stdout.write(reference_markdown())
