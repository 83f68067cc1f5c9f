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

Safety:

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

from .comparing import (
    ATOL,
    RTOL,
    SHIFT_ATOL,
    SPAN_TOL,
    TOLERANCES,
    VARIATION_ATOL,
    _spans,
    compare_arrays,
    compare_summaries,
)
from .loading import list_sessions, load_session
from .migrating import MIGRATIONS, migrate
from .objects import Run, Session
from .paths import (
    LOCK_TIMEOUT_S,
    MAX_MANIFEST_BYTES,
    MAX_MANIFEST_DEPTH,
    MAX_RUN_FILE_BYTES,
    MAX_SESSION_ARRAY_BYTES,
    SCHEMA,
    SHIPPED_SESSIONS,
    STALE_TMP_SECONDS,
    USER_SESSIONS,
    SessionConflict,
    SessionError,
    check_name,
    session_file,
    session_lock,
    session_path,
)
from .replaying import replay
from .saving import append_run, append_runs, delete_run, delete_session, export_session

__all__ = [
    "ATOL",
    "RTOL",
    "SHIFT_ATOL",
    "SPAN_TOL",
    "TOLERANCES",
    "VARIATION_ATOL",
    "_spans",
    "compare_arrays",
    "compare_summaries",
    "list_sessions",
    "load_session",
    "MIGRATIONS",
    "migrate",
    "Run",
    "Session",
    "LOCK_TIMEOUT_S",
    "MAX_MANIFEST_BYTES",
    "MAX_MANIFEST_DEPTH",
    "MAX_RUN_FILE_BYTES",
    "MAX_SESSION_ARRAY_BYTES",
    "SCHEMA",
    "SHIPPED_SESSIONS",
    "STALE_TMP_SECONDS",
    "USER_SESSIONS",
    "SessionConflict",
    "SessionError",
    "check_name",
    "session_file",
    "session_lock",
    "session_path",
    "replay",
    "append_run",
    "append_runs",
    "delete_run",
    "delete_session",
    "export_session",
]
