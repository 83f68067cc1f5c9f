"""The workbench's BLAS thread policy: single-threaded BLAS for every entry point.

The solver's matrices are small (N ~ 10-100 coordinates, batches of 10-30 harmonics): a
threaded BLAS gains nothing on them and, with anything else running (the study's forked
helper, a dashboard worker, another process), its threads spin against each other (on two
cores the paper's solve takes ten times as long).  Importing ``workbench`` changes nothing in
the process; the entry points apply the policy (:func:`apply`): the CLI's ``main`` (so
``workbench serve`` and the fork server of its workers), a dashboard worker at its start and
a Dask worker before its first task:

* the usual environment variables are set, for BLAS/OpenMP libraries loaded later in this
  process and for child processes (spawned workers inherit them);
* libraries already loaded (numpy imported first) are limited through ``threadpoolctl``.

``WORKBENCH_BLAS_THREADS`` overrides it: a positive integer sets that many threads,
``auto`` leaves the libraries' own defaults alone.  :func:`apply` also applies the allocator's
policy (``allocator``: large arrays reuse freed memory), whatever the threads.
"""

from __future__ import annotations

import os
import sys

__all__ = ["ENV", "apply", "policy_threads"]

ENV = "WORKBENCH_BLAS_THREADS"
_VARS = (
    "OPENBLAS_NUM_THREADS",
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "BLIS_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
)


def policy_threads() -> int | None:
    """The number of BLAS threads the policy asks for (None: leave the defaults)."""
    raw = os.environ.get(ENV, "1").strip().lower()
    if raw == "auto":
        return None
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"{ENV}: a positive integer or 'auto', got {raw!r}")
    return n


def apply() -> int | None:
    """Apply the policy to this process (and, through the environment, its children)."""
    from . import allocator

    allocator.apply()  # an entry point's process policy: the allocator's too
    n = policy_threads()
    if n is None:
        return None
    for var in _VARS:
        os.environ[var] = str(n)
    if "numpy" in sys.modules or "scipy" in sys.modules:
        # already loaded: the variables come too late for them
        from threadpoolctl import threadpool_limits

        threadpool_limits(n)
    return n
