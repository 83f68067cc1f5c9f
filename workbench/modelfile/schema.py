"""The model file's schema, derived from the design's dataclasses, and its table checks."""

from __future__ import annotations

import re
from dataclasses import MISSING

from ..solver.model.design import TABLES
from ..solver.model.schema import field_key, settings_fields
from .limits import NUM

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


# table -> {field: (types, required)}, derived from the field definitions (solver's ``setting``)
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
