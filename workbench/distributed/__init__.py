"""Robustness studies and design sweeps on Dask distributed (``workbench robustness | sweep``).

The numerics are the solver's (``workbench.solver.analysis``: the sampler, the open-loop
evaluation of one perturbed plant, the sweep point, the summaries); this module only spreads
batches of them over processes, the way Dask's own documentation shows:

* a ``Client`` on a ``LocalCluster(host="127.0.0.1", threads_per_worker=1, processes=True,
  dashboard_address=None)`` by default, or ``Client(address)`` for a running cluster;
* the problem (the nominal designs and their forces) is scattered once to every worker, and
  the tasks are batches of samples, not one tiny task per sample;
* ``as_completed`` collects the batches as they finish and drives a progress bar;
* a failed sample comes back as a record with its parameters and the reason; a batch lost
  with its worker is reported the same way for each of its samples, never dropped;
* without a client the same batch function runs serially, in this process (the tests).

Each task runs with single-threaded BLAS (the matrices are small; two workers on two cores
with threaded BLAS each spin against each other).
"""

from __future__ import annotations

from .clusters import (
    CONNECT_TIMEOUT_S,
    Progress,
    check_scheduler_address,
    cluster,
    keep_freed_memory,
    limit_messages,
    local_security,
    map_batches,
    n_workers,
    probe_scheduler,
    split,
)
from .robustness_runs import nominal_drives, robustness, sensitivity_label
from .sweep_runs import sweep

__all__ = [
    "Progress",
    "cluster",
    "map_batches",
    "nominal_drives",
    "robustness",
    "sensitivity_label",
    "split",
    "sweep",
    "CONNECT_TIMEOUT_S",
    "check_scheduler_address",
    "keep_freed_memory",
    "limit_messages",
    "local_security",
    "n_workers",
    "probe_scheduler",
]
