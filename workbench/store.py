"""Redefinitions kept on disk: a design solved once is not searched again, in any process.

The output redefinition's search (Eqs. 8-9, ``solver.inverse.redefinition``) is most of a causal
solve.  :class:`RedefinitionStore` is a ``RedefinitionCache`` that also keeps its *cold*
results -- searches that started from no previous design (no warm start, no previous score)
-- as files in a folder, so another process (the next ``workbench solve`` of the same model,
a new dashboard worker, a Dask worker, another test) reads them instead of searching again.
A warm-started result stays in memory only: the search is sensitive to its starts (see
``fppath``), so what is on disk is exactly what a cold search on this floating-point path
gives, whichever process asks, in whatever order.  Beside them it keeps the study's DSM
selections (``study.cached_selection``: Eqs. 21-23 for each objective, the winner by the steady
uniformity), by the design's content hash; the DSM has no warm start, so each is a cold one.

The key is the search's own content hash (``redefinition_key``: the model's matrices, the
outputs, the reference, every setting) together with :func:`code_version` (the solver's
source, numpy's and scipy's versions, the floating-point path), so an edit of the solver or
another library never reads an old result.  The folder is ``WORKBENCH_CACHE_DIR`` when set
(:func:`default_store`); ``workbench serve`` sets it to :func:`user_cache_dir` when it is
not set (an empty value turns the store off); nothing is kept on disk otherwise.

Files are written atomically, readable by their owner only, at most ``max_files`` of them
and ``max_bytes`` in all (256 MiB; the oldest dropped), each with the key it holds.  Nothing
is read from or written into a folder that anybody but its owner may write into; a file is
opened without following links and checked on its descriptor; a file that cannot be read,
that is not the owner's own or that holds another key is a miss, never an error, and so is
a result that cannot be written.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import stat
import time
from pathlib import Path

from .atomic import atomic_path
from .solver.inverse.redefinition import Redefinition, RedefinitionCache

__all__ = ["ENV", "RedefinitionStore", "code_version", "default_store", "user_cache_dir"]

ENV = "WORKBENCH_CACHE_DIR"
_VERSION: str | None = None


def code_version() -> str:
    """Hash of what a redefinition's numbers depend on beyond its inputs: the solver's source,
    numpy's and scipy's versions and the floating-point path (``fppath.describe``)."""
    global _VERSION
    if _VERSION is None:
        import numpy
        import scipy

        from . import fppath

        h = hashlib.sha256()
        root = Path(__file__).resolve().parent / "solver"
        for path in sorted(root.rglob("*.py")):
            h.update(path.relative_to(root).as_posix().encode())
            h.update(path.read_bytes())
        h.update(f"numpy {numpy.__version__} scipy {scipy.__version__}".encode())
        h.update(fppath.describe().encode())
        _VERSION = h.hexdigest()
    return _VERSION


class RedefinitionStore(RedefinitionCache):
    """A ``RedefinitionCache`` backed by the folder ``directory`` for its cold results."""

    def __init__(
        self,
        directory,
        size: int = 64,
        max_files: int = 512,
        max_bytes: int = 256 * 2**20,
    ):
        super().__init__(size)
        self.directory = Path(directory).expanduser()
        self.max_files = int(max_files)
        self.max_bytes = int(max_bytes)
        self.disk_hits = self.disk_writes = 0
        self._from_disk: set[str] = set()  # keys read from the folder (shared with views)

    def entries(self, exclude=()) -> list:
        """As ``RedefinitionCache.entries``, without the entries read from the folder (a forked
        helper's disk hits are not its results: the parent reads them itself)."""
        return [(k, r) for k, r in super().entries(exclude) if k not in self._from_disk]

    def _file(self, key: str, suffix: str = "redef") -> Path:
        name = hashlib.sha256(f"{code_version()} {key}".encode()).hexdigest()
        return self.directory / f"{name}.{suffix}"

    def get(self, key: str) -> Redefinition | None:
        red = super().get(key)
        if red is not None:
            return red
        red = self._read(self._file(key), key)
        if red is None:
            return None
        self.misses -= 1  # the memory's miss was the disk's hit
        self.hits += 1
        self.disk_hits += 1
        self._from_disk.add(key)
        self._store[key] = red
        self._store.move_to_end(key)
        while len(self._store) > self.size:
            self._store.popitem(last=False)
        return red

    def put(self, key: str, red: Redefinition) -> None:
        super().put(key, red)
        self._from_disk.discard(key)
        if red.success:
            self._write(self._file(key), key, red)

    # ----------------------------------------------------- the study's DSM selections
    def get_selection(self, key: str):
        hit = super().get_selection(key)
        if hit is not None:
            return hit
        hit = self._read(self._file(f"dsm {key}", "dsm"), f"dsm {key}", _is_selection)
        if hit is not None:
            super().put_selection(key, hit)
        return hit

    def has_selection(self, key: str) -> bool:
        """Whether a selection is held: in memory, or a file that ``get_selection`` would
        open (a regular file of the owner's in a folder only the owner may write; contents
        unchecked).  Never raises."""
        if super().has_selection(key):
            return True
        try:
            if not self._private(os.stat(self.directory)):
                return False
            st = os.lstat(self._file(f"dsm {key}", "dsm"))
        except OSError:
            return False
        return stat.S_ISREG(st.st_mode) and self._private(st)

    def put_selection(self, key: str, selection) -> None:
        # the DSM has no warm start: every selection is what a cold one gives
        super().put_selection(key, selection)
        self._write(self._file(f"dsm {key}", "dsm"), f"dsm {key}", selection)

    # ------------------------------------------------------------------ files
    @staticmethod
    def _private(st) -> bool:
        """Owned by this user and writable by nobody else."""
        return st.st_uid == os.getuid() and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)

    def _read(self, path: Path, key: str, valid=None):
        try:
            if not self._private(os.stat(self.directory)):
                return None  # a folder somebody else may write into: nothing in it is read
            # the file as opened (no link followed), checked on its descriptor
            fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
            with os.fdopen(fd, "rb") as fh:
                st = os.fstat(fh.fileno())
                if not stat.S_ISREG(st.st_mode) or not self._private(st):
                    return None
                stored_key, red = pickle.load(fh)
            # the file says which search it holds: a file renamed onto another key is a miss
            if not isinstance(stored_key, str) or stored_key != f"{code_version()} {key}":
                return None
            if not (valid or _is_redefinition)(red):
                return None
        except Exception:  # noqa: BLE001 (an unreadable entry is a miss, never an error)
            return None
        return red

    def _write(self, path: Path, key: str, red) -> None:
        try:
            self.directory.mkdir(parents=True, exist_ok=True, mode=0o700)
            if not self._private(os.stat(self.directory)):
                return  # not into a folder somebody else may write into
            with atomic_path(path, mode=0o600) as tmp, open(tmp, "wb") as fh:
                pickle.dump((f"{code_version()} {key}", red), fh, protocol=pickle.HIGHEST_PROTOCOL)
            self.disk_writes += 1
            self._trim()
        except Exception:  # noqa: BLE001 (a full disk, an unpicklable result: still in memory)
            pass

    def _trim(self) -> None:
        """At most ``max_files`` entries and ``max_bytes`` bytes (the oldest written dropped),
        and no temporary file of a writer killed mid-write left for more than ten minutes."""
        now = time.time()
        for p in [*self.directory.glob(".*.redef.*.tmp"), *self.directory.glob(".*.dsm.*.tmp")]:
            try:
                if now - p.stat().st_mtime > 600:
                    p.unlink(missing_ok=True)
            except OSError:
                pass
        files = []
        for p in [*self.directory.glob("*.redef"), *self.directory.glob("*.dsm")]:
            try:
                st = p.lstat()
            except OSError:
                continue
            if stat.S_ISREG(st.st_mode):  # (a link or a folder so named is not an entry)
                files.append((st.st_mtime, st.st_size, p))
        files.sort()
        total = sum(f[1] for f in files)
        while files and (len(files) > self.max_files or total > self.max_bytes):
            _, size, p = files.pop(0)  # the oldest written first
            try:
                p.unlink(missing_ok=True)
            except OSError:  # not ours to remove (a folder so named, no permission): skipped
                pass
            total -= size


def _is_redefinition(obj) -> bool:
    return isinstance(obj, Redefinition)


def _is_selection(obj) -> bool:
    """``study.select_modification``'s (DSMResult, record) pair."""
    from .solver.dsm.homotopy import DSMResult

    return (
        isinstance(obj, tuple)
        and len(obj) == 2
        and isinstance(obj[0], DSMResult)
        and isinstance(obj[1], dict)
    )


def user_cache_dir() -> Path:
    """The user's cache folder for redefinitions: ``$XDG_CACHE_HOME/feeder-workbench/
    redefinitions`` (``~/.cache/...`` without it)."""
    base = os.environ.get("XDG_CACHE_HOME", "").strip() or os.path.join("~", ".cache")
    return Path(base).expanduser() / "feeder-workbench" / "redefinitions"


def default_store(**kw) -> RedefinitionCache | None:
    """A :class:`RedefinitionStore` in ``$WORKBENCH_CACHE_DIR`` when it is set, else None."""
    directory = os.environ.get(ENV, "").strip()
    return RedefinitionStore(directory, **kw) if directory else None
