"""A model file's text read with a size limit, its TOML shape checked before parsing."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

NUM = (int, float)
MAX_MODEL_BYTES = 4 * 2**20  # the paper's model file: 7 kB
#: nesting of a model's TOML (tables, dotted keys, arrays; the paper's deepest: 3) and its
#: number of keys (the paper's: about 200), checked on the text before parsing: the TOML
#: parser is quadratic in a dotted key's depth
MAX_TOML_DEPTH = 32
MAX_TOML_KEYS = 20_000
MAX_SAMPLES_BYTES = 32 * 2**20
MAX_SAMPLES_ROWS = 1_000_000


def read_limited(path, limit: int) -> str:
    """The UTF-8 text of the regular file ``path``, refused above ``limit`` bytes (a device,
    a FIFO or a huge file is never read whole)."""
    import os
    import stat as _stat

    p = Path(path)
    st = p.stat()  # FileNotFoundError for the caller
    if not _stat.S_ISREG(st.st_mode):
        raise OSError(f"{path}: not a regular file")
    if st.st_size > limit:
        raise OSError(f"{path}: {st.st_size} bytes is more than the {limit // 2**20} MB allowed")
    fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        raw = fh.read(limit + 1)
    if len(raw) > limit:
        raise OSError(f"{path}: more than the {limit // 2**20} MB allowed")
    return raw.decode("utf-8")


class ModelFileError(ValueError):
    """A model file that cannot be used; ``str()`` is a one-line message."""

    def __init__(self, path: str, field: str, reason: str, line: int | None = None):
        self.path, self.field, self.reason, self.line = path, field, reason, line
        where = f"{path}:{line}" if line else path
        super().__init__(f"{where}: {field}: {reason}")


_TOML_TOKEN = re.compile(r"\"\"\"|'''|[\"'#\[\]{}=,.\n]")
_TOML_BASIC = re.compile(r'(?:\\.|[^\\"\n])*"')
_TOML_MULTI_BASIC = re.compile(r'(?s)(?:\\.|[^\\"]|"(?!""))*"""')


# digest of a text -> its shape: a session's runs mostly carry the same model text
_SHAPES: dict[bytes, tuple[int, int]] = {}


def toml_shape(text: str) -> tuple[int, int]:
    """(deepest nesting, number of keys) of TOML ``text``, from a linear scan that skips
    strings and comments (no parsing).  Nesting counts the header's table levels, the dotted
    key's parts and the enclosing arrays and inline tables.  The scan stops early once either
    figure passes :data:`MAX_TOML_DEPTH` or :data:`MAX_TOML_KEYS`; malformed text is left to
    the parser.  A text seen before is answered from its digest."""
    key = hashlib.sha256(text.encode("utf-8", "surrogatepass")).digest()
    hit = _SHAPES.get(key)
    if hit is None:
        hit = _toml_shape(text)
        if len(_SHAPES) >= 256:
            _SHAPES.clear()
        _SHAPES[key] = hit
    return hit


def _toml_shape(text: str) -> tuple[int, int]:
    """``toml_shape`` computed."""
    stack: list[str] = []
    deepest = keys = 0
    header_dots = key_dots = 0
    in_key, header, line_start, pos = True, False, 0, 0
    while True:
        m = _TOML_TOKEN.search(text, pos)
        if m is None:
            break
        tok, pos = m.group(), m.end()
        if tok == '"""':
            end = _TOML_MULTI_BASIC.match(text, pos)
            pos = end.end() if end else len(text)
        elif tok == "'''":
            end = text.find("'''", pos)
            pos = len(text) if end < 0 else end + 3
        elif tok == '"':
            end = _TOML_BASIC.match(text, pos)
            pos = end.end() if end else len(text)
        elif tok == "'":
            end = text.find("'", pos)
            pos = len(text) if end < 0 else end + 1
        elif tok == "#":
            end = text.find("\n", pos)
            pos = len(text) if end < 0 else end
        elif tok == "\n":
            line_start = pos
            if not stack:
                in_key, key_dots = True, 0
        elif tok in "[{":
            if tok == "[" and not stack and not text[line_start : pos - 1].strip():
                header, key_dots = True, 0
            if tok == "{":
                in_key = True
            stack.append(tok)
        elif tok in "]}":
            if not stack:
                break
            stack.pop()
            if header and not stack:
                header, header_dots, key_dots, in_key = False, key_dots, 0, False
                keys += 1
        elif tok == "=":
            keys += 1
            deepest = max(deepest, 1 + header_dots + len(stack) + key_dots)
            in_key, key_dots = False, 0
        elif tok == ",":
            if stack and stack[-1] == "{":
                in_key = True
        elif tok == "." and (in_key or header):
            key_dots += 1
        deepest = max(deepest, len(stack) + key_dots)
        if deepest > MAX_TOML_DEPTH or keys > MAX_TOML_KEYS:
            break
    return deepest, keys


def check_toml_shape(text: str, path: str = "<model>") -> None:
    """Refuse TOML text nested deeper than :data:`MAX_TOML_DEPTH` or with more than
    :data:`MAX_TOML_KEYS` keys, before it is parsed (``ModelFileError``)."""
    depth, keys = toml_shape(text)
    if depth > MAX_TOML_DEPTH:
        raise ModelFileError(
            path,
            "syntax",
            f"nested too deeply (more than {MAX_TOML_DEPTH} levels of tables, dotted keys or "
            "arrays); refused before parsing",
        )
    if keys > MAX_TOML_KEYS:
        raise ModelFileError(
            path, "syntax", f"more than {MAX_TOML_KEYS} keys; refused before parsing"
        )


# field -> (types, required)
#: a setting's type (``design.TYPES``) -> the TOML value types that hold it
