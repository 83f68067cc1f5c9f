"""A design sweep spread over a cluster: each grid point solved or studied."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from ..glossary import axis_unit
from ..solver.analysis.sweeps import SweepProblem, sweep_batch, sweep_grid
from ..solver.model.design import FeederDesign
from .clusters import map_batches, n_workers, split


def sweep(
    design: FeederDesign,
    vary: Sequence[tuple[str, float, float, int]],
    *,
    run: str = "solve",
    method: str = "causal",
    client=None,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Solve (or study) ``design`` at every point of the grid ``vary`` = [(name, lo, hi, n)].

    Every point's design is built (and so validated) here before any work is sent.  Returns
    ``{"points": [{"values", "success", "message", "summary", "seconds"}, ...], "seconds"}``
    in grid order.
    """
    t0 = time.perf_counter()
    points = tuple(sweep_grid(vary))
    problem = SweepProblem(design=design, points=points, run=run, method=method)
    for i in range(len(points)):
        problem.design_at(i)  # a bad value is refused before the first solve
    workers = 1 if client is None else n_workers(client)

    def failure(batch, reason):
        return [
            {
                "index": i,
                "values": dict(points[i]),
                "success": False,
                "message": reason,
                "seconds": 0.0,
            }
            for i in batch
        ]

    t1 = time.perf_counter()
    records = map_batches(
        sweep_batch,
        problem,
        split(len(points), 1),
        client=client,
        failure=failure,
        progress=progress,
        is_failed=lambda r: not r["success"],
    )
    t2 = time.perf_counter()
    records.sort(key=lambda r: r["index"])
    return {
        "name": design.name,
        "run": run,
        "method": method,
        "vary": [
            {"name": n, "lo": lo, "hi": hi, "n": k, "unit": axis_unit(n, design)}
            for n, lo, hi, k in vary
        ],
        "points": records,
        "workers": workers,
        "point_seconds": t2 - t1,
        "seconds": time.perf_counter() - t0,
    }
