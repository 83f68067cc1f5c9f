"""Appending and deleting runs under the session's lock, deleting and exporting sessions."""

from __future__ import annotations

import os
import shutil
import stat
import zipfile
from pathlib import Path

from ..atomic import atomic_path
from .loading import load_session
from .objects import Session
from .paths import TMP_RE, SessionError, _inside, session_lock


def _same_model(a: str, b: str) -> bool:
    """Whether two model texts describe the same design (the writer's key order and its
    left-out defaults may differ between versions; the design is what a session holds)."""
    from ..modelfile import loads_model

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
