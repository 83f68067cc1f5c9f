"""The session and its runs as objects: what a manifest holds, and their atomic save."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..atomic import write_json_atomic
from ..runs import RUN_KINDS
from .files import _clean_stale_tmp, _collect_garbage, _read_manifest, _write_arrays
from .paths import (
    RUN_ID_RE,
    SCHEMA,
    SessionConflict,
    SessionError,
    _fp_path,
    _now,
    check_name,
    session_file,
    session_lock,
    session_path,
)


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
        from ..modelfile import loads_model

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
        from ..runs import RunRecord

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
        from ..modelfile import loads_model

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
