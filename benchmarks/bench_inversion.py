"""Speed and memory of the causal inversion plus its verification simulation (issue 3).

Times, on one core, the inversion (Eq. 9 integration, Eqs. 6 and 10) plus the verification
simulation (Eq. 1, RK4) of the paper's feeder over 0.3 s at Ts = 0.01 ms, with the output
redefinition computed once beforehand (it is reported separately), and prints the peak
memory of that step.  Then the scaling: N_b = 10, 20, 40 and 2x, 4x the duration.

    .venv/bin/python benchmarks/bench_inversion.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import time
import tracemalloc
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np

from workbench.modelfile import load_model
from workbench.solver.pipeline.solving import solve

ROOT = Path(__file__).resolve().parents[1]


def chain_seconds(design, redefinition, repeat):
    best = np.inf
    for _ in range(repeat):
        r = solve(design, redefinition=redefinition)
        assert r.success, r.message
        best = min(best, r.timings["inversion_s"] + r.timings["simulation_s"])
    return best, r


def peak_memory_mb(design, redefinition):
    tracemalloc.start()
    solve(design, redefinition=redefinition)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def scaled_beam(design, n_el):
    """The paper's feeder meshed with n_el elements, actuators at the same places.

    The outputs are the actuator strokes (relative degree 2, minimum phase) so the exact
    inversion runs without a redefinition, and the exact integrator keeps the fixed step
    stable however stiff the finer mesh is: the timing is that of the chain alone.
    """
    acts = tuple(
        replace(a, node=int(round((a.node - 1) * n_el / design.beam.elements)) + 1)
        for a in design.actuators
    )
    sups = tuple(
        replace(s, node=n_el + 1) if s.node == design.beam.elements + 1 else s
        for s in design.supports
    )
    ref = replace(design.reference, desired={"s1": "throw", "s2": "throw", "s3": "throw"})
    return replace(
        design,
        beam=replace(design.beam, elements=n_el),
        actuators=acts,
        supports=sups,
        outputs=("s1", "s2", "s3"),
        interest=tuple(f"y{i}" for i in range(1, n_el + 2)) + ("xt",),
        nodal_masses=(),
        reference=ref,
        redefinition=replace(
            design.redefinition, mode="none", sigma=0.0, max_pole=1e12, min_damping=0.0
        ),
        simulation=replace(design.simulation, integrator="exact"),
        dsm=replace(design.dsm, variables=()),
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    d = load_model(ROOT / "models" / "paper-feeder.toml")
    t0 = time.perf_counter()
    first = solve(d)
    print(f"paper feeder, 0.3 s at Ts = 1e-5 s ({d.simulation.steps} steps)")
    print(
        f"  output redefinition (once): {first.redefinition.seconds:.3f} s, "
        f"{first.redefinition.evaluations} evaluations"
    )
    rd = first.redefinition
    sec, r = chain_seconds(d, rd, args.repeat)
    print(
        f"  inversion + verification simulation: {sec * 1e3:.1f} ms (best of {args.repeat}; "
        "target 50 ms; paper 1.7 s)"
    )
    print(
        f"     inversion {r.timings['inversion_s'] * 1e3:.1f} ms, "
        f"simulation {r.timings['simulation_s'] * 1e3:.1f} ms, "
        f"metrics {r.timings['metrics_s'] * 1e3:.1f} ms"
    )
    print(f"  peak memory of one solve (tracemalloc): {peak_memory_mb(d, rd):.1f} MiB")
    print("duration scaling (same redefinition):")
    for k in (1, 2, 4):
        dk = replace(d, simulation=replace(d.simulation, duration=0.3 * k))
        s, _ = chain_seconds(dk, rd, max(1, args.repeat // 2))
        print(f"  {0.3 * k:.1f} s ({dk.simulation.steps} steps): {s * 1e3:8.1f} ms")
    print(
        "mesh scaling (N_b elements; exact inversion of the strokes, exact integrator, "
        "0.3 s at 1e-5 s):"
    )
    for n_el in (4, 10, 20, 40):
        dn = scaled_beam(d, n_el)
        r0 = solve(dn)
        if not r0.success:
            print(f"  N_b = {n_el:3d}: {r0.message}")
            continue
        s, _ = chain_seconds(dn, r0.redefinition, max(1, args.repeat // 2))
        print(f"  N_b = {n_el:3d} (N = {r0.system.n:3d}): inversion + simulation {s * 1e3:8.1f} ms")
    print("yardstick methods (paper feeder, 0.3 s; forces from all harmonics the tolerance needs):")
    for method in ("periodic", "uniform"):
        best, rr = np.inf, None
        for _ in range(max(1, args.repeat // 2)):
            rr = solve(d, method=method)
            best = min(best, rr.timings["inversion_s"] + rr.timings["simulation_s"])
        print(
            f"  {method:8s}: forces + verification {best * 1e3:7.1f} ms, "
            f"whole solve {rr.timings['total_s']:.2f} s "
            f"({rr.harmonic_forces.orders.max()} harmonics)"
        )
    print(f"benchmark wall time {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
