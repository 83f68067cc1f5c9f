"""Atomic file writes: a temporary sibling, then a rename, so a reader never sees half a file.

with atomic_path(target) as tmp:
    write(tmp)           # any writer that takes a path
# target now holds the new content; on an exception it is untouched and tmp is gone

Outputs go where the user says, and only there (DESIGN item 19): the target is a regular file
or does not exist yet.  A path that exists and is anything else (a FIFO, a character or block
device, a socket, a directory) or that is itself a symbolic link (``/dev/stdout``, a link to
``/proc/self/fd/1``) is refused with :class:`OutputPathError` before anything is written, and
checked again just before the rename: a non-regular file is never renamed over, and never
written through.  :func:`open_regular` is the reading side: it opens a file without blocking
(a FIFO never hangs the reader) and without following a final link, and refuses anything but a
regular file.
"""

from __future__ import annotations

import errno
import json
import math
import os
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path

__all__ = [
    "OutputPathError",
    "NotRegularFileError",
    "atomic_path",
    "check_output_path",
    "json_safe",
    "open_regular",
    "write_json_atomic",
]


class OutputPathError(ValueError):
    """An output path that is not a regular file (or a new name): the message says what it is."""


class NotRegularFileError(OSError):
    """A file to read that is not a regular file (a FIFO, a device, a directory, a link)."""


def _kind(mode: int) -> str:
    for test, what in (
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISLNK, "a symbolic link"),
    ):
        if test(mode):
            return what
    return "not a regular file"


def check_output_path(path, what: str = "output") -> Path:
    """``path`` as a :class:`Path` when it is absent or a regular file (not a link).

    Raises
    ------
    OutputPathError
        Naming ``what`` and the path, when the path exists and is a link, a FIFO, a device, a
        socket or a directory: such a path is neither replaced nor written through.
    """
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return path
    except NotADirectoryError:
        raise OutputPathError(f"{what} {path}: a parent of it is not a folder") from None
    except OSError as exc:
        raise OutputPathError(f"{what} {path}: cannot be checked ({exc.strerror})") from None
    if stat.S_ISREG(st.st_mode):
        return path
    hint = (
        "; name its target directly"
        if stat.S_ISLNK(st.st_mode)
        else "; outputs are written only to regular files"
    )
    raise OutputPathError(f"{what} {path}: is {_kind(st.st_mode)}, refused{hint}")


@contextmanager
def atomic_path(path, suffix: str = ".tmp", mode: int = 0o644, what: str = "output"):
    """Yield a temporary sibling of ``path``; rename it over ``path`` when the block succeeds.

    ``path`` must be absent or a regular file (:func:`check_output_path`), before the write
    and again just before the rename."""
    path = check_output_path(path, what)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        check_output_path(path, what)  # a FIFO or device put there meanwhile is not replaced
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def json_safe(data):
    """(a copy of ``data`` with every NaN or infinity replaced by None, {JSON path: reason}).

    The path is dotted (``errors.y1.rms``, ``points[3].summary.max_e_yt``)."""
    notes: dict = {}

    def walk(x, where):
        if isinstance(x, float) and not math.isfinite(x):
            notes[where or "."] = "nan" if math.isnan(x) else ("+inf" if x > 0 else "-inf")
            return None
        if isinstance(x, dict):
            return {k: walk(v, f"{where}.{k}" if where else str(k)) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [walk(v, f"{where}[{i}]") for i, v in enumerate(x)]
        return x

    return walk(data, ""), notes


NON_FINITE_KEY = "non_finite"


def write_json_atomic(path, data, indent: int = 2, what: str = "--json") -> None:
    """Write ``data`` as UTF-8 JSON atomically; a NaN or infinity is written as null and, in a
    top-level object, listed under ``"non_finite"`` ({path: "nan" | "+inf" | "-inf"})."""
    safe, notes = json_safe(data)
    if notes and isinstance(safe, dict):
        safe[NON_FINITE_KEY] = {
            "note": "these values were not finite numbers and are written as null",
            "values": notes,
        }
    with atomic_path(path, what=what) as tmp, open(tmp, "w", encoding="utf-8") as fh:
        json.dump(safe, fh, indent=indent, ensure_ascii=False, allow_nan=False)
        fh.write("\n")


def open_regular(path, what: str = "file"):
    """A binary file object on ``path``, opened without blocking and without following a final
    link, after checking (on the open descriptor) that it is a regular file.

    Raises
    ------
    NotRegularFileError
        When the path is a link, a FIFO, a device, a socket or a directory.
    FileNotFoundError
        When it does not exist.
    """
    st = os.lstat(path)  # FileNotFoundError passes through
    if not stat.S_ISREG(st.st_mode):  # refused before any open: opening a device can act
        raise NotRegularFileError(f"{what} {path}: is {_kind(st.st_mode)}, not a regular file")
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOFOLLOW", 0)
    flags |= getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        if exc.errno == errno.ELOOP:  # swapped for a link since the check
            raise NotRegularFileError(f"{what} {path}: is a symbolic link, refused") from None
        raise
    try:
        st = os.fstat(fd)  # what was opened, whatever was swapped in since the check
        if not stat.S_ISREG(st.st_mode):
            raise NotRegularFileError(f"{what} {path}: is {_kind(st.st_mode)}, not a regular file")
        os.set_blocking(fd, True)  # a regular file: reads never block anyway
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
