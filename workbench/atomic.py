"""Atomic file writes: a temporary sibling, then a rename, so a reader never sees half a file.

with atomic_path(target) as tmp:
    write(tmp)           # any writer that takes a path
# target now holds the new content; on an exception it is untouched and tmp is gone
"""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_path", "write_json_atomic"]


@contextmanager
def atomic_path(path, suffix: str = ".tmp", mode: int = 0o644):
    """Yield a temporary sibling of ``path``; rename it over ``path`` when the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json_atomic(path, data, indent: int = 2) -> None:
    """Write ``data`` as UTF-8 JSON atomically (NaN refused)."""
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=indent, ensure_ascii=False, allow_nan=False)
        fh.write("\n")
