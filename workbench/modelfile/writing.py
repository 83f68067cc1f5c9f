"""Writing a design back as a model file, and the model file's reference (Markdown)."""

from __future__ import annotations

import json
from dataclasses import replace

from ..solver.model.design import TABLES, FeederDesign
from ..solver.model.schema import TYPES, field_default, field_key, settings_fields
from ..solver.model.settings import SETTINGS_TABLES
from .schema import _required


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

    Every table is written from its field definitions (``solver.model.schema.setting``);
    ``defaults`` False leaves out the fields equal to their default.  A sampled reference cannot be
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
