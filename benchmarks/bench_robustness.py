"""Robustness benchmark: 1000 open-loop samples of the paper's feeder, both designs of the
study (original and DSM-modified), on a LocalCluster of 1 and of 2 workers.

Prints the time of the nominal study, the cluster start-up, the samples' part and the
whole run (study + start-up + samples, what `workbench robustness` takes), the speed-up of
2 workers over 1 on the samples' part, the machine's load average before and after, and
what the study finds: the spread of the Table-2 figures of the original and the modified
design at 2 % and at 5 % on the stiffnesses.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_robustness.py \
        [--samples 1000] [--integrator exact|rk4]

Targets: 10000 samples (``--samples 10000``) with 2 workers within 60 s; the samples' part
with 2 workers at least 1.6x faster than with 1.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

KEYS = (
    "max_e_yt",
    "max_e_yni",
    "max_e_phi",
    "last_max_e_yt",
    "last_max_e_yni",
    "rms_e_eta",
    "rms_y2",
    "rms_y4",
    "rms_xt",
)


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument(
        "--integrator",
        choices=("exact", "rk4"),
        default="exact",
        help="integrator of the nominal verification run and of every sample (default exact)",
    )
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--workers", default="1,2", help="cluster sizes to time (default 1,2)")
    args = ap.parse_args()
    from threadpoolctl import threadpool_limits

    from workbench.distributed import cluster, nominal_drives, robustness, sensitivity_label
    from workbench.modelfile import load_model

    root = Path(__file__).resolve().parents[1]
    design = load_model(root / "models" / "paper-feeder.toml")
    design = design.with_changes(simulation=replace(design.simulation, integrator=args.integrator))
    print(f"load average before: {load()} (1, 5, 15 min; {os.cpu_count()} cores)")
    n = args.samples
    with threadpool_limits(1):
        t0 = time.perf_counter()
        drives = nominal_drives(design)
        study_s = time.perf_counter() - t0
    print(
        f"nominal study (DSM + both designs solved): {study_s:.2f} s; {n} samples x 2 designs, "
        f"{design.simulation.steps} steps each ({args.integrator})"
    )
    docs = {}
    times = {}
    for w in [int(x) for x in args.workers.split(",")]:
        t1 = time.perf_counter()
        with cluster(workers=w) as client:
            t2 = time.perf_counter()
            doc, _ = robustness(
                drives, {"stiffness": 0.05}, samples=n, seed=args.seed, client=client
            )
            if w == 2:
                docs[0.05] = doc
                docs[0.02], _ = robustness(
                    drives, {"stiffness": 0.02}, samples=n, seed=args.seed, client=client
                )
        start_s = t2 - t1
        times[w] = doc["sample_seconds"]
        print(
            f"{w} worker(s): start-up {start_s:.2f} s, samples {doc['sample_seconds']:.2f} s "
            f"({1e3 * doc['sample_seconds'] / (2 * n):.1f} ms a design-sample), whole run (study + "
            "start-up + samples) "
            f"{study_s + start_s + doc['sample_seconds']:.2f} s; {len(doc['failed'])} failed"
        )
    if 1 in times and 2 in times:
        print(
            f"speed-up of 2 workers on the samples' part: x{times[1] / times[2]:.2f} (target x1.6)"
        )
    print(f"load average after: {load()}")
    for tol, doc in sorted(docs.items()):
        print(
            f"\nstiffness {tol * 100:g} % (normal, seed {args.seed}): relative spread (p95 - p5) / "
            "nominal, and p95 / nominal"
        )
        print(
            f"  {'':15s} {'original':>26s}   {'modified':>26s}   most sensitive (original | "
            "modified)"
        )
        for k in KEYS:
            cells, sens = [], []
            for which in ("original", "modified"):
                b = doc[which]
                q, nom = b["metrics"][k], b["nominal"][k]
                cells.append(
                    f"{nom:9.3g} {100 * (q['p95'] - q['p5']) / nom:6.1f}% x{q['p95'] / nom:5.3f}"
                )
                sens.append(sensitivity_label(b["sensitivity"][k][0]))
            print(f"  {k:15s} {cells[0]:>26s}   {cells[1]:>26s}   {sens[0]} | {sens[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
