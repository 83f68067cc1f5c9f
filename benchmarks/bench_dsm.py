"""Speed of the DSM (homotopy, Eqs. 11-23), of the whole study (issue 4) and of the optimal forces.

.venv/bin/python benchmarks/bench_dsm.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from workbench.modelfile import load_model  # noqa: E402
from workbench.solver.dsm.modification import structural_modification
from workbench.solver.dsm.study import run_study

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    d = load_model(ROOT / "models" / "paper-feeder.toml")
    best = min(structural_modification(d).seconds for _ in range(args.repeat))
    extra = ", then the force reduction" if d.dsm.reduce_forces else ""
    print(
        f"DSM (homotopy, {d.dsm.homotopy_steps} steps{extra}): {best * 1e3:.1f} ms best of "
        f"{args.repeat} (target 0.5 s; paper 5.2 s)"
    )
    runs = []
    for _ in range(args.repeat):
        t = time.perf_counter()
        st = run_study(d)
        runs.append((time.perf_counter() - t, st))
    runs.sort(key=lambda r: r[0])
    total, st = runs[0]
    median = runs[len(runs) // 2][0]
    o, m = st.original.timings, st.modified.timings
    print(
        f"whole study: {total:.2f} s best, {median:.2f} s median of {args.repeat} (target 1.5 s; "
        "the modified design in a forked "
        f"process beside the original): DSM {st.dsm.seconds:.3f} s, "
        f"original redefinition {o['redefinition_s']:.2f} s + chain "
        f"{o['inversion_s'] + o['simulation_s']:.3f} s, "
        f"modified redefinition {m['redefinition_s']:.2f} s + chain "
        f"{m['inversion_s'] + m['simulation_s']:.3f} s"
    )
    t = time.perf_counter()
    run_study(d)
    print(f"whole study, sequential: {time.perf_counter() - t:.2f} s")
    from workbench.solver.pipeline.solving import solve

    for name in ("paper-feeder", "long-feeder-8x2"):
        dm = load_model(ROOT / "models" / f"{name}.toml")
        ts = []
        for _ in range(max(1, args.repeat // 2)):
            r = solve(dm, method="optimal")
            ts.append((r.timings["inversion_s"], r.timings["total_s"]))
        inv, tot = min(ts)
        print(
            f"least-squares forces from rest ({name}, {dm.simulation.duration:g} s, knots every "
            f"{dm.yardsticks.knot_spacing:g} s): "
            f"{inv:.3f} s for the forces, {tot:.3f} s with verification and metrics"
        )
    t = time.perf_counter()
    run_study(d, methods=("causal", "optimal"))
    print(
        "whole study with the optimal forces beside the causal chain: "
        f"{time.perf_counter() - t:.2f} s"
    )
    from dataclasses import replace

    bounded = d.with_changes(dsm=replace(d.dsm, max_floor_ratio=2.0))
    r = structural_modification(bounded)
    print(
        f"DSM with the NMP floor bounded at 2 x the original's: {r.seconds:.2f} s (floor "
        f"x{r.comparison['floor']['ratio']:.3f})"
    )


if __name__ == "__main__":
    main()
