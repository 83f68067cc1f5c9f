"""A session's names and paths inside its folder, its limits, its errors and its OS lock."""

from __future__ import annotations

import datetime as _dt
import fcntl
import os
import re
import time
from contextlib import contextmanager
from pathlib import Path

SCHEMA = 3
USER_SESSIONS = "user-sessions"  # where the dashboard saves (git ignores it), the CLI's default
SHIPPED_SESSIONS = Path(__file__).resolve().parents[2] / "sessions"  # shipped, read-only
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
    from ..fppath import describe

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
