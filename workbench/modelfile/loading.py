"""Loading a model file into a validated design, each error naming its field and line."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from ..solver.model.design import FeederDesign
from ..solver.model.schema import DesignError, field_key, settings_fields
from ..solver.model.settings import SETTINGS_TABLES, DSMSettings, ReferenceSettings
from ..solver.model.structure import Actuator, Beam, Damping, Support
from .limits import MAX_MODEL_BYTES, ModelFileError, check_toml_shape, read_limited
from .samples import read_samples_csv
from .schema import REQUIRED_TABLES, SCHEMA, _check_table, _check_tables, _Lines, _number_list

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
    """Parse and validate model-file ``text`` (the TOML of docs/model-file.md).

    Parameters
    ----------
    text : str
        The model file's content.
    path : str, optional
        The name the errors give the file.
    base : Path, optional
        The folder relative file names (``reference.samples_file``) are read from.

    Returns
    -------
    FeederDesign
        The frozen design.

    Raises
    ------
    ModelFileError
        Invalid TOML or content, naming the field, the reason and the line.

    Examples
    --------
    >>> from pathlib import Path
    >>> text = Path("models/paper-feeder.toml").read_text()
    >>> loads_model(text).beam.elements
    4
    >>> try:
    ...     loads_model(text.replace("elements = 4", "elements = -4"), "feeder.toml")
    ... except ModelFileError as exc:
    ...     print(exc)
    feeder.toml:9: beam.elements: must be at least 1, got -4
    """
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
        from ..solver.model.budget import check_budget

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
            # weights that mean the same on any reference (solver.dsm.problem.default_omega)
            from ..solver.dsm.problem import default_omega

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
    >>> try:
    ...     load_model("no-such.toml")
    ... except ModelFileError as exc:
    ...     print(exc)
    no-such.toml: file: no such file
    """
    p = Path(path)
    try:
        text = read_limited(p, MAX_MODEL_BYTES)
    except FileNotFoundError:
        raise ModelFileError(str(path), "file", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelFileError(str(path), "file", f"cannot read: {exc}") from None
    return loads_model(text, str(path), base=p.parent)
