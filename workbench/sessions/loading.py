"""Loading a session folder (every run checked) and listing a sessions folder."""

from __future__ import annotations

from pathlib import Path

from ..runs import RUN_KINDS
from .files import _clean_at_open, _read_arrays, _read_manifest
from .objects import Run, Session
from .paths import MAX_SESSION_ARRAY_BYTES, NAME_RE, RUN_ID_RE, SessionError, check_name

_RUN_FIELDS = (
    ("settings", dict),
    ("timings", dict),
    ("summary", dict),
    ("status", str),
    ("message", str),
    ("created", str),
)


def load_session(path, arrays: bool = True, verify: bool | None = None) -> Session:
    """Load the session folder ``path`` (migrating an older schema in memory).

    ``arrays=False``: every run and array file checked as with them, but no array decompressed;
    each run keeps its file and its arrays' shapes (``Run.array_shapes``), not the arrays (what
    an append needs: it adds runs and re-writes the manifest).  ``verify=False`` skips reading
    the members through for their CRC (a listing that prints summaries only).  All the runs'
    arrays together may declare at most :data:`MAX_SESSION_ARRAY_BYTES`."""
    path = Path(path)
    if path.is_symlink():
        raise SessionError(f"session {path.name!r}: is a link, not a session folder")
    if not path.is_dir():
        raise SessionError(f"session {str(path)!r}: no such session folder")
    doc = _read_manifest(path)
    check_name(path.name)
    _clean_at_open(path)
    from ..modelfile import check_toml_shape

    # a crafted model text is refused before anything parses it (the parser is quadratic in a
    # key's depth), whether the session's or a run's
    check_toml_shape(doc["model"]["text"], f"session {path.name!r} model")
    for i, e in enumerate(doc["runs"]):
        m = e.get("model") if isinstance(e, dict) else None
        if isinstance(m, dict) and isinstance(m.get("text"), str):
            check_toml_shape(m["text"], f"session {path.name!r} run {i + 1} model")
    s = Session(
        name=path.name,
        model_text=doc["model"]["text"],
        model_source=str(doc["model"].get("source", "")),
        settings=doc["settings"],
        revision=doc["revision"],
        created=str(doc.get("created", "")),
        workbench_version=str(doc.get("workbench_version", "")),
    )
    seen = set()
    budget = {"left": MAX_SESSION_ARRAY_BYTES}
    for i, e in enumerate(doc["runs"]):
        where = f"session {path.name!r} run {i + 1}"
        if not isinstance(e, dict) or e.get("kind") not in RUN_KINDS:
            raise SessionError(
                f"{where}: not a run record (kind must be one of {', '.join(RUN_KINDS)})"
            )
        rid = e.get("id", f"run-{i + 1:04d}")
        if not isinstance(rid, str) or not RUN_ID_RE.fullmatch(rid):
            raise SessionError(f"{where}: run id {rid!r} is not of the form run-NNNN; refused")
        if rid in seen:
            raise SessionError(f"{where}: run id {rid} appears twice")
        seen.add(rid)
        for key, typ in _RUN_FIELDS:
            if key in e and not isinstance(e[key], typ):
                raise SessionError(f"{where}: field {key!r} is not a {typ.__name__}")
        got = _read_arrays(path, e, where, load=arrays, verify=verify, budget=budget)
        model = e.get("model")
        if not isinstance(model, dict) or not isinstance(model.get("text"), str):
            raise SessionError(f"{where}: field 'model.text' (the run's design) is missing")
        s.runs.append(
            Run(
                id=rid,
                kind=e["kind"],
                settings=e.get("settings", {}),
                status=e.get("status", ""),
                message=e.get("message", ""),
                timings=e.get("timings", {}),
                summary=e.get("summary", {}),
                arrays=got if arrays else {},
                created=e.get("created", ""),
                arrays_file=e.get("arrays"),
                fp_path=str(e.get("fp_path", "")),
                array_shapes=None if arrays else got,
                model_text=model["text"],
            )
        )
    s._loaded_revision = doc["revision"]
    return s


def list_sessions(root="sessions") -> list[dict]:
    """Sessions under ``root`` with name, revision, run count and modification time."""
    root = Path(root)
    out = []
    if not root.is_dir():
        return out
    for p in sorted(root.iterdir()):
        if p.is_symlink() or not p.is_dir() or not NAME_RE.fullmatch(p.name):
            continue
        try:
            doc = _read_manifest(p)
            out.append(
                {
                    "name": p.name,
                    "revision": doc["revision"],
                    "runs": len(doc["runs"]),
                    "modified": str(doc.get("modified", "")),
                    "ok": True,
                }
            )
        except SessionError as exc:
            out.append({"name": p.name, "ok": False, "error": str(exc)})
        except Exception as exc:  # noqa: BLE001 -- one bad session must never hide the others
            out.append(
                {
                    "name": p.name,
                    "ok": False,
                    "error": f"session {p.name!r}: unreadable ({type(exc).__name__})",
                }
            )
    return out
