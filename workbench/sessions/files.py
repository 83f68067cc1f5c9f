"""A session folder's files: run arrays written once, the manifest and arrays read with limits."""

from __future__ import annotations

import json
import stat
import time
import zipfile
from pathlib import Path

import numpy as np

from ..atomic import NotRegularFileError, atomic_path, open_regular
from .migrating import migrate
from .paths import (
    ARRAYS_RE,
    MAX_MANIFEST_BYTES,
    MAX_MANIFEST_DEPTH,
    MAX_RUN_FILE_BYTES,
    MAX_SESSION_ARRAY_BYTES,
    NAME_RE,
    STALE_TMP_SECONDS,
    TMP_RE,
    SessionError,
    session_file,
    session_lock,
)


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
