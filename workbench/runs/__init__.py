"""Runs: one record, one registry of run kinds and solve methods, one series schema.

Every way of making a run (the CLI, the dashboard's worker, a session's replay) goes through
this module:

* :class:`RunRecord` is what a run leaves behind: its kind and settings, status, message,
  timings, summary (the run's JSON document, ``reports``) and arrays (its series and design
  changes), ready for a session.  It is frozen; the sessions, the worker and the views read it.
* :data:`RUN_KINDS` is the registry of run kinds (``solve``, ``dsm``, ``study``,
  ``tradeoff``, ``robustness``, ``sweep``): per kind its label, its settings, how it is
  computed, how it is summarized, which designs' series it stores and how its progress reads.
  :data:`METHODS` names the solve methods (the paper's causal chain and the yardsticks).
* :func:`prepare` applies a run's settings to the design (the integrator override and the
  bound on the NMP floor), once for every caller.
* :func:`series_arrays` writes a run's time series in the one schema of :data:`SERIES_KEYS`,
  at full resolution (``solve --series``) or at the resolution the views need
  (:func:`decimate`, what runs and sessions store); full resolution is one
  ``workbench replay --recompute`` away.

``execute(design, kind, settings)`` runs a kind with single-threaded BLAS and returns its
:class:`RunRecord`.
"""

from __future__ import annotations

from .compute import (
    compute_dsm,
    compute_robustness,
    compute_solve,
    compute_study,
    compute_sweep,
    compute_tradeoff,
    run_cache,
)
from .record import DEFAULT_RATIOS, METHODS, RunRecord
from .registry import (
    RUN_KINDS,
    RunKind,
    check_settings,
    execute,
    make_record,
    prepare,
    with_integrator,
)
from .series import (
    SERIES_KEYS,
    SERIES_POINTS,
    attach_conveying,
    conveying_arrays,
    decimate,
    series_arrays,
)
from .summaries import (
    ROBUSTNESS_TIMINGS,
    failed_runs,
    summarize_dsm,
    summarize_robustness,
    summarize_solve,
    summarize_study,
    summarize_sweep,
    summarize_tradeoff,
)

__all__ = [
    "RunRecord",
    "RunKind",
    "RUN_KINDS",
    "METHODS",
    "DEFAULT_RATIOS",
    "SERIES_KEYS",
    "SERIES_POINTS",
    "execute",
    "prepare",
    "with_integrator",
    "check_settings",
    "make_record",
    "series_arrays",
    "decimate",
    "attach_conveying",
    "conveying_arrays",
    "compute_dsm",
    "compute_robustness",
    "compute_solve",
    "compute_study",
    "compute_sweep",
    "compute_tradeoff",
    "run_cache",
    "ROBUSTNESS_TIMINGS",
    "failed_runs",
    "summarize_dsm",
    "summarize_robustness",
    "summarize_solve",
    "summarize_study",
    "summarize_sweep",
    "summarize_tradeoff",
]
