"""The settings engine: one definition per field (:func:`setting`) and the generic checks.

Each field of a model's settings is defined once, by :func:`setting`: its type, default,
unit, bounds or choices, label, help and the range this tool computes with.  The model file's
schema, reader and writer (``modelfile``), its reference (``docs/model-file.md``), the budget
(``model.budget``) and the dashboard's state (``app.state``) are derived from these
definitions.  Values are checked generically from them (:func:`check_fields`); a bad value
raises :class:`DesignError` naming the field, so that the model-file loader can add the
file's line.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, field, fields

__all__ = [
    "AT_LEAST_1",
    "NONNEGATIVE",
    "POSITIVE",
    "TYPES",
    "DesignError",
    "check_fields",
    "check_value",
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
    limit: int | None = None,
    magnitude: tuple[float, float] | None = None,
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
    (the wording people read).  The budget (``model.budget``): ``limit`` the largest count
    this tool accepts (work grows with it), ``magnitude`` the (least, largest) |value| it
    computes with.  The model file: ``key`` the
    spelling in its table (``"harmonics.count"``: a sub-table), ``one_of`` a group of
    alternatives (giving one makes the others None), ``write`` ``"always"`` when absence
    means something else than the default, ``file=False`` not in the file (derived),
    ``index_from`` the first index in an entry's error name, ``optional`` None allowed (by
    default when the default is None).  Generic checks (type, finite, bounds, choice, None
    when optional) are made from this by :func:`check_fields`; only cross-field checks are
    written by hand."""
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
        "limit": limit,
        "magnitude": magnitude,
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


POSITIVE, NONNEGATIVE, AT_LEAST_1 = "(0, inf)", "[0, inf)", "[1, inf)"
