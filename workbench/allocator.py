"""The workbench's allocator policy: large arrays reuse the process's freed memory.

glibc serves a block above its mmap threshold with pages fresh from the kernel and gives them
back when the block is freed, so every run's arrays (a 30001 x 14 motion is 3.4 MB, and a
solve makes dozens) fault all their pages in again, which costs more than the arithmetic on
them.  The policy (:func:`apply`, run by every entry point through ``blas.apply``) raises the
mmap threshold to ``MMAP_BYTES`` and the heap's trim threshold to ``TRIM_BYTES``: freed blocks
stay in the heap and the next arrays reuse their pages; larger blocks are still mapped and
returned, and free memory beyond ``TRIM_BYTES`` at the heap's top is given back.  Nothing is
computed differently.  Other C libraries than glibc are left alone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

__all__ = ["MMAP_BYTES", "TRIM_BYTES", "apply"]

MMAP_BYTES = 32 << 20  # glibc's own ceiling for its dynamic threshold
TRIM_BYTES = 256 << 20

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's malloc.h


def apply() -> bool:
    """Set the policy in this process; True when the C library took it (glibc)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_BYTES)) and bool(
        mallopt(_M_TRIM_THRESHOLD, TRIM_BYTES)
    )
