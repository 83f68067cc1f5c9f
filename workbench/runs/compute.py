"""Each run kind's computation, with its settings applied and its progress reported."""

from __future__ import annotations

import time

import numpy as np

from ..forking import auto_spawn, fork_spawn, when_parent_idle
from .record import DEFAULT_RATIOS


def _batches(callback, n):
    """A distributed run's ``progress(done, failed)`` as the run callback (k, share, failed)."""
    if callback is None:
        return None
    return lambda done, failed: callback(done, done / n, float(failed), None)


def run_cache(cache=None):
    """``cache``, or for a run without one (the CLI's, a replay's) a cache without warm starts:
    every search runs as a cold one, so the numbers are those of the run alone, but a design
    met twice in one run (the trade-off's original, once per bound) is searched once, and with
    ``WORKBENCH_CACHE_DIR`` set, once across runs and processes (``store``)."""
    if cache is not None:
        return cache
    from ..solver.inverse.redefinition import RedefinitionCache
    from ..store import default_store

    store = default_store()  # (an empty cache is falsy: tested against None)
    return store if store is not None else RedefinitionCache()


def compute_solve(design, settings, callback=None, cache=None, progress=None):
    from ..solver.pipeline.solving import solve

    # a lone solve may have the second core to itself: its redefinition's starts then run
    # two at a time (the outcome is the sequential one)
    return solve(
        design,
        method=settings.get("method", "causal"),
        cache=run_cache(cache),
        progress=progress,
        spawn=auto_spawn(),
    )


def compute_dsm(design, settings, callback=None, cache=None, progress=None):
    from ..solver.dsm.modification import structural_modification

    return structural_modification(design, callback=callback)


def compute_study(design, settings, callback=None, cache=None, progress=None):
    from ..solver.dsm.study import run_study

    methods = tuple(settings.get("methods", ("causal",)))
    return run_study(
        design,
        callback=callback,
        methods=methods,
        spawn=fork_spawn,
        cache=run_cache(cache),
        starts_spawn=when_parent_idle,
    )


def compute_tradeoff(design, settings, callback=None, cache=None, progress=None):
    from ..solver.dsm.study import floor_tradeoff

    ratios = [None if r is None else float(r) for r in settings.get("ratios", DEFAULT_RATIOS)]
    t0 = time.perf_counter()

    def step(i, r, st):
        if callback is not None:
            callback(i, (i + 1) / len(ratios), st.dsm.cost_final, st.dsm.p)

    rows = floor_tradeoff(
        design,
        ratios,
        callback=step,
        spawn=fork_spawn,
        cache=run_cache(cache),
        starts_spawn=when_parent_idle,
    )
    return rows, time.perf_counter() - t0


def _need(kind, settings, key):
    from ..solver.model.schema import DesignError

    if key not in settings:
        raise DesignError(
            f"settings.{key}",
            f"a {kind} run needs it (a run recorded without its settings cannot be recomputed)",
        )


def compute_robustness(design, settings, callback=None, cache=None, progress=None):
    """Serially in this process (the same batch functions as on a cluster)."""
    from ..distributed import nominal_drives, robustness

    _need("robustness", settings, "tolerances")
    t0 = time.perf_counter()
    # the nominal study through the caller's cache (the dashboard worker's: a study just run is
    # not searched again); a hit is bitwise what the search gives, so the record is what a
    # replay recomputes; both designs' halves side by side, as a study runs
    designs = tuple(settings.get("designs", ("original", "modified")))
    study = None
    if "modified" in designs:
        from ..solver.dsm.study import run_study

        study = run_study(
            design, spawn=fork_spawn, cache=run_cache(cache), starts_spawn=when_parent_idle
        )
    drives = nominal_drives(design, designs, study=study, cache=run_cache(cache))
    n = int(settings.get("samples", 100))
    doc, records = robustness(
        drives,
        settings["tolerances"],
        samples=n,
        seed=int(settings.get("seed", 0)),
        distribution=settings.get("distribution", "normal"),
        resolve=bool(settings.get("resolve", False)),
        progress=_batches(callback, n),
    )
    doc["name"] = design.name
    doc["seconds"] = time.perf_counter() - t0
    return doc, records


def compute_sweep(design, settings, callback=None, cache=None, progress=None):
    """Serially in this process (the same batch functions as on a cluster)."""
    from ..distributed import sweep

    _need("sweep", settings, "vary")
    vary = [(str(n), float(lo), float(hi), int(k)) for n, lo, hi, k in settings["vary"]]
    n = int(np.prod([v[3] for v in vary]))
    return sweep(
        design,
        vary,
        run=settings.get("run", "solve"),
        method=settings.get("method", "causal"),
        progress=_batches(callback, n),
    )
