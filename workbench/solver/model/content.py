"""The content hash of a model's values: designs, assembled systems, settings, arrays.

One hash for every cache of the solver (the redefinitions by their inputs, the study's DSM
selections by the design): arrays by their bytes, dataclasses field by field (not the fields
derived at construction, ``compare=False``), mappings sorted
by key, sequences item by item, scalars by ``repr`` (exact for floats), each tagged by its
type so that different structures cannot collide.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import fields, is_dataclass

import numpy as np

__all__ = ["content_hash"]


def _feed(h, obj) -> None:
    """Feed ``obj``'s content to the hash ``h`` (module docstring)."""
    if isinstance(obj, np.ndarray) or isinstance(obj, np.generic):
        a = np.ascontiguousarray(obj)
        h.update(f"<a{a.dtype.str}{a.shape}>".encode())
        h.update(a.tobytes())
    elif is_dataclass(obj) and not isinstance(obj, type):
        h.update(f"<d{type(obj).__qualname__}>".encode())
        for f in fields(obj):
            if not f.compare:
                continue  # a value derived from the others at construction: no content of its own
            h.update(f.name.encode())
            _feed(h, getattr(obj, f.name))
    elif isinstance(obj, Mapping):
        h.update(f"<m{len(obj)}>".encode())
        for k in sorted(obj, key=repr):
            _feed(h, k)
            _feed(h, obj[k])
    elif isinstance(obj, (list, tuple)):
        h.update(f"<s{len(obj)}>".encode())
        for item in obj:
            _feed(h, item)
    else:
        h.update(f"<{type(obj).__name__}:{obj!r}>".encode())


def content_hash(obj) -> str:
    """SHA-256 (hex) of ``obj``'s content: equal values give equal hashes, floats exactly.

    Examples
    --------
    >>> import numpy as np
    >>> content_hash((np.zeros(2), 1.0)) == content_hash((np.zeros(2), 1.0))
    True
    >>> content_hash((1.0,)) == content_hash((1,))
    False
    """
    h = hashlib.sha256()
    _feed(h, obj)
    return h.hexdigest()
