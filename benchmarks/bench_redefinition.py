"""The redefinition as a function of the design: Table 2 of the paper's file under 1e-8 edits
and other OpenBLAS kernels, beside the exact periodic inverse and the paper's figures.

* cold studies of ``models/paper-feeder.toml`` with one value changed by +-1e-8 of itself
  (every physical parameter with a non-zero value: 14 values, both signs): the spread of
  Table 2's max e_yt / e_yni / e_phi cuts (target 0.2 percentage points) and of each design's
  average force RMS (target 1 %);
* the same study on other OpenBLAS kernels (``OPENBLAS_CORETYPE``, in subprocesses; the
  kernels this CPU cannot run are skipped and said so);
* the last-period cuts and the exact periodic inverse's cuts beside the run's;
* the imposed RMS errors of both designs and each actuator's RMS and MAX force against the
  paper's original figures (SPEC §6).

    .venv/bin/python benchmarks/bench_redefinition.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from workbench import blas
from workbench.modelfile import load_model
from workbench.solver.analysis.perturbation import physical_parameters, with_parameters
from workbench.solver.dsm.study import run_study

blas.apply()  # an entry point: the workbench's single-threaded BLAS

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "paper-feeder.toml"
CUTS = ("max_e_yt", "max_e_yni", "max_e_phi")
PAPER_IMPOSED = {"y2": 2.51e-5, "y4": 9.76e-5, "xt": 1.26e-4}
PAPER_FORCES = {"f1": (105e3, 430e3), "f2": (121e3, 340e3), "f3": (115e3, 340e3)}


def figures(design) -> dict:
    st = run_study(design, methods=("causal", "periodic"))
    rows = {r["key"]: r for r in st.table2}
    out = {k: rows[k]["variation_pct"] for k in CUTS}
    out.update({f"last_{k}": rows[f"last_{k}"]["variation_pct"] for k in CUTS})
    for name in ("original", "modified"):
        half = getattr(st, name)
        out[f"force_{name}"] = float(np.mean([v["rms"] for v in half.metrics.forces.values()]))
        out[f"forces_{name}"] = {k: (v["rms"], v["max"]) for k, v in half.metrics.forces.items()}
        out[f"imposed_{name}"] = {o: half.metrics.errors[o]["rms"] for o in design.outputs}
        out[f"fallback_{name}"] = half.redefinition.fallback
    prow = {r["key"]: r for r in st.tables["periodic"]}
    out["periodic"] = {k: prow[k]["variation_pct"] for k in CUTS}
    return out


def kernel_run(core: str) -> dict | None:
    env = {**os.environ, "OPENBLAS_CORETYPE": core, "OPENBLAS_NUM_THREADS": "1"}
    here = str(Path(__file__).parent)
    code = (
        f"import json, sys; sys.path.insert(0, {here!r})\n"
        "from bench_redefinition import figures, MODEL\n"
        "from workbench.modelfile import load_model\n"
        "f = figures(load_model(MODEL))\n"
        "skip = ('forces_', 'imp')\n"
        "print(json.dumps({k: v for k, v in f.items() if not k.startswith(skip)}))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    if r.returncode != 0:
        return None
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="four values instead of all")
    args = ap.parse_args()
    t0 = time.perf_counter()
    d = load_model(MODEL)
    base = figures(d)
    params = {k: v for k, (v, _) in physical_parameters(d).items() if v != 0}
    if args.quick:
        params = {k: params[k] for k in ("kx", "EI", "ma2", "ka1")}
    rows = [("file", base)]
    for name, v in params.items():
        for sign in (1, -1):
            rows.append(
                (
                    f"{name} {'+' if sign > 0 else '-'}1e-8",
                    figures(with_parameters(d, {name: v * (1 + sign * 1e-8)})),
                )
            )
    n = len(rows) - 1
    print(f"cold studies of {MODEL.name}, one value changed by 1e-8 of itself ({n} studies):")
    head = ("case", "e_yt %", "e_yni %", "e_phi %", "F orig kN", "F mod kN")
    print("  " + " ".join(f"{h:>16s}" if i == 0 else f"{h:>10s}" for i, h in enumerate(head)))

    def line(name, f):
        fb = f.get("fallback_original") or f.get("fallback_modified") or ""
        cells = [f[k] for k in CUTS] + [f["force_original"] / 1e3, f["force_modified"] / 1e3]
        txt = " ".join(f"{c:10.4f}" for c in cells)
        print(f"  {name:>16s} {txt}" + (f"  fallback: {fb}" if fb else ""))

    for name, f in rows:
        line(name, f)
    cores = ("Haswell", "Sandybridge", "Prescott", "Nehalem", "SkylakeX")
    kern = []
    flags = open("/proc/cpuinfo").read() if os.path.exists("/proc/cpuinfo") else ""
    for core in cores:
        if core == "SkylakeX" and "avx512f" not in flags:
            print(f"  kernel {core}: skipped (this CPU has no AVX-512)")
            continue
        f = kernel_run(core)
        if f is None:
            print(f"  kernel {core}: could not run here")
            continue
        kern.append((f"kernel {core}", f))
        line(f"kernel {core}", f)
    allf = [f for _, f in rows + kern]

    def met(ok):
        return "met" if ok else "NOT met"

    print("spread over all of them:")
    for k in CUTS:
        vals = [f[k] for f in allf]
        sp = max(vals) - min(vals)
        print(
            f"  {k} cut: {min(vals):.5f} .. {max(vals):.5f} %, spread {sp:.2e} pp "
            f"(target <= 0.2: {met(sp <= 0.2)})"
        )
    for k in ("force_original", "force_modified"):
        vals = np.array([f[k] for f in allf])
        sp = (vals.max() - vals.min()) / vals.mean() * 100
        print(f"  average force RMS, {k[6:]}: spread {sp:.2e} % (target <= 1 %: {met(sp <= 1)})")
    print("Table 2 cuts of the file (target: each at least 50 %; the paper -49 / -50 / -46 %):")
    for k in CUTS:
        print(
            f"  {k}: whole run {base[k]:.2f} %, last period {base['last_' + k]:.2f} %, "
            f"exact periodic inverse {base['periodic'][k]:.2f} %  ({met(base[k] <= -50)})"
        )
    print("imposed RMS errors against the paper's original figures:")
    for name in ("original", "modified"):
        txt = ", ".join(
            f"{o} {v * 1e6:.2f} um ({v / PAPER_IMPOSED[o]:.3f} x paper)"
            for o, v in base[f"imposed_{name}"].items()
        )
        print(f"  {name}: {txt}")
    print("forces RMS / MAX [kN] against the paper's Table 2 original (105/121/115, 430/340/340):")
    for name in ("original", "modified"):
        txt = ", ".join(
            f"{k} {r / 1e3:.1f} / {m / 1e3:.1f}"
            + ("" if r <= PAPER_FORCES[k][0] and m <= PAPER_FORCES[k][1] else " (above)")
            for k, (r, m) in base[f"forces_{name}"].items()
        )
        print(f"  {name}: {txt}; average RMS {base['force_' + name] / 1e3:.1f}")
    print(f"benchmark wall time {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
