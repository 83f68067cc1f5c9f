"""The robustness study spread over a cluster: nominal drives, sampled batches, summary."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence

from ..solver.analysis.perturbation import expand_tolerances
from ..solver.analysis.robustness import OpenLoopDrive, RobustnessProblem, robustness_batch
from ..solver.analysis.statistics import summarize_robustness
from ..solver.model.design import FeederDesign
from ..solver.model.schema import DesignError
from .clusters import _warm, map_batches, n_workers, split


def sensitivity_label(s: dict) -> str:
    """``kx +0.85`` (monotonic) or ``kx |d| +0.85`` (either sign): the stronger of a
    sensitivity row's two rank correlations."""
    rc, ra = s["rank_correlation"], s["abs_rank_correlation"]
    if ra is not None and (rc is None or abs(ra) > abs(rc)):
        return f"{s['parameter']} |d| {ra:+.2f}"
    return f"{s['parameter']} {rc:+.2f}" if rc is not None else f"{s['parameter']} -"


def nominal_drives(
    design: FeederDesign,
    designs: Sequence[str] = ("original", "modified"),
    study=None,
    cache=None,
) -> dict[str, OpenLoopDrive]:
    """The nominal drives: the study's original and modified designs with their causal forces
    (``study``, or ``run_study(design)`` when only the original is asked for, ``solve``).
    ``cache``: the redefinition cache the study or the solve searches through (``runs.run_cache``:
    a design already solved, by the CLI, the dashboard or an earlier run, is not searched again;
    a cold search's result is the search's, bitwise)."""
    bad = set(designs) - {"original", "modified"}
    if bad or not designs:
        raise DesignError(
            "designs", f"one or both of original, modified; got {', '.join(designs) or 'none'}"
        )
    if study is None:
        if "modified" in designs:
            from ..solver.dsm.study import run_study

            study = run_study(design, cache=cache)
        else:
            from ..solver.pipeline.solving import solve

            return {"original": OpenLoopDrive.from_solve("original", solve(design, cache=cache))}
    pairs = {"original": study.original, "modified": study.modified}
    for name in designs:
        if not pairs[name].success:
            raise DesignError(f"study.{name}", f"the nominal solve failed: {pairs[name].message}")
    return {name: OpenLoopDrive.from_solve(name, pairs[name]) for name in designs}


def _robustness_failure(problem: RobustnessProblem):
    from ..solver.analysis.perturbation import perturbed, sample_deviations

    def failure(batch, reason):
        out = []
        for i in batch:
            dev = sample_deviations(
                problem.reference_design, problem.tolerances, problem.seed, i, problem.distribution
            )
            out.append(
                {
                    "sample": i,
                    "deviations": dev,
                    "seconds": 0.0,
                    "designs": {
                        n: {
                            "ok": False,
                            "reason": reason,
                            "parameters": perturbed(d.design, dev)[1],
                        }
                        for n, d in problem.drives.items()
                    },
                }
            )
        return out

    return failure


def _batch_size(n: int, workers: int, batch_size: int | None) -> int:
    if batch_size is not None:
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise DesignError("batch_size", f"must be a positive integer, got {batch_size!r}")
        return batch_size
    return max(
        1, math.ceil(n / (8 * max(1, workers)))
    )  # ~8 batches a worker: balance and a moving progress bar


def robustness(
    drives: Mapping[str, OpenLoopDrive],
    tolerances: Mapping[str, float],
    *,
    samples: int = 100,
    seed: int = 0,
    distribution: str = "normal",
    resolve: bool = False,
    client=None,
    batch_size: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[dict, list]:
    """Monte Carlo robustness of the open-loop ``drives`` (SPEC §7).

    Parameters
    ----------
    drives : mapping of str to OpenLoopDrive
        The nominal designs and their forces by name (``nominal_drives``).
    tolerances : mapping of str to float
        Relative, by parameter or group (``{"stiffness": 0.05, "kx": 0.02}``).
    samples, seed, distribution : int, int, str
        How many samples, their seed, ``"normal"`` or ``"uniform"``.
    resolve : bool
        Also re-solve each perturbed plant by the whole chain.
    client : distributed.Client, optional
        Runs the batches on it (``cluster``); None: serially in this process.
    batch_size : int, optional
        Samples per task; None: about eight tasks a worker.
    progress : callable, optional
        ``progress(done, failed)`` after each batch.

    Returns
    -------
    doc : dict
        ``summarize_robustness``'s document plus ``workers``, ``batches``, ``seconds`` and
        ``sample_seconds``.
    records : list of dict
        The samples' records (``robustness_batch``), by sample index.

    Examples
    --------
    >>> import dataclasses
    >>> from workbench.modelfile import load_model
    >>> d = load_model("models/paper-feeder.toml")
    >>> d = dataclasses.replace(d, simulation=dataclasses.replace(d.simulation, duration=0.2))
    >>> doc, recs = robustness(nominal_drives(d, ["original"]), {"stiffness": 0.02}, samples=4)
    >>> doc["workers"], doc["original"]["succeeded"], [r["sample"] for r in recs]
    (1, 4, [0, 1, 2, 3])
    >>> spread = doc["original"]["metrics"]["max_e_eta"]  # a 2 % plant error beats the model's
    >>> bool(spread["min"] > doc["original"]["nominal"]["max_e_eta"])
    True
    """
    t0 = time.perf_counter()
    tol = expand_tolerances([d.design for d in drives.values()], tolerances)
    problem = RobustnessProblem(
        drives=dict(drives),
        tolerances=tol,
        seed=int(seed),
        distribution=distribution,
        samples=samples,
        resolve=resolve,
    )
    workers = 1 if client is None else n_workers(client)
    batches = split(samples, _batch_size(samples, workers, batch_size))
    if client is not None:
        try:
            client.run(_warm)
        except Exception as exc:  # noqa: BLE001 - e.g. workers of a running cluster without this package
            raise DesignError(
                "scheduler",
                f"the workers cannot import the workbench solver: {type(exc).__name__}: {exc}",
            ) from None
    t1 = time.perf_counter()
    records = map_batches(
        robustness_batch,
        problem,
        batches,
        client=client,
        failure=_robustness_failure(problem),
        progress=progress,
        is_failed=lambda r: any(not e["ok"] for e in r["designs"].values()),
    )
    t2 = time.perf_counter()
    doc = summarize_robustness(problem, records)
    doc.update(
        {
            "workers": workers,
            "batches": len(batches),
            "sample_seconds": t2 - t1,
            "seconds": time.perf_counter() - t0,
        }
    )
    return doc, sorted(records, key=lambda r: r["sample"])
