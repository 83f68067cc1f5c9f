"""The registry of run kinds, and executing one: settings checked, computed, recorded."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

from .compute import (
    compute_dsm,
    compute_robustness,
    compute_solve,
    compute_study,
    compute_sweep,
    compute_tradeoff,
)
from .record import METHODS, RunRecord
from .summaries import (
    summarize_dsm,
    summarize_robustness,
    summarize_solve,
    summarize_study,
    summarize_sweep,
    summarize_tradeoff,
)


def _homotopy_progress(k, lam, cost):
    return 0.05 + 0.45 * lam, f"homotopy step {k}: lambda {lam:.2f}, cost {cost:.6g}"


def _tradeoff_progress(k, lam, cost):
    return 0.05 + 0.9 * lam, f"trade-off: bound {k + 1} done, DSM cost {cost:.6g}"


def _batch_progress(name):
    return lambda k, lam, failed: (0.05 + 0.9 * lam, f"{name}: {k} done, {int(failed)} failed")


@dataclass(frozen=True)
class RunKind:
    """One kind of run: how it is computed, summarized, labelled and what series it stores.

    ``compute(design, settings, callback=, cache=, progress=)`` gives the solver's result for
    the prepared design (:func:`prepare`); ``summarize(design, result)`` the record's status,
    message, timings, summary and arrays; ``designs`` the prefixes of the designs whose series
    (:data:`SERIES_KEYS`) the record stores (``""`` a solve's design, ``"original_"`` and
    ``"modified_"`` a study's); ``progress(k, lam, cost)`` turns the run's callback into a
    (fraction, text) for the worker; ``button``: a Run button among the dashboard's controls
    (robustness and sweep have panels of their own)."""

    name: str
    label: str
    settings: tuple
    compute: Callable
    summarize: Callable
    designs: tuple = ()
    progress: Callable = _homotopy_progress
    button: bool = True

    def design_names(self) -> dict:
        """{design name: series prefix}: ``{"design": ""}`` or a study's ``original_`` and
        ``modified_``."""
        return {(p.rstrip("_") or "design"): p for p in self.designs}


RUN_KINDS = {
    k.name: k
    for k in (
        RunKind(
            "solve",
            "solve (inverse dynamics, simulated)",
            ("integrator", "method"),
            compute_solve,
            summarize_solve,
            designs=("",),
        ),
        RunKind(
            "dsm",
            "DSM (structural modification, Table 1)",
            ("max_floor_ratio",),
            compute_dsm,
            summarize_dsm,
        ),
        RunKind(
            "study",
            "study (DSM, then original against modified, Tables 1 and 2)",
            ("methods", "max_floor_ratio"),
            compute_study,
            summarize_study,
            designs=("original_", "modified_"),
        ),
        RunKind(
            "tradeoff",
            "trade-off (the study for several bounds on the NMP floor)",
            ("ratios",),
            compute_tradeoff,
            summarize_tradeoff,
            progress=_tradeoff_progress,
        ),
        RunKind(
            "robustness",
            "robustness (Monte Carlo over the plant's parameters)",
            ("samples", "tolerances", "seed", "distribution", "designs", "integrator", "resolve"),
            compute_robustness,
            summarize_robustness,
            progress=_batch_progress("robustness"),
            button=False,
        ),
        RunKind(
            "sweep",
            "sweep (a grid of settings or parameters)",
            ("vary", "run", "method"),
            compute_sweep,
            summarize_sweep,
            progress=_batch_progress("sweep"),
            button=False,
        ),
    )
}
"""The run kinds, by name, in the order the CLI and the dashboard list them."""


def check_settings(kind: str, settings: dict | None) -> dict:
    """``settings`` as a dict, refused (ValueError naming it) for an unknown kind or setting."""
    if kind not in RUN_KINDS:
        raise ValueError(f"run kind {kind!r}: one of {', '.join(RUN_KINDS)}")
    settings = dict(settings or {})
    unknown = set(settings) - set(RUN_KINDS[kind].settings)
    if unknown:
        raise ValueError(f"{kind} settings: unknown {', '.join(sorted(unknown))}")
    if settings.get("method", "causal") not in METHODS:
        raise ValueError(f"{kind} settings.method: one of {', '.join(METHODS)}")
    return settings


def with_integrator(design, integrator: str | None):
    """The design with ``simulation.integrator`` overridden (``None``: unchanged)."""
    if not integrator:
        return design
    return design.with_changes(simulation=replace(design.simulation, integrator=integrator))


def prepare(design, settings: dict):
    """The design a run with ``settings`` computes: the integrator override and the bound on
    the modified design's NMP floor applied (validated like the model file's keys)."""
    design = with_integrator(design, settings.get("integrator"))
    if settings.get("max_floor_ratio") is not None:
        design = design.with_floor_ratio(settings["max_floor_ratio"])
    return design


def make_record(kind: str, design, result, settings: dict | None = None) -> RunRecord:
    """The :class:`RunRecord` of ``result``, computed by ``kind`` on the prepared ``design``."""
    return RunRecord(
        kind=kind, settings=dict(settings or {}), **RUN_KINDS[kind].summarize(design, result)
    )


def execute(
    design, kind: str, settings: dict | None = None, callback=None, *, cache=None, progress=None
) -> RunRecord:
    """Run ``kind`` on ``design`` with ``settings``; never raises for a design that is valid.

    Single-threaded BLAS throughout: the matrices are small, and the same floating-point
    path wherever a run is made (CLI, worker, replay) keeps recomputations identical on one
    machine.  For a solve, ``cache`` (a ``solver.inverse.redefinition.RedefinitionCache``, kept by a
    caller that runs many jobs) reuses and warm-starts redefinitions and ``progress(event)``
    receives the redefinition's progress events (``event["fraction"]``, ``event["text"]``).
    ``callback(k, lam, cost, p)`` receives the homotopy's steps (dsm, study), the trade-off's
    bounds or the batches of a robustness run or a sweep (``RunKind.progress`` reads them).
    """
    from threadpoolctl import threadpool_limits

    settings = check_settings(kind, settings)
    with threadpool_limits(1):
        run_design = prepare(design, settings)
        result = RUN_KINDS[kind].compute(
            run_design, settings, callback=callback, cache=cache, progress=progress
        )
        return make_record(kind, run_design, result, settings)
