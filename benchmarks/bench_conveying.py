"""What the conveying figures (solver/conveying.py) add to a whole study (issue 19: at most 20 %).

    .venv/bin/python benchmarks/bench_conveying.py [--repeat N] [--methods causal,optimal]

A study's record (``runs.execute``: the study, then its JSON document and arrays) with the
conveying figures off (``conveying.enabled = false``) and on; each best and median of N.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from workbench.modelfile import load_model  # noqa: E402
from workbench.runs import execute  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--methods", default="causal")
    ap.add_argument("--model", default=str(ROOT / "models" / "paper-feeder.toml"))
    args = ap.parse_args()
    d = load_model(args.model)
    settings = {"methods": [m.strip() for m in args.methods.split(",") if m.strip()]}
    designs = {
        "off": d.with_changes(conveying=replace(d.conveying, enabled=False)),
        "on": d.with_changes(conveying=replace(d.conveying, enabled=True)),
    }
    times = {"off": [], "on": []}
    conv = []
    for _ in range(args.repeat):
        for key in ("off", "on"):  # interleaved, so that a change of the machine's load hits both
            t = time.perf_counter()
            _, _, timings, summary, _ = execute(designs[key], "study", settings)
            times[key].append(time.perf_counter() - t)
            if key == "on":
                conv.append(timings.get("conveying_s", 0.0))
                assert "conveying" in summary["original"], "the conveying figures are missing"
    for key in times:
        times[key].sort()
    best_off, best_on = times["off"][0], times["on"][0]
    med_off, med_on = times["off"][len(times["off"]) // 2], times["on"][len(times["on"]) // 2]
    n_runs = 2 * len(settings["methods"])
    print(
        f"study ({', '.join(settings['methods'])}) of {d.name}, {args.repeat} repeats: without "
        f"conveying {best_off:.2f} s best, "
        f"{med_off:.2f} s median; with {best_on:.2f} s best, {med_on:.2f} s median"
    )
    print(
        f"conveying figures of the {n_runs} runs: {min(conv) * 1e3:.0f} ms (best), "
        f"{100 * min(conv) / best_off:.1f} % of the study; whole study "
        f"{100 * (best_on - best_off) / best_off:+.1f} % best, "
        f"{100 * (med_on - med_off) / med_off:+.1f} % median (target: at most +20 %)"
    )


if __name__ == "__main__":
    main()
