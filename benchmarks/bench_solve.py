"""Whole causal solves against python-control.

All in one run, on one core (the workbench's BLAS policy), best of ``--repeat``:

* python-control's ``forced_response`` of the same 28-state system (Eq. 1, all states as
  outputs) over the same 0.3 s at Ts = 1e-5 s, driven by the solve's forces: the yardstick;
* the whole cold causal solve of the paper's feeder (assembly, redefinition, inversion,
  verification, metrics; no cache), as a multiple of it (target <= 1x), and the
  redefinition alone (the closed form: a few milliseconds);
* the same solve after an edit (leaf spring k_a2 + 1 %) through a cache that holds the
  unedited design: the cold figures (a cache is only a cache), and a design seen again;
* inversion + verification alone, for RK4 and for the exact discretization (target <= 0.05x),
  and the verification simulation, the metrics and the conveying figures alone;
* scaling of the whole cold solve: N_b = 4, 8, 16, 32, 48, 100 elements with 3 actuators,
  and N_A = 2, 3, 5 actuators on 8 elements (exact integrator; targets N_b = 32 <= 1 s,
  N_b = 100 <= 5 s).

python-control is a benchmark-only dependency (``pip install control``; the workbench's
``bench`` extra), never imported by the workbench itself.

    .venv/bin/python benchmarks/bench_solve.py [--repeat N] [--no-scaling | --scaling-only]
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from workbench import blas
from workbench.modelfile import load_model
from workbench.solver.inverse.redefinition import RedefinitionCache
from workbench.solver.model.assembly import assemble
from workbench.solver.pipeline.solving import solve

blas.apply()  # an entry point: the workbench's single-threaded BLAS

ROOT = Path(__file__).resolve().parents[1]


def best_of(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def forced_response_seconds(design, f, repeat):
    import control

    A, B = assemble(design).state_space()
    n = A.shape[0]
    sys_ = control.ss(A, B, np.eye(n), np.zeros((n, B.shape[1])))
    t = np.arange(design.simulation.steps + 1) * design.simulation.ts
    sec, _ = best_of(lambda: control.forced_response(sys_, t, f.T), repeat)
    return sec, n


def edited(design, factor=1.01, actuator=1):
    acts = list(design.actuators)
    acts[actuator] = replace(acts[actuator], stiffness=acts[actuator].stiffness * factor)
    return replace(design, actuators=tuple(acts))


def scaled_feeder(design, n_el, n_act):
    """The paper's feeder meshed with ``n_el`` elements and ``n_act`` actuators spread
    evenly between the supports; outputs: the tray's y at every actuator node but the middle
    one, and x_t (the paper's y2, y4, xt for 4 elements and 3 actuators).  The redefinition
    has the long feeder's sigma (8 1/s) and force gain bound (3e4 kg), |pole| <= 1e9 rad/s
    (finer meshes have stiffer modes; the exact integrator follows any pole) and the paper's
    search effort."""
    nodes = [int(round(1 + (i + 1) * n_el / (n_act + 1))) for i in range(n_act)]
    a0 = design.actuators[0]
    acts = tuple(replace(a0, name=f"a{i + 1}", node=nd) for i, nd in enumerate(nodes))
    sups = tuple(
        replace(s, node=n_el + 1) if s.node == design.beam.elements + 1 else s
        for s in design.supports
    )
    drop = n_act // 2
    outs = tuple(f"y{nd}" for i, nd in enumerate(nodes) if i != drop) + ("xt",)
    interest = (
        tuple(f"y{i}" for i in range(1, n_el + 2))
        + tuple(f"phi{i}" for i in range(1, n_el + 2))
        + ("xt",)
    )
    desired = {**{f"y{i}": "vertical" for i in range(1, n_el + 2)}, "xt": "horizontal"}
    return replace(
        design,
        name=f"scaled-{n_el}x{n_act}",
        beam=replace(design.beam, elements=n_el),
        actuators=acts,
        supports=sups,
        outputs=outs,
        interest=interest,
        nodal_masses=(),
        reference=replace(design.reference, desired=desired),
        redefinition=replace(design.redefinition, sigma=8.0, max_pole=None, max_force_gain=3e4),
        yardsticks=replace(design.yardsticks, output_tolerances=None),
        simulation=replace(design.simulation, integrator="exact"),
        dsm=replace(design.dsm, variables=()),
    )


def load():
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def verdict(value, target):
    return "met" if value <= target else "NOT met"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-scaling", action="store_true")
    ap.add_argument("--scaling-only", action="store_true")
    args = ap.parse_args()
    t_start = time.perf_counter()
    print(f"load average before: {load()} ({os.cpu_count()} cores)")
    d = load_model(ROOT / "models" / "paper-feeder.toml")
    if not args.scaling_only:
        paper(d, args.repeat)
    if not args.no_scaling:
        scaling(d)
    wall = time.perf_counter() - t_start
    print(f"load average after: {load()}; benchmark wall time {wall:.1f} s")


def paper(d, repeat):
    """The paper's feeder: cold, two at a time, warm, cache hit, inversion + verification."""
    cold = solve(d)
    assert cold.success, cold.message
    # the solve and the yardstick alternate, so that both see the same load (2 shared cores)
    pairs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        timed = solve(d)
        pairs.append((time.perf_counter() - t0, forced_response_seconds(d, cold.inversion.f, 1)[0]))
    cold_s, fr = min(p[0] for p in pairs), min(p[1] for p in pairs)
    n = 2 * cold.system.n
    ratios = sorted(a / b for a, b in pairs)
    sim = d.simulation
    print(f"paper feeder, {sim.duration:g} s at Ts = {sim.ts:g} s ({sim.steps} steps), {n} states")
    print(f"  python-control forced_response:       {fr * 1e3:8.1f} ms  (1.00x)")
    red = timed.redefinition  # a timed solve's: the first one pays the process's one-time imports
    x = cold_s / fr
    print(
        f"  whole cold causal solve:              {cold_s * 1e3:8.1f} ms  ({x:5.2f}x; target <= 1x "
        f"{verdict(x, 1)})  redefinition {red.seconds * 1e3:.1f} ms, "
        f"{red.evaluations} constructions"
    )
    print(f"    per alternating pair: {', '.join(f'{r:.2f}x' for r in ratios)}")
    d2 = edited(d)
    cold2 = solve(d2)

    def warm():
        cache = RedefinitionCache()
        solve(d, cache=cache)  # as in the dashboard's worker after solving d
        t0 = time.perf_counter()
        out = solve(d2, cache=cache)
        return time.perf_counter() - t0, out

    warm_s, w = min((warm() for _ in range(repeat)), key=lambda p: p[0])
    same = float(
        np.max(np.abs(w.inversion.f - cold2.inversion.f)) / np.abs(cold2.inversion.f).max()
    )
    print(
        f"  after an edit (k_a2 + 1 %), cache of the unedited design: {warm_s * 1e3:8.1f} ms  "
        f"({warm_s / fr:5.2f}x); forces against the edit's cold solve: {same:.1e} relative "
        f"(target <= 1e-6 {verdict(same, 1e-6)})"
    )
    cache = RedefinitionCache()
    solve(d, cache=cache)
    hit_s, _ = best_of(lambda: solve(d, cache=cache), repeat)
    print(f"  the same design again (cache hit):    {hit_s * 1e3:8.1f} ms  ({hit_s / fr:5.2f}x)")
    chain_figures(d, cold, fr, repeat)


def chain_figures(d, cold, fr, repeat):
    """Inversion + verification for both integrators beside the yardstick (target <= 0.05x,
    measured alternately with forced_response so that both see the same load), and the
    simulation, the metrics and the conveying figures alone."""
    from workbench.solver.analysis.conveying import conveying_of_run

    for integrator in ("rk4", "exact"):
        di = d.with_changes(simulation=replace(d.simulation, integrator=integrator))
        red = solve(di).redefinition
        pairs, runs = [], []
        for _ in range(max(repeat, 5)):
            r = solve(di, redefinition=red)
            runs.append(r)
            iv = r.timings["inversion_s"] + r.timings["simulation_s"]
            pairs.append((iv, forced_response_seconds(di, cold.inversion.f, 1)[0]))
        iv, frb = min(p[0] for p in pairs), min(p[1] for p in pairs)
        x = iv / frb
        best = {k: min(rr.timings[k] for rr in runs) for k in ("inversion_s", "simulation_s")}
        met = min(rr.timings["metrics_s"] for rr in runs)
        conv = min(conveying_of_run(runs[0]).seconds for _ in range(3))
        print(
            f"  inversion + verification ({integrator:5s}): {iv * 1e3:8.1f} ms  ({x:5.3f}x of "
            f"forced_response {frb * 1e3:.0f} ms in the same run; target <= 0.05x "
            f"{verdict(x, 0.05)}); inversion {best['inversion_s'] * 1e3:.1f} ms, simulation "
            f"{best['simulation_s'] * 1e3:.1f} ms, metrics {met * 1e3:.1f} ms, conveying "
            f"{conv * 1e3:.1f} ms"
        )
        ratios = sorted(a / b for a, b in pairs)
        print(f"    per alternating pair: {', '.join(f'{r:.3f}x' for r in ratios)}")


def scaling(d):
    """The whole cold solve for N_b = 4 .. 100 (3 actuators) and N_A = 2, 3, 5 (8 elements)."""
    print("scaling, whole cold causal solve (exact integrator, 0.3 s at 1e-5 s):")
    targets = {(32, 3): 1.0, (100, 3): 5.0}
    for n_el, n_act in ((4, 3), (8, 3), (16, 3), (32, 3), (48, 3), (100, 3), (8, 2), (8, 5)):
        ds = scaled_feeder(d, n_el, n_act)
        sec, rs = best_of(lambda ds=ds: solve(ds), 1)
        if rs.success:
            tm = rs.timings
            iv = (tm.get("inversion_s", 0) + tm.get("simulation_s", 0)) * 1e3
            red = rs.redefinition
            tail = (
                f"redefinition {red.seconds * 1e3:.0f} ms"
                f"{' (' + red.fallback[:60] + ' -> collocated)' if red.fallback else ''}, "
                f"inversion + verification {iv:.0f} ms"
            )
        else:
            tail = rs.message[:100]
        t = targets.get((n_el, n_act))
        target = f"  (target <= {t:g} s: {verdict(sec, t)})" if t else ""
        print(
            f"  N_b = {n_el:3d}, N_A = {n_act}: {sec:6.2f} s  N = {rs.system.n:3d}  {tail}{target}",
            flush=True,
        )


if __name__ == "__main__":
    main()
