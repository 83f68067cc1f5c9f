"""Issue 34: simulation, metrics and conveying near their limits, beside python-control.

Prints, in one run, for the paper's feeder (0.3 s at Ts = 0.01 ms, 30,000 steps):

* python-control's ``forced_response`` of Eq. 1 in state space with the same forces;
* the inversion (Eq. 9 integrated, Eqs. 6 and 10) plus its verification (Eq. 1), for RK4 and
  for the exact discretization, in ms and relative to ``forced_response`` (target 0.05x);
* the verification simulation alone, the Table-2 metrics and the conveying figures, in ms;
* ``workbench robustness models/paper-feeder.toml --samples N --tolerance stiffness=5
  --workers W`` for W = 1 and 2 (the CLI as a user runs it): the wall time (target 60 s for
  10,000 samples with 2 workers) and the samples' part, and its speed-up from 1 to 2 workers
  (target 1.6x).

Every in-process figure is the best of ``--repeat``; the process's allocator is as Python
leaves it, and the in-process figures are given again after ``keep_freed_memory`` (the policy
each robustness task applies: it keeps freed pages for the next arrays).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_limits.py \
        [--samples 10000] [--workers 1,2] [--repeat 7]

``--samples 0`` skips the robustness runs.  Needs ``pip install -e '.[bench]'``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def best_ms(fn, repeat):
    out, best = None, np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best, out


def in_process(repeat: int, label: str, state: dict) -> None:
    import control

    from workbench.solver.analysis.conveying import conveying_of_run
    from workbench.solver.inverse.inversion import causal_inversion
    from workbench.solver.inverse.simulation import simulate
    from workbench.solver.pipeline.verification import verified_figures

    res, design, ref = state["res"], state["design"], state["ref"]
    system, t, ts = res.system, res.simulation.t, design.simulation.ts
    f = np.ascontiguousarray(res.inversion.f)
    A, Bs = system.state_space()
    plant = control.ss(A, Bs, np.eye(A.shape[0]), np.zeros((A.shape[0], f.shape[1])))
    fr, _ = best_ms(lambda: control.forced_response(plant, t, f.T), max(3, repeat // 2))
    print(f"[{label}] python-control forced_response of Eq. 1 (28 states): {fr:.1f} ms")
    eta_fn = lambda tt: ref.desired(design.outputs, tt)  # noqa: E731
    rd = res.redefinition
    for integ in ("rk4", "exact"):
        inv_ms, inv = best_ms(
            lambda integ=integ: causal_inversion(
                res.partition, res.output_map, rd.internal, eta_fn, t, integ
            ),
            repeat,
        )
        for method in ("lifted", "blocked"):
            sim_ms, sim = best_ms(
                lambda integ=integ, inv=inv, method=method: simulate(
                    system, inv.f, ts, integ, design.simulation.hold, method
                ),
                repeat,
            )
            print(
                f"[{label}] {integ:5s}: inversion {inv_ms:6.2f} ms + verification ({method}) "
                f"{sim_ms:6.2f} ms = {inv_ms + sim_ms:6.2f} ms = "
                f"{(inv_ms + sim_ms) / fr:.3f}x forced_response (target 0.05x)"
            )
    sims = {
        m: best_ms(lambda m=m: simulate(system, f, ts, "rk4", design.simulation.hold, m), repeat)[0]
        for m in ("lifted", "blocked", "loop")
    }
    from workbench.solver.inverse.simulation import simulate_positions

    labels = [lab for lab in system.labels if lab[0] in "yp" or lab == "xt"]
    pos_ms, _ = best_ms(lambda: simulate_positions(system, f, ts, labels, "rk4"), repeat)
    print(
        f"[{label}] simulation of Eq. 1 (RK4): lifted {sims['lifted']:.2f} ms, blocked scan "
        f"{sims['blocked']:.2f} ms, step by step {sims['loop']:.1f} ms; the {len(labels)} "
        f"coordinates the metrics need, lifted: {pos_ms:.2f} ms"
    )
    met_ms, _ = best_ms(
        lambda: verified_figures(design, system, ref, res.simulation, res.inversion.f), repeat
    )
    from workbench.solver.pipeline.metrics import tracking_metrics

    tm_ms, _ = best_ms(
        lambda: tracking_metrics(
            t,
            res.simulation.z,
            system.labels,
            res.desired,
            design.outputs,
            design.interest,
            res.inversion.f,
            system.forces,
            ref.period,
        ),
        repeat,
    )
    conv_ms, _ = best_ms(lambda: conveying_of_run(res), repeat)
    print(
        f"[{label}] metrics {tm_ms:.2f} ms "
        f"(with the desired motion and the NMP floor, verified_figures: {met_ms:.2f} ms); "
        f"conveying (5 nodes) {conv_ms:.2f} ms"
    )


def robustness_runs(samples: int, workers: list[int]) -> None:
    exe = ROOT / ".venv" / "bin" / "workbench"
    times = {}
    for w in workers:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "r.json"
            cmd = [
                str(exe),
                "robustness",
                str(ROOT / "models" / "paper-feeder.toml"),
                "--samples",
                str(samples),
                "--tolerance",
                "stiffness=5",
                "--workers",
                str(w),
                "--json",
                str(out),
            ]
            load0 = os.getloadavg()[0]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            wall = time.perf_counter() - t0
            doc = json.loads(out.read_text())
        times[w] = doc["sample_seconds"]
        print(
            f"workbench robustness --samples {samples} --workers {w}: wall {wall:.1f} s "
            f"(target 60 s with 2 workers), samples' part {doc['sample_seconds']:.1f} s "
            f"({1e3 * doc['sample_seconds'] / (2 * samples):.2f} ms a design-sample), "
            f"{len(doc['failed'])} failed; load average before {load0:.2f}"
        )
    if 1 in times and 2 in times:
        print(f"samples' part, 1 -> 2 workers: x{times[1] / times[2]:.2f} (target x1.6)")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=10000)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    from threadpoolctl import threadpool_limits

    from workbench.distributed import keep_freed_memory
    from workbench.modelfile import load_model
    from workbench.solver.model.reference import Reference
    from workbench.solver.pipeline.solving import solve

    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
    design = load_model(ROOT / "models" / "paper-feeder.toml")
    t0 = time.perf_counter()
    with threadpool_limits(1):
        res = solve(design)
        assert res.success, res.message
        state = {"res": res, "design": design, "ref": Reference(design.reference)}
        print(
            f"paper feeder solved in {time.perf_counter() - t0:.2f} s "
            f"({design.simulation.steps} steps)"
        )
        in_process(args.repeat, "default allocator", state)
        keep_freed_memory()
        in_process(args.repeat, "freed memory kept", state)
    if args.samples > 0:
        robustness_runs(args.samples, [int(w) for w in args.workers.split(",")])
    return 0


if __name__ == "__main__":
    sys.exit(main())
