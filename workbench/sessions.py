"""Sessions: save, load, migrate and replay what-if studies.

A session is a folder ``ROOT/NAME/`` holding ``manifest.json`` and ``runs/<id>.npz``:

* the manifest (UTF-8 JSON) has an integer ``schema``, the ``workbench_version`` that wrote
  it, a ``revision`` counter, the model itself (its TOML text, not a path), the session's
  settings and a list of runs (``solve``, ``dsm`` or ``study``), each with its settings,
  status, message, timings and result summary (the CLI's JSON documents);
* each run's arrays (time series, forces, motion, DSM changes) live in their own ``.npz``,
  read with ``allow_pickle=False``; run files are written once under a fresh name and never
  overwritten.

Saving writes new run files first, then the manifest through a temporary sibling and an
atomic rename, so an interrupted save leaves the previous version whole.  A save refuses to
overwrite a session whose revision changed since it was loaded.  Older schemas are brought
up to date by an ordered chain of migrations; a newer schema is refused.  Names are plain
(letters, digits, ``-``, ``_``, ``.``), stay inside the sessions folder and never follow links.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .atomic import atomic_path, write_json_atomic

__all__ = [
    "SCHEMA",
    "SessionError",
    "SessionConflict",
    "Run",
    "Session",
    "list_sessions",
    "load_session",
    "delete_session",
    "export_session",
    "session_path",
    "replay",
]

SCHEMA = 2
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")
RUN_KINDS = ("solve", "dsm", "study", "tradeoff")


class SessionError(ValueError):
    """A session that cannot be read or written; the message says which and why."""


class SessionConflict(SessionError):
    """The session on disk changed since it was loaded."""


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


def check_name(name: str) -> str:
    if not isinstance(name, str) or not NAME_RE.match(name) or ".." in name:
        raise SessionError(f"session name {name!r}: use 1-64 letters, digits, '.', '-' or '_' (no path, no '..')")
    return name


def session_path(root, name: str) -> Path:
    """ROOT/NAME, refused if it would leave ROOT or pass through a link."""
    check_name(name)
    root = Path(root)
    if root.is_symlink():
        raise SessionError(f"sessions folder {root}: is a link")
    p = root / name
    if p.is_symlink():
        raise SessionError(f"session {name!r}: is a link, not a session folder")
    if os.path.commonpath([os.path.realpath(root), os.path.realpath(p)]) != os.path.realpath(root):
        raise SessionError(f"session {name!r}: leaves the sessions folder")
    return p


# ------------------------------------------------------------------ migrations
def _migrate_1_to_2(doc: dict) -> dict:
    """Schema 1 kept the model as ``model_toml``, no revision, runs without id/status/timings."""
    out = {
        "schema": 2,
        "workbench_version": doc.get("workbench_version", "0.0"),
        "name": doc["name"],
        "revision": 0,
        "created": doc.get("created", ""),
        "modified": doc.get("created", ""),
        "model": {"text": doc["model_toml"], "source": doc.get("model_source", "")},
        "settings": {},
        "runs": [],
    }
    for i, r in enumerate(doc.get("runs", []), start=1):
        out["runs"].append(
            {
                "id": f"run-{i:04d}",
                "kind": r["kind"],
                "settings": r.get("settings", {}),
                "status": "ok" if r.get("result", {}).get("success", True) else "failed",
                "message": r.get("result", {}).get("message", ""),
                "timings": r.get("result", {}).get("timings", {}),
                "summary": r.get("result", {}),
                "arrays": r.get("arrays"),
                "created": doc.get("created", ""),
            }
        )
    return out


MIGRATIONS = {1: _migrate_1_to_2}


def migrate(doc: dict, where: str) -> dict:
    """Bring a manifest up to ``SCHEMA`` through the ordered chain of migrations."""
    v = doc.get("schema", doc.get("version"))
    if isinstance(v, bool) or not isinstance(v, int):
        raise SessionError(f"{where}: manifest has no integer schema version")
    if v > SCHEMA:
        raise SessionError(f"{where}: schema {v} was written by a newer workbench; this one reads schemas up to {SCHEMA}")
    while v < SCHEMA:
        if v not in MIGRATIONS:
            raise SessionError(f"{where}: no migration from schema {v}")
        try:
            doc = MIGRATIONS[v](doc)
        except (KeyError, TypeError) as exc:
            raise SessionError(f"{where}: schema {v} manifest is incomplete ({exc})") from None
        v = doc["schema"]
    return doc


# ------------------------------------------------------------------- objects
@dataclass
class Run:
    """One recorded run: its kind, settings, status, timings, summary and arrays."""

    id: str
    kind: str
    settings: dict
    status: str
    message: str
    timings: dict
    summary: dict
    arrays: dict = field(default_factory=dict)
    created: str = ""
    arrays_file: str | None = None

    def manifest_entry(self) -> dict:
        return {
            "id": self.id,
            "kind": self.kind,
            "settings": self.settings,
            "status": self.status,
            "message": self.message,
            "timings": self.timings,
            "summary": self.summary,
            "arrays": self.arrays_file,
            "array_shapes": {k: list(np.shape(v)) for k, v in self.arrays.items()},
            "created": self.created,
        }


@dataclass
class Session:
    """A what-if session: the model (inline TOML), settings and runs."""

    name: str
    model_text: str
    model_source: str = ""
    settings: dict = field(default_factory=dict)
    runs: list = field(default_factory=list)
    revision: int = 0
    created: str = field(default_factory=_now)
    workbench_version: str = __version__
    _loaded_revision: int | None = None

    def __post_init__(self):
        check_name(self.name)

    def design(self):
        """The session's model as a :class:`FeederDesign` (validated)."""
        from .modelfile import loads_model

        return loads_model(self.model_text, f"session {self.name} (model)")

    def new_run_id(self) -> str:
        used = {r.id for r in self.runs}
        i = len(self.runs) + 1
        while f"run-{i:04d}" in used:
            i += 1
        return f"run-{i:04d}"

    def add_run(self, kind: str, settings: dict, status: str, message: str, timings: dict, summary: dict, arrays: dict) -> Run:
        if kind not in RUN_KINDS:
            raise SessionError(f"run kind {kind!r}: one of {', '.join(RUN_KINDS)}")
        run = Run(id=self.new_run_id(), kind=kind, settings=dict(settings), status=status, message=message, timings=dict(timings),
                  summary=summary, arrays={k: np.asarray(v) for k, v in arrays.items()}, created=_now())
        self.runs.append(run)
        return run

    # ------------------------------------------------------------------ save
    def manifest(self) -> dict:
        return {
            "schema": SCHEMA,
            "workbench_version": __version__,
            "name": self.name,
            "revision": self.revision,
            "created": self.created,
            "modified": _now(),
            "model": {"text": self.model_text, "source": self.model_source},
            "settings": self.settings,
            "runs": [r.manifest_entry() for r in self.runs],
        }

    def save(self, root="sessions", *, force: bool = False) -> Path:
        """Write the session atomically; refuse if it changed on disk since it was loaded."""
        path = session_path(root, self.name)
        man_path = path / "manifest.json"
        on_disk = None
        if man_path.exists():
            try:
                on_disk = _read_manifest(path)["revision"]
            except SessionError:
                if not force:
                    raise
        if on_disk is not None and not force and on_disk != self._loaded_revision:
            if self._loaded_revision is None:
                raise SessionConflict(f"session {self.name!r} already exists (revision {on_disk}); load it first or choose another name")
            raise SessionConflict(
                f"session {self.name!r} changed on disk since it was loaded (revision {self._loaded_revision} -> {on_disk}); "
                "reload it, or save under another name"
            )
        path.mkdir(parents=True, exist_ok=True)
        (path / "runs").mkdir(exist_ok=True)
        for run in self.runs:
            if run.arrays_file is None and run.arrays:
                run.arrays_file = _write_arrays(path / "runs", run.id, run.arrays)
        self.revision = (on_disk or 0) + 1 if on_disk is not None else max(self.revision, 0) + 1
        doc = self.manifest()
        write_json_atomic(man_path, doc, indent=1)
        self._loaded_revision = self.revision
        _collect_garbage(path, {r.arrays_file for r in self.runs if r.arrays_file})
        return path


def _write_arrays(folder: Path, run_id: str, arrays: dict) -> str:
    """A fresh file name for the run's arrays, written atomically."""
    for n in range(1000):
        name = f"{run_id}.npz" if n == 0 else f"{run_id}-{n}.npz"
        if not (folder / name).exists():
            break
    with atomic_path(folder / name) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return f"runs/{name}"


def _collect_garbage(path: Path, keep: set) -> None:
    """Remove run files no longer referenced (after the manifest that drops them is written)."""
    for f in (path / "runs").glob("*.npz"):
        if f"runs/{f.name}" not in keep:
            f.unlink()


# ------------------------------------------------------------------- loading
def _read_manifest(path: Path) -> dict:
    man = path / "manifest.json"
    where = f"session {path.name!r}"
    if man.is_symlink():
        raise SessionError(f"{where}: manifest.json is a link")
    try:
        text = man.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SessionError(f"{where}: no manifest.json (not a session folder)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SessionError(f"{where}: cannot read manifest.json: {exc}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SessionError(f"{where}: manifest.json is corrupt or truncated (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(doc, dict):
        raise SessionError(f"{where}: manifest.json is not a JSON object")
    doc = migrate(doc, where)
    for key, typ in (("name", str), ("revision", int), ("model", dict), ("runs", list), ("settings", dict)):
        if not isinstance(doc.get(key), typ) or isinstance(doc.get(key), bool):
            raise SessionError(f"{where}: manifest field {key!r} is missing or not a {typ.__name__}")
    if not isinstance(doc["model"].get("text"), str):
        raise SessionError(f"{where}: manifest field 'model.text' is missing")
    return doc


def _read_arrays(path: Path, entry: dict, where: str) -> dict:
    rel = entry.get("arrays")
    if rel is None:
        return {}
    if not isinstance(rel, str) or not re.fullmatch(r"runs/[A-Za-z0-9._-]+\.npz", rel):
        raise SessionError(f"{where}: array file {rel!r} is not a run file of this session")
    f = path / rel
    if f.is_symlink() or not f.is_file():
        raise SessionError(f"{where}: array file {rel} is missing")
    try:
        with np.load(f, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except ValueError as exc:
        raise SessionError(f"{where}: array file {rel} holds objects that would need pickle: refused ({exc})") from None
    except (OSError, EOFError, Exception) as exc:  # zipfile.BadZipFile and friends
        raise SessionError(f"{where}: array file {rel} is corrupt ({type(exc).__name__})") from None
    shapes = entry.get("array_shapes")
    if isinstance(shapes, dict):
        for k, shp in shapes.items():
            if k not in arrays:
                raise SessionError(f"{where}: array {k!r} is missing from {rel}")
            if list(arrays[k].shape) != list(shp):
                raise SessionError(f"{where}: array {k!r} in {rel} has shape {list(arrays[k].shape)}, the manifest says {shp}")
    return arrays


def load_session(path) -> Session:
    """Load the session folder ``path`` (migrating an older schema in memory)."""
    path = Path(path)
    if path.is_symlink():
        raise SessionError(f"session {path.name!r}: is a link, not a session folder")
    if not path.is_dir():
        raise SessionError(f"session {str(path)!r}: no such session folder")
    doc = _read_manifest(path)
    s = Session(name=check_name(path.name), model_text=doc["model"]["text"], model_source=doc["model"].get("source", ""),
                settings=doc["settings"], revision=doc["revision"], created=doc.get("created", ""),
                workbench_version=doc.get("workbench_version", ""))
    for i, e in enumerate(doc["runs"]):
        where = f"session {path.name!r} run {i + 1}"
        if not isinstance(e, dict) or e.get("kind") not in RUN_KINDS:
            raise SessionError(f"{where}: not a run record (kind must be one of {', '.join(RUN_KINDS)})")
        arrays = _read_arrays(path, e, where)
        s.runs.append(Run(id=str(e.get("id", f"run-{i + 1:04d}")), kind=e["kind"], settings=e.get("settings", {}), status=e.get("status", ""),
                          message=e.get("message", ""), timings=e.get("timings", {}), summary=e.get("summary", {}), arrays=arrays,
                          created=e.get("created", ""), arrays_file=e.get("arrays")))
    s._loaded_revision = doc["revision"]
    return s


def list_sessions(root="sessions") -> list[dict]:
    """Sessions under ``root`` with name, revision, run count and modification time."""
    root = Path(root)
    out = []
    if not root.is_dir():
        return out
    for p in sorted(root.iterdir()):
        if p.is_symlink() or not p.is_dir() or not NAME_RE.match(p.name):
            continue
        try:
            doc = _read_manifest(p)
            out.append({"name": p.name, "revision": doc["revision"], "runs": len(doc["runs"]), "modified": doc.get("modified", ""), "ok": True})
        except SessionError as exc:
            out.append({"name": p.name, "ok": False, "error": str(exc)})
    return out


def delete_session(root, name: str) -> None:
    path = session_path(root, name)
    if not (path / "manifest.json").is_file():
        raise SessionError(f"session {name!r}: no such session")
    shutil.rmtree(path)


def export_session(root, name: str, dest) -> Path:
    """Copy a session into a zip archive at ``dest`` (written atomically)."""
    path = session_path(root, name)
    load_session(path)  # refuse to export a corrupt session
    dest = Path(dest)
    if dest.suffix != ".zip":
        dest = dest.with_suffix(".zip")
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmpdir = Path(tempfile.mkdtemp(prefix=".export-", dir=dest.parent))
    try:
        base = shutil.make_archive(str(tmpdir / name), "zip", root_dir=path.parent, base_dir=name)
        os.replace(base, dest)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
    return dest


# ------------------------------------------------------------------- replay
def _numbers(doc, prefix=""):
    """Flatten a JSON summary into {dotted path: number} for comparison."""
    out = {}
    if isinstance(doc, dict):
        for k, v in doc.items():
            if k in ("timings", "seconds"):
                continue
            out.update(_numbers(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.update(_numbers(v, f"{prefix}[{i}]"))
    elif isinstance(doc, (int, float)) and not isinstance(doc, bool):
        out[prefix] = float(doc)
    return out


def compare_summaries(old: dict, new: dict, rtol: float = 1e-6, atol: float = 1e-12) -> list[str]:
    """Differences beyond tolerance between two run summaries (paths and values)."""
    a, b = _numbers(old), _numbers(new)
    diffs = []
    for k in sorted(set(a) | set(b)):
        if k not in a or k not in b:
            diffs.append(f"{k}: only in {'the saved run' if k in a else 'the recomputation'}")
            continue
        if not np.isclose(a[k], b[k], rtol=rtol, atol=atol):
            diffs.append(f"{k}: saved {a[k]:.9g}, recomputed {b[k]:.9g}")
    return diffs


def replay(session: Session, recompute: bool = False, rtol: float = 1e-6):
    """Each run's saved summary, and with ``recompute`` the differences of a fresh computation."""
    from .runs import execute

    results = []
    for run in session.runs:
        entry = {"run": run, "differences": None}
        if recompute:
            status, message, timings, summary, arrays = execute(session.design(), run.kind, run.settings)
            entry["differences"] = compare_summaries(run.summary, summary, rtol=rtol)
            from .runs import SERIES_KEYS

            for k in sorted(set(run.arrays) | set(arrays)):
                if k not in run.arrays and k in arrays and any(k == p + s for p in ("", "original_", "modified_") for s in SERIES_KEYS):
                    continue  # a series a run saved before the series schema does not hold: not a difference
                if k not in run.arrays or k not in arrays:
                    entry["differences"].append(f"array {k}: only in {'the saved run' if k in run.arrays else 'the recomputation'}")
                    continue
                if np.asarray(arrays[k]).dtype.kind in "USO":  # labels (e.g. error_labels): equal or not
                    if [str(x) for x in np.ravel(run.arrays[k])] != [str(x) for x in np.ravel(arrays[k])]:
                        entry["differences"].append(f"array {k}: saved {list(np.ravel(run.arrays[k]))}, recomputed {list(np.ravel(arrays[k]))}")
                    continue
                a, b = np.asarray(run.arrays[k], float), np.asarray(arrays[k], float)
                if a.shape != b.shape:
                    entry["differences"].append(f"array {k}: saved shape {a.shape}, recomputed {b.shape}")
                elif a.size and np.abs(a - b).max() > rtol * max(np.abs(b).max(), 1e-300) + 1e-12:
                    entry["differences"].append(f"array {k}: differs by {np.abs(a - b).max():.3g} (peak {np.abs(b).max():.3g})")
            if status != run.status:
                entry["differences"].insert(0, f"status: saved {run.status}, recomputed {status} ({message})")
        results.append(entry)
    return results
