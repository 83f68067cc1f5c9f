"""Sessions: save, load, migrate and replay what-if studies.

A session is a folder ``ROOT/NAME/`` holding ``manifest.json`` and ``runs/<id>.npz``:

* the manifest (UTF-8 JSON) has an integer ``schema``, the ``workbench_version`` that wrote
  it, a ``revision`` counter, the model itself (its TOML text, not a path: the design being
  edited), the session's settings and the list of every run in the order they were made
  (``solve``, ``dsm``, ``study``, ...), each with the model it was computed with (its own
  ``model.text``: a run belongs to its design, not to the session's latest edit), its settings,
  status, message, timings and result summary (the CLI's JSON documents);
* each run's arrays (time series, forces, motion, DSM changes) live in their own ``.npz``,
  read with ``allow_pickle=False``; run files are written once under a fresh name and never
  overwritten.

Saving writes new run files first, then the manifest through a temporary sibling and an
atomic rename, so an interrupted save leaves the previous version whole.  A save refuses to
overwrite a session whose revision changed since it was loaded.  Older schemas are brought
up to date by an ordered chain of migrations; a newer schema is refused.  Names are plain
(letters, digits, ``-``, ``_``, ``.``), stay inside the sessions folder and never follow links.

Safety (issue 16):

* every save, append and delete holds an OS lock (``fcntl.flock`` on ``ROOT/.NAME.lock``, a
  file beside the session folder that is never deleted, so a delete cannot split the lock)
  across read-check-write: the revision check happens inside the lock, so two processes can
  never both think they saved; :func:`append_run` re-reads the session inside the lock and
  appends, so concurrent appends all land.  The clean-up of unreferenced run files runs inside
  the same lock, right after the manifest that is the only reference is written.
* run ids match ``run-NNNN``; every path is built inside the session folder and checked
  after resolving links (a linked ``runs/`` or ``recordings/`` folder is refused for reading
  and writing; an export zips regular files only, never what a link points to).
* an ``.npz`` member's shape, dtype and size are read from its header (and the zip's declared
  sizes) before anything is decompressed: a member declaring more than
  :data:`MAX_RUN_FILE_BYTES` in all, or more than its array needs, is refused.
* the manifest is read with a size limit (:data:`MAX_MANIFEST_BYTES`) and a nesting limit
  (:data:`MAX_MANIFEST_DEPTH`); a bad session is listed as bad, alone.
* temporary files of a killed save (our own ``.manifest.json.*.tmp``/``.run-*.npz.*.tmp``
  names) are removed by the next save or load that gets the lock, whatever their age (every
  save holds the lock, so none is live); a recording's once older than
  :data:`STALE_TMP_SECONDS`.
* files are opened without blocking and must be regular files (``atomic.open_regular``): a
  FIFO named ``manifest.json`` is listed as a bad session, it never hangs the reader.
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import json
import os
import re
import shutil
import stat
import time
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .atomic import NotRegularFileError, atomic_path, open_regular, write_json_atomic
from .runs import RUN_KINDS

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
    "session_file",
    "session_lock",
    "append_run",
    "append_runs",
    "delete_run",
    "replay",
]

SCHEMA = 3
USER_SESSIONS = "user-sessions"  # where the dashboard saves (git ignores it), the CLI's default
SHIPPED_SESSIONS = Path(__file__).resolve().parents[1] / "sessions"  # shipped, read-only
NAME_RE = re.compile(
    r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}"
)  # always used with fullmatch (``$`` accepts a final newline)
RUN_ID_RE = re.compile(r"run-[0-9]{4,9}")
ARRAYS_RE = re.compile(r"runs/[A-Za-z0-9][A-Za-z0-9._-]{0,80}\.npz")
TMP_RE = re.compile(
    r"\.(manifest\.json|[A-Za-z0-9][A-Za-z0-9._-]{0,80}\.(npz|rrd))\.[A-Za-z0-9_]{6,12}\.tmp"
)
MAX_MANIFEST_BYTES = 64 * 2**20  # the paper's study: 0.1 MB
MAX_MANIFEST_DEPTH = 40  # nesting of the manifest's JSON (the deepest summary: about 8)
MAX_RUN_FILE_BYTES = (
    2 * 2**30
)  # declared uncompressed size of one run's arrays (the paper's study: 30 MB)
#: declared uncompressed size of all the runs' arrays a load decompresses (the paper's study:
#: 30 MB); a few small files each declaring close to MAX_RUN_FILE_BYTES are refused together
MAX_SESSION_ARRAY_BYTES = 2 * 2**30
STALE_TMP_SECONDS = 60.0
LOCK_TIMEOUT_S = 120.0


class SessionError(ValueError):
    """A session that cannot be read or written; the message says which and why."""


class SessionConflict(SessionError):
    """The session on disk changed since it was loaded."""


def _fp_path() -> str:
    """The floating-point path of this process (BLAS kernels, numpy's dispatch), recorded
    with each run so that a replay can tell another path from another result."""
    from .fppath import describe

    return describe()


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()


def check_name(name: str) -> str:
    if not isinstance(name, str) or not NAME_RE.fullmatch(name) or ".." in name:
        raise SessionError(
            f"session name {name!r}: use 1-64 letters, digits, '.', '-' or '_' (no path, no '..')"
        )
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


def _inside(base, p) -> bool:
    base, p = os.path.realpath(base), os.path.realpath(p)
    return os.path.commonpath([base, p]) == base


def session_file(session_dir, folder: str, filename: str) -> Path:
    """``session_dir/folder/filename``, refused unless it stays inside the session folder once
    links are resolved: ``folder`` and ``filename`` are single plain names, neither a link."""
    session_dir = Path(session_dir)
    for part in (folder, filename):
        if (
            not isinstance(part, str)
            or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,120}", part)
            or ".." in part
        ):
            raise SessionError(f"session {session_dir.name!r}: {part!r} is not a plain file name")
    if session_dir.is_symlink():
        raise SessionError(f"session {session_dir.name!r}: is a link, not a session folder")
    sub = session_dir / folder
    if sub.is_symlink() or (sub.exists() and not sub.is_dir()):
        raise SessionError(
            f"session {session_dir.name!r}: {folder}/ is a link or not a folder; refused"
        )
    f = sub / filename
    if f.is_symlink():
        raise SessionError(f"session {session_dir.name!r}: {folder}/{filename} is a link; refused")
    if not _inside(session_dir, f):
        raise SessionError(
            f"session {session_dir.name!r}: {folder}/{filename} leaves the session folder"
        )
    return f


@contextmanager
def session_lock(root, name: str, timeout: float = LOCK_TIMEOUT_S):
    """Hold the session's OS lock (``ROOT/.NAME.lock``, ``fcntl.flock``); yields ROOT/NAME."""
    path = session_path(root, name)
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    try:
        fd = os.open(
            root / f".{name}.lock", os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644
        )
    except OSError as exc:
        raise SessionError(
            f"session {name!r}: cannot open its lock file ({exc.strerror})"
        ) from None
    try:
        deadline = time.monotonic() + timeout
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise SessionError(
                        f"session {name!r}: another process has held its lock for more than "
                        f"{timeout:g} s"
                    ) from None
                time.sleep(0.01)
        yield path
    finally:
        os.close(fd)  # releases the lock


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
        res = r.get("result", {}) if isinstance(r, dict) else None
        if not isinstance(res, dict):
            raise TypeError(f"run {i}: not a table with a 'result' table")
        out["runs"].append(
            {
                "id": f"run-{i:04d}",
                "kind": r["kind"],
                "settings": r.get("settings", {}),
                "status": "ok" if res.get("success", True) else "failed",
                "message": res.get("message", ""),
                "timings": res.get("timings", {}),
                "summary": res,
                "arrays": r.get("arrays"),
                "created": doc.get("created", ""),
            }
        )
    return out


def _migrate_2_to_3(doc: dict) -> dict:
    """Schema 2 kept one model for the session: its runs were computed with it (the only
    design a schema-2 session names), so each run takes a copy as its own."""
    out = dict(doc, schema=3, runs=[])
    for r in doc["runs"]:
        out["runs"].append(
            dict(r, model={"text": doc["model"]["text"]}) if isinstance(r, dict) else r
        )
    return out


MIGRATIONS = {1: _migrate_1_to_2, 2: _migrate_2_to_3}


def migrate(doc: dict, where: str) -> dict:
    """Bring a manifest up to ``SCHEMA`` through the ordered chain of migrations."""
    v = doc.get("schema", doc.get("version"))
    if isinstance(v, bool) or not isinstance(v, int):
        raise SessionError(f"{where}: manifest has no integer schema version")
    if v > SCHEMA:
        raise SessionError(
            f"{where}: schema {v} was written by a newer workbench; this one reads schemas up to "
            f"{SCHEMA}"
        )
    while v < SCHEMA:
        if v not in MIGRATIONS:
            raise SessionError(f"{where}: no migration from schema {v}")
        try:
            doc = MIGRATIONS[v](doc)
        except (KeyError, TypeError, AttributeError, ValueError) as exc:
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
    fp_path: str = ""  # the floating-point path it was computed on (``fppath.describe``)
    # the shapes of its arrays on disk, for a run loaded without them (``load_session(...,
    # arrays=False)``: an append re-writes its manifest entry, it never reads its arrays)
    array_shapes: dict | None = None
    model_text: str = ""  # the model (TOML) it was computed with

    def design(self):
        """The design this run was computed with (validated)."""
        from .modelfile import loads_model

        return loads_model(self.model_text, f"run {self.id} (model)")

    def manifest_entry(self) -> dict:
        return {
            "id": self.id,
            "kind": self.kind,
            "model": {"text": self.model_text},
            "settings": self.settings,
            "status": self.status,
            "message": self.message,
            "timings": self.timings,
            "summary": self.summary,
            "arrays": self.arrays_file,
            "array_shapes": (
                self.array_shapes
                if self.array_shapes is not None and not self.arrays
                else {k: list(np.shape(v)) for k, v in self.arrays.items()}
            ),
            "created": self.created,
            "fp_path": self.fp_path,
        }

    @property
    def record(self):
        """The run as a :class:`workbench.runs.RunRecord` (what the views read)."""
        from .runs import RunRecord

        return RunRecord(
            kind=self.kind,
            settings=self.settings,
            status=self.status,
            message=self.message,
            timings=self.timings,
            summary=self.summary,
            arrays=self.arrays,
        )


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

    def add_run(self, record, model_text: str | None = None) -> Run:
        """Append a :class:`workbench.runs.RunRecord` as a new run (a fresh id), computed with
        ``model_text`` (the session's model when not given)."""
        if record.kind not in RUN_KINDS:
            raise SessionError(f"run kind {record.kind!r}: one of {', '.join(RUN_KINDS)}")
        run = Run(
            id=self.new_run_id(),
            kind=record.kind,
            settings=dict(record.settings),
            status=record.status,
            message=record.message,
            timings=dict(record.timings),
            summary=record.summary,
            arrays={k: np.asarray(v) for k, v in record.arrays.items()},
            created=_now(),
            fp_path=_fp_path(),
            model_text=self.model_text if model_text is None else model_text,
        )
        self.runs.append(run)
        return run

    def delete_run(self, run_id: str) -> Run:
        """Remove run ``run_id`` (its arrays go with the next save); the others keep their ids."""
        for i, r in enumerate(self.runs):
            if r.id == run_id:
                return self.runs.pop(i)
        raise SessionError(f"session {self.name!r}: no run {run_id!r}")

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
        """Write the session atomically; refuse if it changed on disk since it was loaded.

        The whole read-check-write holds the session's OS lock (:func:`session_lock`)."""
        with session_lock(root, self.name):
            return self._save_locked(root, force=force)

    def _save_locked(self, root, *, force: bool = False) -> Path:
        path = session_path(root, self.name)
        man_path = path / "manifest.json"
        on_disk = None
        if man_path.exists() or man_path.is_symlink():
            try:
                on_disk = _read_manifest(path)["revision"]
            except SessionError:
                if not force:
                    raise
        if on_disk is not None and not force and on_disk != self._loaded_revision:
            if self._loaded_revision is None:
                raise SessionConflict(
                    f"session {self.name!r} already exists (revision {on_disk}); load it first or "
                    "choose another name"
                )
            raise SessionConflict(
                f"session {self.name!r} changed on disk since it was loaded (revision "
                f"{self._loaded_revision} -> {on_disk}); "
                "reload it, or save under another name"
            )
        for run in self.runs:
            if not RUN_ID_RE.fullmatch(run.id):
                raise SessionError(
                    f"session {self.name!r}: run id {run.id!r} is not of the form run-NNNN"
                )
        new_folder = not path.exists()
        path.mkdir(parents=True, exist_ok=True)
        if man_path.is_symlink():
            raise SessionError(f"session {self.name!r}: manifest.json is a link; refused")
        runs_dir = session_file(path, "runs", "x").parent  # refuses a linked runs/
        runs_dir.mkdir(exist_ok=True)
        _clean_stale_tmp(path)
        try:
            for run in self.runs:
                if run.arrays_file is None and run.arrays:
                    run.arrays_file = _write_arrays(path, run.id, run.arrays)
            self.revision = (on_disk or 0) + 1 if on_disk is not None else max(self.revision, 0) + 1
            doc = self.manifest()
            write_json_atomic(man_path, doc, indent=1, what=f"session {self.name!r}:")
        except BaseException:
            if new_folder and not man_path.exists():
                # a first save that failed (a full disk): no session left half made
                for run in self.runs:
                    if run.arrays_file:
                        (path / run.arrays_file).unlink(missing_ok=True)
                        run.arrays_file = None
                for d in (runs_dir, path):
                    try:
                        d.rmdir()  # only when empty: nothing else is removed
                    except OSError:
                        pass
            raise
        self._loaded_revision = self.revision
        _collect_garbage(path, {r.arrays_file for r in self.runs if r.arrays_file})
        return path


def _same_model(a: str, b: str) -> bool:
    """Whether two model texts describe the same design (the writer's key order and its
    left-out defaults may differ between versions; the design is what a session holds)."""
    from .modelfile import loads_model

    try:
        return loads_model(a) == loads_model(b)
    except ValueError:  # ModelFileError and DesignError are ValueErrors
        return False


def append_runs(
    root,
    name: str,
    model_text: str,
    model_source: str,
    records,
    models=None,
    replace_model: bool = False,
) -> tuple:
    """Append runs to session ``name`` (created if new) under its lock, re-reading it there,
    so that concurrent appends from several processes all land.  ``records`` is a list of
    :class:`workbench.runs.RunRecord`.  Returns (the new Run objects, the saved session).

    ``models``: the model text each record was computed with (``model_text`` for all when
    not given).  A session holding another model than ``model_text`` is refused, unless
    ``replace_model`` (the page that opened it saves its edits: ``model_text`` becomes the
    session's model, and every run keeps its own)."""
    with session_lock(root, name) as path:
        if (path / "manifest.json").exists() or (path / "manifest.json").is_symlink():
            # every run checked as a load checks it, the arrays of the runs already saved left
            # compressed on disk (an append only adds files and re-writes the manifest)
            sess = load_session(path, arrays=False)
            if replace_model:
                sess.model_text, sess.model_source = model_text, model_source
            elif sess.model_text != model_text and not _same_model(sess.model_text, model_text):
                raise SessionError(
                    f"session {name!r} holds another model than {model_source or 'this one'}; "
                    "choose another session name"
                )
        else:
            sess = Session(name=name, model_text=model_text, model_source=model_source)
        models = [model_text] * len(records) if models is None else list(models)
        if len(models) != len(records):
            raise ValueError("append_runs: one model text per record")
        added = [sess.add_run(r, m) for r, m in zip(records, models, strict=True)]
        sess._save_locked(root)
    return added, sess


def delete_run(root, name: str, run_id: str) -> Session:
    """Delete run ``run_id`` of session ``name`` on purpose, under its lock (its arrays are
    removed once the manifest no longer names them).  Returns the saved session."""
    with session_lock(root, name) as path:
        if not (path / "manifest.json").is_file():
            raise SessionError(f"session {name!r}: no such session")
        sess = load_session(path, arrays=False)
        sess.delete_run(run_id)
        sess._save_locked(root)
    return sess


def append_run(root, name: str, model_text: str, model_source: str, record) -> tuple:
    """:func:`append_runs` for one run; returns (run, session)."""
    added, sess = append_runs(root, name, model_text, model_source, [record])
    return added[0], sess


def _write_arrays(path: Path, run_id: str, arrays: dict) -> str:
    """A fresh file name for the run's arrays in ``path/runs``, written atomically."""
    for n in range(1000):
        name = f"{run_id}.npz" if n == 0 else f"{run_id}-{n}.npz"
        f = session_file(path, "runs", name)
        if not f.exists():
            break
    with atomic_path(f) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return f"runs/{name}"


def _collect_garbage(path: Path, keep: set) -> None:
    """Remove run files no longer referenced.  Called under the session's lock right after
    the manifest was written, so ``keep`` is what the only manifest on disk refers to."""
    runs = path / "runs"
    if runs.is_symlink() or not runs.is_dir():
        return
    for f in runs.iterdir():
        if (
            f.name.endswith(".npz")
            and f"runs/{f.name}" not in keep
            and ARRAYS_RE.fullmatch(f"runs/{f.name}")
        ):
            if stat.S_ISREG(f.lstat().st_mode):
                f.unlink()


def _clean_stale_tmp(path: Path) -> None:
    """Remove our own temporary files left by a killed save.  Called under the session's lock:
    a manifest or run temporary is then never a live save's (every save holds the lock), so
    it goes whatever its age; a recording's (written without the lock) once older than
    :data:`STALE_TMP_SECONDS`."""
    now = time.time()
    for folder, min_age in ((path, 0.0), (path / "runs", 0.0), (path / "recordings", None)):
        if folder.is_symlink() or not folder.is_dir():
            continue
        for f in folder.iterdir():
            if TMP_RE.fullmatch(f.name):
                try:
                    st = f.lstat()
                    age = STALE_TMP_SECONDS if min_age is None else min_age
                    if stat.S_ISREG(st.st_mode) and now - st.st_mtime >= age:
                        f.unlink()
                except FileNotFoundError:
                    pass


def _has_tmp(path: Path) -> bool:
    for folder in (path, path / "runs"):
        if folder.is_dir() and not folder.is_symlink():
            if any(TMP_RE.fullmatch(f.name) for f in folder.iterdir()):
                return True
    return False


def _clean_at_open(path: Path) -> None:
    """A killed save's temporaries removed when the session is next opened, if no process
    holds its lock (read-only folders and busy sessions are left alone)."""
    try:
        if not NAME_RE.fullmatch(path.name) or not _has_tmp(path):
            return
        with session_lock(path.parent, path.name, timeout=0):
            _clean_stale_tmp(path)
    except (SessionError, OSError):
        pass


# ------------------------------------------------------------------- loading
def _depth(doc) -> int:
    """Nesting depth of a JSON document, without recursion."""
    deepest, stack = 0, [(doc, 1)]
    while stack:
        x, d = stack.pop()
        deepest = max(deepest, d)
        if deepest > MAX_MANIFEST_DEPTH:
            break
        if isinstance(x, dict):
            stack.extend((v, d + 1) for v in x.values())
        elif isinstance(x, list):
            stack.extend((v, d + 1) for v in x)
    return deepest


def _read_manifest(path: Path) -> dict:
    man = path / "manifest.json"
    where = f"session {path.name!r}"
    if man.is_symlink():
        raise SessionError(f"{where}: manifest.json is a link")
    try:
        with open_regular(man, "manifest.json") as fh:  # a FIFO here must not hang a listing
            raw = fh.read(MAX_MANIFEST_BYTES + 1)
        if len(raw) > MAX_MANIFEST_BYTES:
            raise SessionError(
                f"{where}: manifest.json is larger than {MAX_MANIFEST_BYTES // 2**20} MB; refused"
            )
        text = raw.decode("utf-8")
    except FileNotFoundError:
        raise SessionError(f"{where}: no manifest.json (not a session folder)") from None
    except NotRegularFileError as exc:
        raise SessionError(f"{where}: {exc}; refused") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SessionError(f"{where}: cannot read manifest.json: {exc}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SessionError(
            f"{where}: manifest.json is corrupt or truncated (line {exc.lineno}: {exc.msg})"
        ) from None
    except RecursionError:
        raise SessionError(
            f"{where}: manifest.json is nested deeper than {MAX_MANIFEST_DEPTH} levels; refused"
        ) from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise SessionError(
            f"{where}: manifest.json is corrupt ({str(exc).splitlines()[0][:120]})"
        ) from None
    if not isinstance(doc, dict):
        raise SessionError(f"{where}: manifest.json is not a JSON object")
    if _depth(doc) > MAX_MANIFEST_DEPTH:
        raise SessionError(
            f"{where}: manifest.json is nested deeper than {MAX_MANIFEST_DEPTH} levels; refused"
        )
    doc = migrate(doc, where)
    for key, typ in (
        ("name", str),
        ("revision", int),
        ("model", dict),
        ("runs", list),
        ("settings", dict),
    ):
        if not isinstance(doc.get(key), typ) or isinstance(doc.get(key), bool):
            raise SessionError(
                f"{where}: manifest field {key!r} is missing or not a {typ.__name__}"
            )
    if not isinstance(doc["model"].get("text"), str):
        raise SessionError(f"{where}: manifest field 'model.text' is missing")
    return doc


def _npz_headers(f, where: str, rel: str, verify: bool = False) -> tuple:
    """({key: (shape, dtype)}, declared bytes in all) of an .npz read from its members'
    headers, before decompressing any array: refuses object arrays, bad shapes, members that
    declare more bytes than their array needs, and files declaring more than
    :data:`MAX_RUN_FILE_BYTES` in all (a zip bomb).  ``verify``: each member's data is then
    read through (streamed, within the sizes checked) and its CRC checked, without building
    the array."""
    from numpy.lib import format as npf

    out, total = {}, 0
    try:
        with zipfile.ZipFile(f) as zf:
            for info in zf.infolist():
                if not info.filename.endswith(".npy") or "/" in info.filename:
                    raise SessionError(
                        f"{where}: array file {rel} has a member {info.filename!r} that is not an "
                        "array"
                    )
                key = info.filename[:-4]
                with zf.open(info) as fh:
                    version = npf.read_magic(fh)
                    if version == (1, 0):
                        shape, _, dtype = npf.read_array_header_1_0(fh)
                    elif version in ((2, 0), (3, 0)):
                        shape, _, dtype = npf.read_array_header_2_0(fh)
                    else:
                        raise SessionError(
                            f"{where}: array file {rel}: member {key!r} has an unknown format "
                            f"{version}"
                        )
                    header = fh.tell()
                if dtype.hasobject:
                    raise SessionError(
                        f"{where}: array file {rel} holds objects that would need pickle: refused"
                    )
                if not isinstance(shape, tuple) or any(
                    isinstance(n, bool) or not isinstance(n, int) or n < 0 for n in shape
                ):
                    raise SessionError(
                        f"{where}: array file {rel}: member {key!r} has a bad array shape "
                        f"{shape!r}; refused"
                    )
                nbytes = dtype.itemsize
                for n in shape:
                    nbytes *= int(n)
                if info.file_size > header + nbytes + 64:
                    raise SessionError(
                        f"{where}: array file {rel}: member {key!r} declares {info.file_size} "
                        f"bytes for a {nbytes}-byte array; refused"
                    )
                total += nbytes
                if total > MAX_RUN_FILE_BYTES:
                    raise SessionError(
                        f"{where}: array file {rel} declares more than "
                        f"{MAX_RUN_FILE_BYTES / 2**30:g} GB of arrays "
                        f"(member {key!r} shape {list(shape)}); refused before decompressing"
                    )
                if verify:  # zipfile checks the CRC at the member's end
                    with zf.open(info) as fh:
                        while fh.read(1 << 20):
                            pass
                out[key] = (list(shape), dtype)
    except SessionError:
        raise
    except (
        OSError,
        EOFError,
        ValueError,
        zipfile.BadZipFile,
        zipfile.LargeZipFile,
        RuntimeError,
    ) as exc:
        raise SessionError(f"{where}: array file {rel} is corrupt ({type(exc).__name__})") from None
    return out, total


def _read_arrays(path: Path, entry: dict, where: str, load: bool = True, verify=None, budget=None):
    """The run's arrays (``load``), or after the same checks only their shapes on disk
    (``verify``: each member read through and its CRC checked; default: when not ``load``).
    ``budget`` ({"left": bytes}): what the session's loads may still decompress."""
    rel = entry.get("arrays")
    if rel is None:
        return {}
    if not isinstance(rel, str) or not ARRAYS_RE.fullmatch(rel):
        raise SessionError(f"{where}: array file {rel!r} is not a run file of this session")
    f = session_file(path, "runs", rel.split("/", 1)[1])  # refuses a linked runs/ or file
    try:
        fh = open_regular(f, f"array file {rel}")  # a FIFO or device is refused, never read
    except FileNotFoundError:
        raise SessionError(f"{where}: array file {rel} is missing") from None
    except OSError as exc:
        raise SessionError(f"{where}: {exc}") from None
    with fh:
        return _read_open_arrays(
            fh, entry, where, rel, load, (not load) if verify is None else verify, budget
        )


def _read_open_arrays(f, entry: dict, where: str, rel: str, load: bool, verify: bool, budget):
    # without ``load`` every member is read through here (its CRC checked): a run an append
    # leaves on disk opens again, or the append is refused as a load would be
    headers, declared = _npz_headers(f, where, rel, verify=verify)
    if load and budget is not None:
        if declared > budget["left"]:
            raise SessionError(
                f"{where}: array file {rel} declares {declared / 2**20:.4g} MB of arrays, more "
                f"than the {MAX_SESSION_ARRAY_BYTES / 2**30:g} GB a session may hold in all "
                "(with its other runs); refused before decompressing"
            )
        budget["left"] -= declared
    shapes = entry.get("array_shapes")
    if isinstance(shapes, dict):
        for k, shp in shapes.items():
            if k not in headers:
                raise SessionError(f"{where}: array {k!r} is missing from {rel}")
            if not isinstance(shp, list) or headers[k][0] != shp:
                raise SessionError(
                    f"{where}: array {k!r} in {rel} has shape {headers[k][0]}, the manifest says "
                    f"{shp}"
                )
    if not load:
        return {k: list(shape) for k, (shape, _) in headers.items()}
    try:
        f.seek(0)
        with np.load(f, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except MemoryError:
        raise SessionError(f"{where}: out of memory while decompressing array file {rel}") from None
    except ValueError as exc:  # headers were checked above: a member numpy cannot rebuild
        raise SessionError(
            f"{where}: array file {rel} has a bad array header or shape: refused "
            f"({str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__})"
        ) from None
    except (OSError, EOFError, Exception) as exc:  # zipfile.BadZipFile and friends
        raise SessionError(f"{where}: array file {rel} is corrupt ({type(exc).__name__})") from None
    return arrays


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
    from .modelfile import check_toml_shape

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


def delete_session(root, name: str) -> None:
    with session_lock(root, name) as path:
        if not (path / "manifest.json").is_file():
            raise SessionError(f"session {name!r}: no such session")
        shutil.rmtree(path)


def export_session(root, name: str, dest) -> Path:
    """Copy a session into a zip archive at ``dest`` (written atomically), under its lock so
    that no save or clean-up changes it meanwhile."""
    with session_lock(root, name) as path:
        return _export_locked(path, name, dest)


def _export_locked(path: Path, name: str, dest) -> Path:
    load_session(path)  # refuse to export a corrupt session
    dest = Path(dest)
    if dest.suffix != ".zip":  # written under exactly the name given, so it must say zip
        raise SessionError(f"sessions export: the destination must be a .zip file name, got {dest}")
    if _inside(path, dest):
        raise SessionError(
            f"sessions export: the archive {dest} would be inside the session it zips; write it "
            "elsewhere"
        )
    dest.parent.mkdir(parents=True, exist_ok=True)
    with (
        atomic_path(dest, what="sessions export") as tmp,
        zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf,
    ):
        # regular files only, walked without following links: a link's target is never zipped
        for folder, dirs, files in os.walk(path, followlinks=False):
            dirs[:] = sorted(d for d in dirs if not os.path.islink(os.path.join(folder, d)))
            for fn in sorted(files):
                full = os.path.join(folder, fn)
                if TMP_RE.fullmatch(fn) or not stat.S_ISREG(os.lstat(full).st_mode):
                    continue
                zf.write(full, arcname=os.path.join(name, os.path.relpath(full, path)))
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


RTOL = 1e-6  # relative tolerance of the figures (costs, metrics, Table 2) and the arrays
ATOL = 1e-12  # absolute tolerance of the figures (a figure that is 0 up to round-off)
# a DSM parameter's tolerance, as a share of its variable's bound span: the v1-dsm fixture
# recomputed with three OpenBLAS kernels (Haswell, Sandybridge, Prescott) moves the actuator
# masses by up to 1.3e-3 of their span while every homotopy step's cost agrees to 1.3e-14
SPAN_TOL = 5e-3
VARIATION_ATOL = 1e-3  # a Table-2 variation [percentage points]: the residuals' own noise
SHIFT_ATOL = 1e-8  # a spillover's relative shift: 1e-12 is a pole that did not move
TOLERANCES = (
    f"figures and costs within rtol {RTOL:g} of the largest of their kind (atol {ATOL:g}; "
    f"Table 2 variations within {VARIATION_ATOL:g} pp); DSM parameters, and the figures at a "
    "homotopy's own optimum (its drive force, the selection's candidates), within "
    f"{SPAN_TOL:g} x each variable's bound span (upper - lower); arrays within rtol {RTOL:g} "
    "of their peak, on the saved and recomputed series' common time grid"
)
_PARAMETER = re.compile(
    r"(?:^|\.)(?:parameters\.([^.\[]+)\.(?:modified|change)|steps\[\d+\]\.p\.([^.\[]+))$"
)


def _spans(design) -> dict:
    """{DSM variable name: its bound span (upper - lower)} of ``design``."""
    if design is None or design.dsm is None:
        return {}
    return {v.name: float(v.upper) - float(v.lower) for v in design.dsm.variables}


def compare_summaries(
    old: dict,
    new: dict,
    rtol: float = RTOL,
    atol: float = ATOL,
    spans: dict | None = None,
    span_tol: float = SPAN_TOL,
) -> list[str]:
    """Differences beyond tolerance between two run summaries (paths and values).

    A DSM parameter (``parameters.<name>.modified`` or ``.change``, ``dsm.steps[i].p.<name>``)
    whose variable has a span in ``spans`` is compared within ``span_tol`` x that span: the
    homotopy's objective is nearly flat along some directions (the nodal masses, the actuator
    masses that the free strokes absorb), so another CPU's rounding (another BLAS kernel)
    moves the parameters along them while every step's cost agrees to 1e-14.  Everything else
    (costs, metrics, Table 2) within ``rtol`` (and ``atol``)."""
    a, b = _numbers(old), _numbers(new)
    spans = spans or {}
    diffs = []
    # a figure is compared at the scale of its kind (its key with the indices and numbers
    # dropped: every phi's error, every pole): a rotation the symmetry keeps at 1e-11 deg,
    # or a triple pole split by round-off, is noise at the scale of its kind
    group = {}
    for k, v in b.items():
        g = re.sub(r"\d+", "#", k)
        group[g] = max(group.get(g, 0.0), abs(v))
    for k in sorted(set(a) | set(b)):
        if k not in a:
            continue  # a figure newer than the saved run (e.g. its "conveying") is no difference
        if k not in b:
            diffs.append(f"{k}: only in the saved run")
            continue
        m = _PARAMETER.search(k)
        name = m and (m.group(1) or m.group(2))
        if name in spans:
            tol = span_tol * spans[name]
            if abs(a[k] - b[k]) > tol:
                diffs.append(
                    f"{k}: saved {a[k]:.9g}, recomputed {b[k]:.9g} (beyond {tol:.3g}, "
                    f"{span_tol:g} of its bound span)"
                )
        else:
            x, y = a[k], b[k]
            if _IMAG_PART.search(k):  # a conjugate pair's order is round-off
                x, y = abs(x), abs(y)
            tol = max(atol, rtol * group.get(re.sub(r"\d+", "#", k), 0.0))
            if k.endswith("variation_pct"):
                tol = max(tol, VARIATION_ATOL)
            elif ".comparison.forces.before" in k or k.startswith("selection.candidates["):
                # evaluated at a homotopy's own optimum (the chosen one, or a candidate the
                # selection measured), which moves along the flat directions as the DSM
                # parameters do (SPAN_TOL): compared at that share
                tol = max(tol, span_tol * abs(y))
            elif k.endswith("relative_shift"):
                tol = max(tol, SHIFT_ATOL)
            if not np.isclose(x, y, rtol=rtol, atol=tol):
                diffs.append(f"{k}: saved {a[k]:.9g}, recomputed {b[k]:.9g}")
    return diffs


# the imaginary part of a pole or zero ([re, im] in the documents)
_IMAG_PART = re.compile(r"(poles|zeros|exact|stabilized)(\[\d+\])?\[1\]$")


def _same_grid(old: dict, new: dict, a) -> bool:
    """False when ``a``'s time grid (a ``t`` or ``*_t`` series of its length) differs between
    the two runs (a column's peak decimated one sample apart), else True."""
    for tk in old:
        if (tk == "t" or tk.endswith("_t")) and tk in new and np.ndim(a) >= 1:
            ta, tb = np.asarray(old[tk], float), np.asarray(new[tk], float)
            if len(ta) == len(a) and ta.shape == tb.shape and not np.array_equal(ta, tb):
                return False
    return True


def _common_grid(old: dict, new: dict, a, b):
    """Indices into ``a`` and ``b`` at the times both series hold, when they were decimated
    on different grids (a peak one sample apart), else None."""
    if a.ndim == 0 or b.ndim == 0 or a.shape[1:] != b.shape[1:]:
        return None
    for tk in old:
        if (tk == "t" or tk.endswith("_t")) and tk in new:
            if len(old[tk]) == len(a) and len(new[tk]) == len(b):
                _, ia, ib = np.intersect1d(
                    np.asarray(old[tk], float), np.asarray(new[tk], float), return_indices=True
                )
                if len(ia) >= min(len(a), len(b)) // 2:
                    return ia, ib
    return None


def compare_arrays(
    old: dict,
    new: dict,
    rtol: float = RTOL,
    order: list | None = None,
    spans: dict | None = None,
    span_tol: float = SPAN_TOL,
) -> list[str]:
    """Differences between a saved run's arrays and a recomputation's (both as the run
    stores them: the same decimation).  ``p`` (the DSM changes, in the order of the variable
    names ``order``) within ``span_tol`` of each variable's span; labels equal; the rest
    within ``rtol`` of the recomputed peak."""
    diffs = []
    for k in sorted(set(old) | set(new)):
        if k not in old:
            continue  # an array newer than the saved run (e.g. the parts' motion)
        if k not in new:
            diffs.append(f"array {k}: only in the saved run")
            continue
        if np.asarray(new[k]).dtype.kind in "USO":  # labels (e.g. error_labels): equal or not
            sa, sb = [str(x) for x in np.ravel(old[k])], [str(x) for x in np.ravel(new[k])]
            if sa != sb:
                diffs.append(f"array {k}: saved {sa}, recomputed {sb}")
            continue
        a, b = np.asarray(old[k], float), np.asarray(new[k], float)
        if a.shape != b.shape or not _same_grid(old, new, a):
            idx = _common_grid(old, new, a, b)
            if idx is None:
                diffs.append(f"array {k}: saved shape {a.shape}, recomputed {b.shape}")
                continue
            a, b = a[idx[0]], b[idx[1]]
        if not a.size:
            continue
        if k == "p" and order and spans and len(order) == a.size:
            tol = np.array([span_tol * spans.get(n, np.inf) for n in order])
            bad = [n for n, d, t in zip(order, np.abs(a - b), tol, strict=True) if d > t]
            if bad:
                diffs.append(f"array p: {', '.join(bad)} beyond {span_tol:g} of the bound span")
        elif np.abs(a - b).max() > rtol * max(np.abs(b).max(), 1e-300) + 1e-12:
            diffs.append(
                f"array {k}: differs by {np.abs(a - b).max():.3g} (peak {np.abs(b).max():.3g})"
            )
    return diffs


def replay(session: Session, recompute: bool = False, rtol: float = RTOL, span_tol=SPAN_TOL):
    """Each run's saved record, and with ``recompute`` the differences of a fresh computation
    (``runs.execute`` with the run's own design and settings) beyond the tolerances
    (:data:`TOLERANCES`):

    * figures (costs, every homotopy step's cost, metrics, Table 2, poles) within ``rtol``
      (1e-6) relative, 1e-12 absolute;
    * DSM parameters (Table 1's modified values and changes, the homotopy steps' ``p``, the
      ``p`` array) within ``span_tol`` (5e-3) x each design variable's bound span
      (upper - lower): the objective is nearly flat along some directions, and the
      parameters move along them with another CPU's rounding while the costs agree;
    * arrays as a run stores them (the series decimated the same way, ``runs.decimate``)
      within ``rtol`` of their peak, compared on the saved and the recomputed series' common
      samples (a peak kept one sample apart adds a sample to one grid, not a difference).

    ``entry["fp_path"]`` is this process's floating-point path (``fppath.describe``), to set
    beside the run's own (``run.fp_path``, empty for a run saved before it was recorded).

    Measured: the v1-dsm fixture (made on another CPU) recomputed here with three OpenBLAS
    kernels (``OPENBLAS_CORETYPE=Haswell``, ``Sandybridge``, ``Prescott``) keeps every
    homotopy step's cost within 1.3e-14 and moves the actuator masses by up to 1.3e-3 of their
    span.  A solve's output redefinition is a non-convex search: on another CPU (or kernel)
    it can settle on another fictitious output, and then every figure downstream differs
    (the paper's study: Table 2's max e_eta of the modified design 2.8e-5 m on one kernel,
    5.9e-5 m on another); such differences are reported, not hidden.  So is the DSM's force
    measure at the homotopy's own optimum (``dsm.comparison.forces.before``), a figure
    evaluated on the flat valley (3e-4 relative), while the reduced one (``after``) agrees."""
    from .runs import execute
    from .solver.inverse.redefinition import RedefinitionCache

    # recomputed here, never read from a redefinition store (WORKBENCH_CACHE_DIR): every search
    # cold, a design met twice in the session searched once
    cache = RedefinitionCache()
    results = []
    designs: dict = {}  # model text -> design: each run recomputed with its own design
    here = _fp_path() if recompute else ""
    for run in session.runs:
        entry = {"run": run, "differences": None, "fp_path": here}
        if recompute:
            text = run.model_text or session.model_text
            if text not in designs:
                designs[text] = run.design() if run.model_text else session.design()
            design = designs[text]
            spans = _spans(design)
            order = [v.name for v in design.dsm.variables] if design.dsm else []
            rec = execute(design, run.kind, run.settings, cache=cache)
            diffs = compare_summaries(
                run.summary, rec.summary, rtol=rtol, spans=spans, span_tol=span_tol
            )
            diffs += compare_arrays(run.arrays, rec.arrays, rtol, order, spans, span_tol)
            if rec.status != run.status:
                diffs.insert(
                    0, f"status: saved {run.status}, recomputed {rec.status} ({rec.message})"
                )
            entry["differences"] = diffs
        results.append(entry)
    return results
