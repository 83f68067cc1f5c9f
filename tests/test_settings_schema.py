"""Each settings field is defined once (``design.setting``): the model file's schema, reader
and writer, the dashboard's state and the model-file reference are derived from it.

Every field of every table gets a valid value other than its default and goes through the
writer and the reader (with and without the defaults written), and through the dashboard's
state; so a field forgotten in one of them fails here, by name."""

import math
import tomllib
from dataclasses import MISSING, replace
from pathlib import Path

import pytest

from workbench.app.fields import EDITED
from workbench.app.state import FIELD_ATTRS, SIDEBAR, STATE_FIELDS, DesignState, field_attr
from workbench.modelfile import (
    SCHEMA,
    ModelFileError,
    dumps_model,
    loads_model,
    reference_markdown,
    samples_csv,
)
from workbench.solver.model.budget import check_budget
from workbench.solver.model.design import TABLES
from workbench.solver.model.schema import (
    DesignError,
    check_value,
    field_default,
    field_key,
    settings_fields,
)

ROOT = Path(__file__).resolve().parents[1]

# values the generic choice below cannot find (a field whose other values need others)
EXPLICIT = {
    ("reference", "harmonics_energy"): {"harmonics_energy": 0.99, "harmonics_count": None},
    ("reference", "samples_file"): {"samples_file": "elsewhere.csv"},
    ("reference", "desired"): {"desired": {"y1": "throw", "xt": 1.5e-3, "phi3": "zero"}},
    ("redefinition", "allowed"): {"allowed": ("y2", "y4", "xt", "s1", "s2", "s3")},
    ("redefinition", "matrix"): {
        "matrix": tuple(tuple(float(j == i) for j in range(14)) for i in (2, 6, 10))
    },
    ("redefinition", "mode"): {"mode": "none"},
    ("yardsticks", "output_tolerances"): {"output_tolerances": (1e-5, 2e-5, 3e-5)},
    ("conveying", "nodes"): {"nodes": (1, 3)},
}
# edits that need other fields changed with them: (table, field) -> design -> (design, value)
LINKED = {
    # dsm.omega holds one weight per dominant harmonic (budget): the two change together
    ("reference", "kind"): lambda d: _linked(
        d,
        "kind",
        "sine",
        reference=replace(d.reference, kind="sine", harmonics_count=1),
        dsm=replace(d.dsm, omega=(1e5,)),
    ),
    ("reference", "harmonics_count"): lambda d: _linked(
        d,
        "harmonics_count",
        4,
        reference=replace(d.reference, harmonics_count=4),
        dsm=replace(d.dsm, omega=(1e5, 1e3, 1.0, 0.1)),
    ),
    ("beam", "elements"): lambda d: _linked(
        d, "elements", 5, beam=replace(d.beam, elements=5), nodal_masses=(0.0,) * 6
    ),
    ("actuators", "name"): lambda d: _linked(
        d,
        "name",
        "drive1",
        actuators=(replace(d.actuators[0], name="drive1"), *d.actuators[1:]),
        dsm=replace(
            d.dsm,
            variables=tuple(
                replace(v, target="drive1") if v.target == "a1" else v for v in d.dsm.variables
            ),
        ),
    ),
    ("supports", "name"): lambda d: _linked(  # a support's name is a variable's target
        d,
        "name",
        "kl2",
        supports=(replace(d.supports[0], name="kl2"), *d.supports[1:]),
        dsm=replace(
            d.dsm,
            variables=tuple(
                replace(v, target="kl2") if v.target == "kl" else v for v in d.dsm.variables
            ),
        ),
    ),
    ("dsm", "variables"): lambda d: _linked(
        d,
        "variables",
        None,
        dsm=replace(
            d.dsm, variables=(replace(d.dsm.variables[0], upper=4.0), *d.dsm.variables[1:])
        ),
    ),
}


def _linked(design, name, value, **changes):
    d = replace(design, **changes)
    return d, (d.dsm.variables if name == "variables" else value)


NOT_IN_FILE = {("reference", "samples_t"), ("reference", "samples_h")}  # read from samples_file


def _candidates(f, current):
    """Values of ``f`` to try (valid by its definition, most likely first); the caller keeps
    the first one that differs from the default and builds a design."""
    md, default = f.metadata, field_default(f)
    t = md["type"]
    if t == "bool":
        return [not default]
    if t == "choice":  # the current value last (it may be the only other one)
        return sorted((c for c in md["choices"] if c != default), key=lambda c: c == current)
    if t == "integer":
        base = current if current is not None else (default if default is not None else 1)
        return [base + 1, base + 2, max(1, base - 1)]
    if t == "number":
        base = current if current not in (None, 0) else default
        lo, hi = md["interval"][:2] if md["interval"] else (-math.inf, math.inf)
        out = []
        if base not in (None, 0):
            out += [base * 0.8, base * 1.25, base * 0.5, base * 2]
        if math.isfinite(lo) and math.isfinite(hi):
            out.append((lo + hi) / 2)
        out += [lo + 0.5 if math.isfinite(lo) else 0.5, 2.0, 1.5, 0.1]
        return out
    if t == "numbers":
        return [tuple(2.0 * x for x in (default or current))]
    return []


def _with(design, table, changes):
    """``design`` with ``changes`` in table ``table`` (a record table: its first row)."""
    if table in ("supports", "actuators"):
        rows = list(getattr(design, table))
        rows[0] = replace(rows[0], **changes)
        return replace(design, **{table: tuple(rows)})
    if table == "dsm.variables":
        rows = list(design.dsm.variables)
        rows[0] = replace(rows[0], **changes)
        return replace(design, dsm=replace(design.dsm, variables=tuple(rows)))
    return replace(design, **{table: replace(getattr(design, table), **changes)})


def _current(design, table, name):
    if table in ("supports", "actuators"):
        return getattr(getattr(design, table)[0], name)
    if table == "dsm.variables":
        return getattr(design.dsm.variables[0], name)
    return getattr(getattr(design, table), name)


def _edited(design, table, f):
    """``design`` with field ``f`` of ``table`` set to a valid non-default value."""
    current = _current(design, table, f.name)
    if (table, f.name) in LINKED:
        return LINKED[(table, f.name)](design)
    tries = [EXPLICIT[(table, f.name)]] if (table, f.name) in EXPLICIT else []
    tries += [{f.name: v} for v in _candidates(f, current)]
    if table in ("supports", "actuators", "dsm.variables") and f.metadata["type"] == "string":
        tries.append({f.name: f"{current}x"})
    if (table, f.name) == ("dsm.variables", "target"):
        tries = [{"target": "a2"}]
    if (table, f.name) == ("supports", "node"):
        tries = [{"node": 2}]
    for changes in tries:
        value = changes[f.name]
        if value == field_default(f):
            continue
        try:
            d = _with(design, table, changes)
            check_budget(d)
        except (DesignError, ValueError):
            continue
        return d, value
    raise AssertionError(f"{table}.{f.name}: no valid non-default value found")


def _every_field():
    for table, (cls, _) in TABLES.items():
        for f in settings_fields(cls):
            if (table, f.name) not in NOT_IN_FILE:
                yield pytest.param(table, f, id=f"{table}.{f.name}")


@pytest.mark.parametrize("table, f", list(_every_field()))
def test_every_field_round_trips_through_the_file_and_the_state(paper_design, table, f):
    design, value = _edited(paper_design, table, f)
    assert _current(design, table, f.name) == value != field_default(f)
    for defaults in (True, False):
        text = dumps_model(design, defaults=defaults)
        assert loads_model(text, "rt.toml") == design, (defaults, text)
    # the written file names the field at its key, in its table
    doc = tomllib.loads(dumps_model(design, defaults=False))
    node = doc
    path = table.split(".") + field_key(f).split(".")
    for part in path:
        node = node[0] if isinstance(node, list) else node
        assert part in node, f"{'.'.join(path)} is not written"
        node = node[part]
    # the dashboard's state: loaded and given back unchanged
    state = DesignState(design)
    assert state.to_design() == design
    edited = [(t, g) for t, g in STATE_FIELDS if t == table and g.name == f.name]
    if edited:
        shown = getattr(state, field_attr(table, f))
        assert (tuple(shown) if isinstance(shown, list) else shown) == value
        fresh = DesignState(paper_design)
        # a new N_b regenerates the nodal fields itself (DesignState._renode)
        with_it = {field_attr(table, f): list(value) if isinstance(value, tuple) else value}
        fresh.param.update(**with_it)
        assert getattr(getattr(fresh.to_design(), table), f.name) == value
        if f.name == "elements":
            assert len(fresh.nodal_masses) == value + 1


def test_a_sampled_reference_round_trips_with_its_csv(paper_design, tmp_path):
    import numpy as np

    t = tuple(float(x) for x in np.arange(64) / 64 / 35.0)
    h = tuple(float(x) for x in 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(64) / 64))
    d = replace(
        paper_design,
        reference=replace(paper_design.reference, kind="samples", samples_t=t, samples_h=h),
    )
    (tmp_path / "shape.csv").write_text(samples_csv(d))
    for defaults in (True, False):
        text = dumps_model(d, samples_file="shape.csv", defaults=defaults)
        back = loads_model(text, "rt.toml", base=tmp_path)
        assert back.reference.frequency_hz == 35.0 and back.reference.samples_file == "shape.csv"
        np.testing.assert_allclose(back.reference.samples_h, h, atol=1e-15)


def test_the_state_edits_exactly_the_fields_the_app_names():
    settings = {
        f"{t}.{f.name}"
        for t, (cls, array) in TABLES.items()
        if not array
        for f in settings_fields(cls)
    }
    assert set(EDITED) <= settings, sorted(set(EDITED) - settings)  # each names a setting
    assert {f"{t}.{f.name}" for t, f in STATE_FIELDS} == set(EDITED)
    attrs = [field_attr(t, f) for t, f in STATE_FIELDS]
    assert len(set(attrs)) == len(attrs)  # one attribute per field
    assert set(SIDEBAR) <= set(attrs) and "omega" not in SIDEBAR and "ref_kind" not in SIDEBAR
    # the CSS classes the browser tests and the docs use (f-<attr>)
    assert {"sigma", "ref_static", "soft_start_periods", "EI", "ts", "length"} <= set(SIDEBAR)
    for t, f in STATE_FIELDS:
        assert FIELD_ATTRS[f"{t}.{field_key(f)}"] == field_attr(t, f)


def test_every_field_has_a_definition_and_its_default_passes_its_checks():
    from dataclasses import fields

    for table, (cls, _) in TABLES.items():
        # every field given is a setting; the others are derived at construction, unhashed
        given = [f.name for f in fields(cls) if f.init]
        assert given == [f.name for f in settings_fields(cls)], table
        assert all(not f.compare for f in fields(cls) if not f.init), table
        for f in settings_fields(cls):
            md = f.metadata
            assert md["help"], f"{table}.{f.name} has no help text"
            if f"{table}.{f.name}" in EDITED:
                assert md["label"], f"{table}.{f.name} is shown without a label"
            assert "ui" not in md and "attr" not in md  # the dashboard's own is in app.fields
            if f.default is not MISSING or f.default_factory is not MISSING:
                check_value(f"{table}.{f.name}", field_default(f), md)


def _toml(doc: dict, prefix: str = "") -> str:
    """A small TOML writer for the test's edited documents."""

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + "}"
        return repr(v)

    plain = {k: v for k, v in doc.items() if not _is_table(v)}
    out = [f"{k} = {value(v)}" for k, v in plain.items()]
    for k, v in doc.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict) and k not in plain:
            out += ["", f"[{name}]", _toml(v, name + ".")]
        elif isinstance(v, list) and k not in plain:
            for item in v:
                out += ["", f"[[{name}]]", _toml(item, name + ".")]
    return "\n".join(out)


def _is_table(v) -> bool:
    return isinstance(v, dict) or (
        isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)
    )


WRONG = {
    "number": "text",
    "integer": 1.5,
    "bool": 1,
    "string": 1,
    "choice": 1,
    "numbers": 1,
    "integers": 1,
    "strings": 1,
    "matrix": 1,
    "mapping": 1,
    "records": 1,
    "name-or-node": 1.5,
}


def _schema_cases():
    for table, (cls, array) in TABLES.items():
        for f in settings_fields(cls):
            if f.metadata["file"]:
                yield pytest.param(table, array, f, id=f"{table}.{field_key(f)}")


@pytest.fixture(scope="module")
def paper_doc():
    return tomllib.loads((ROOT / "models" / "paper-feeder.toml").read_text())


@pytest.mark.parametrize("table, array, f", list(_schema_cases()))
def test_the_schema_refuses_a_wrong_type_and_an_unknown_key_by_name(paper_doc, table, array, f):
    import copy

    def spot(doc):
        *parents, last = table.split(".")
        node = doc
        for p in parents:
            node = node.setdefault(p, {})
        node = node.setdefault(last, [{}] if array else {})
        node = node[0] if array else node
        where = f"{table}[0]" if array else table
        *subs, key = field_key(f).split(".")
        for s in subs:
            node = node.setdefault(s, {})
            where += f".{s}"
        return node, key, where

    doc = copy.deepcopy(paper_doc)
    node, key, where = spot(doc)
    node[key] = WRONG[f.metadata["type"]]
    with pytest.raises(ModelFileError) as exc:
        loads_model(_toml(doc), "bad.toml")
    assert exc.value.field == f"{where}.{key}" and "expected" in exc.value.reason, str(exc.value)
    doc = copy.deepcopy(paper_doc)
    node, key, where = spot(doc)
    node["no_such_key"] = 1.0
    with pytest.raises(ModelFileError) as exc:
        loads_model(_toml(doc), "bad.toml")
    assert exc.value.field == f"{where}.no_such_key" and "unknown field" in exc.value.reason


def test_the_schema_is_the_definitions():
    for table, (cls, _) in TABLES.items():
        keys = {field_key(f).split(".")[0] for f in settings_fields(cls) if f.metadata["file"]}
        assert set(SCHEMA[table]) == keys, table
    assert set(SCHEMA["reference.harmonics"]) == {"count", "energy"}


def test_the_model_file_reference_is_current():
    """docs/model-file.md is generated: ``python -m workbench.modelfile --reference``."""
    text = reference_markdown()
    for table, (cls, _) in TABLES.items():
        assert f"`[{table}]`" in text or f"`[[{table}]]`" in text
        for f in settings_fields(cls):
            if f.metadata["file"]:
                last = field_key(f).split(".")[-1]
                assert f"`{last}`" in text or f".{last}]" in text, f.name
    assert (ROOT / "docs" / "model-file.md").read_text() == text, (
        "docs/model-file.md is stale: python -m workbench.modelfile --reference "
        "> docs/model-file.md"
    )
