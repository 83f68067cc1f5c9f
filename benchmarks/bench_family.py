"""The generated feeder family (``solver.model.family.random_feeder``) through the chain and the
study (issue 18).

    .venv/bin/python benchmarks/bench_family.py [--seeds 0-19] [--no-study]

Per feeder: whether it solves with its own settings (RK4 at ts = 1e-5 s, the pole bound from
the step), and, when RK4 cannot follow the feeder itself at that step (its own fastest pole,
Eq. 1, beyond RK4's limit: the solver refuses before the redefinition and says so), with the
exact integrator instead; the imposed outputs' error RMS over their desired RMS (the worst
output) over the whole run and over the last period; how the redefinition went (the zeros
"assigned", followed over "all" harmonics, or the "collocated" fallback, its reason printed
below the table) and the time.  With the study: the steady non-uniformity of the exact
periodic inverse, original against modified, which DSM objective won
(``study.run_study(d).selection``) and the causal chain's steady variation
(``causal_steady``).  Timings are wall-clock on a shared machine.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from workbench.solver.dsm.study import run_study
from workbench.solver.model.family import random_feeder
from workbench.solver.model.reference import Reference
from workbench.solver.pipeline.solving import solve


def seeds(spec: str) -> list[int]:
    out = []
    for part in spec.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def imposed_errors(res) -> tuple[float, float]:
    """Worst imposed output's error RMS / desired RMS over the whole run and the last period."""
    t = res.simulation.t
    last = t >= t[-1] - Reference(res.design.reference).period + 1e-12
    whole, lastp = [], []
    for o in res.design.outputs:
        e = res.desired[o]
        z = res.simulation.z[:, res.system.index(o)]
        whole.append(np.sqrt(np.mean((e - z) ** 2)) / np.sqrt(np.mean(e**2)))
        lastp.append(np.sqrt(np.mean((e - z)[last] ** 2)) / np.sqrt(np.mean(e[last] ** 2)))
    return float(max(whole)), float(max(lastp))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0-19")
    ap.add_argument("--no-study", action="store_true")
    args = ap.parse_args()
    head = (
        f"{'feeder':>9} {'N_e':>3} {'N_A':>3} {'integr.':>7} {'solved':>6} {'whole %':>8} "
        f"{'last %':>8} {'redefinition':>12} {'s':>6}"
    )
    if not args.no_study:
        head += (
            f" | {'steady orig [m]':>15} {'modified [m]':>12} {'var %':>7} {'winner':>11} "
            f"{'causal var %':>12} {'study s':>7}"
        )
    print(head)
    reasons = []
    for seed in seeds(args.seeds):
        d = random_feeder(seed)
        t0 = time.perf_counter()
        res = solve(d)
        integ = d.simulation.integrator
        if not res.success and "too long for the feeder model" in res.message:
            d = replace(d, simulation=replace(d.simulation, integrator="exact"))
            integ = "exact*"
            res = solve(d)
        sec = time.perf_counter() - t0
        if res.success:
            whole, lastp = imposed_errors(res)
            red = res.redefinition
            if np.array_equal(red.S_tilde, res.system.B.T):
                how = "collocated"
                reasons.append(f"{d.name}: {red.fallback}")
            elif red.drive == "motion":
                how = "assigned" if red.drive_harmonics is not None else "assigned/all"
            else:
                how = "outputs"
            row = (
                f"{d.name:>9} {d.beam.elements:>3} {len(d.actuators):>3} {integ:>7} {'yes':>6} "
                f"{100 * whole:8.2f} {100 * lastp:8.3f} "
                f"{how:>12} {sec:6.1f}"
            )
        else:
            row = (
                f"{d.name:>9} {d.beam.elements:>3} {len(d.actuators):>3} {integ:>7} {'no':>6} "
                f"{'':>8} {'':>8} {'':>12} {sec:6.1f}"
            )
        if not args.no_study:
            t1 = time.perf_counter()
            sel = run_study(d).selection
            modified = (
                sel["original"]
                if sel["kept_original"]
                else min(c["nonuniformity_rms"] for c in sel["candidates"])
            )
            causal = sel.get("causal_steady")
            cv = f"{causal['variation_pct']:12.1f}" if causal else f"{'-':>12}"
            row += (
                f" | {sel['original']:15.4g} {modified:12.4g} {sel['variation_pct']:7.1f} "
                f"{sel['winner']:>11} {cv}"
                f" {time.perf_counter() - t1:7.1f}"
            )
        print(row, flush=True)
        if not res.success:
            print(f"{'':>9} refused: {res.message}")
    print(
        "* RK4 at the feeder's ts cannot follow the feeder itself (the solver refuses and names "
        "the step that would): "
        "solved with simulation.integrator = 'exact'"
    )
    print(f"collocated fallbacks ({len(reasons)}), with the reason each result gives:")
    for r in reasons:
        print(f"  {r}")


if __name__ == "__main__":
    main()
