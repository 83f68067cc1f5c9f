"""Command line: ``workbench model | solve ...`` (SPEC §7).

Every command exits 0 on success and 2 with a one-line reason on bad input.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from .modelfile import ModelFileError, load_model
from .solver.design import DesignError

EXIT_BAD_INPUT = 2


class CliError(Exception):
    """Bad input detected by a command: printed as one line, exit code 2."""


def write_json_atomic(path: str | os.PathLike, data) -> None:
    """Write ``data`` as UTF-8 JSON via a temporary sibling and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2, ensure_ascii=False, allow_nan=False)
            fh.write("\n")
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


# ---------------------------------------------------------------------- model
def model_report(design) -> dict:
    """The ``workbench model`` document (SPEC §7)."""
    from .solver import Reference, assemble, natural_frequencies

    system = assemble(design)
    ref = Reference(design.reference)
    orders = ref.dominant_orders()
    labels = list(dict.fromkeys(list(design.outputs) + list(design.interest)))
    harm = ref.harmonics(labels, orders)
    return {
        "name": design.name,
        "dofs": list(system.labels),
        "forces": list(system.forces),
        "outputs": list(design.outputs),
        "natural_frequencies_hz": [float(f) for f in natural_frequencies(system)],
        "harmonics": [
            {
                "order": int(k),
                "hz": float(hz),
                "amplitude": {lab: float(harm.amplitude[j, i]) for j, lab in enumerate(labels)},
                "phase_deg": {lab: float(np.degrees(harm.phase[j, i])) for j, lab in enumerate(labels)},
            }
            for i, (k, hz) in enumerate(zip(harm.orders, harm.hz))
        ],
    }


def cmd_model(args) -> int:
    design = load_model(args.model)
    rep = model_report(design)
    print(f"model {rep['name']}: {len(rep['dofs'])} coordinates, {len(rep['forces'])} actuators")
    print("coordinates: " + " ".join(rep["dofs"]))
    print("outputs:     " + " ".join(rep["outputs"]))
    print("natural frequencies [Hz]: " + ", ".join(f"{f:.4g}" for f in rep["natural_frequencies_hz"]))
    print("dominant harmonics of the reference (amplitude [mm] of each output):")
    for h in rep["harmonics"]:
        amps = "  ".join(f"{lab} {h['amplitude'][lab] * 1e3:.4f}" for lab in rep["outputs"])
        print(f"  {h['hz']:8.2f} Hz (k={h['order']}):  {amps}")
    if args.json:
        write_json_atomic(args.json, rep)
    return 0


# ---------------------------------------------------------------------- solve
def _c(z) -> list:
    return [float(np.real(z)), float(np.imag(z))]


def solve_report(res) -> dict:
    """The ``workbench solve`` document (SPEC §7) of a :class:`SolveResult`."""
    design = res.design
    rd = res.redefinition
    doc = {
        "name": design.name,
        "success": bool(res.success),
        "message": res.message,
        "dofs": list(res.system.labels) if res.system is not None else list(design.labels),
        "outputs": list(design.outputs),
    }
    if rd is not None:
        doc["internal_dynamics"] = {
            "exact_poles": [_c(p) for p in rd.exact_poles],
            "exact_regular": bool(rd.exact.regular),
            "exact_infinite_poles": int(rd.exact.n_infinite),
            "transmission_zeros": [_c(z) for z in res.transmission_zeros] if res.transmission_zeros is not None else [],
            "stabilized_poles": [_c(p) for p in rd.stabilized_poles],
            "redefinition": {
                "mode": rd.mode,
                "success": bool(rd.success),
                "message": rd.message,
                "fictitious_output": {o: {lab: float(v) for lab, v in zip(design.labels, row) if v != 0.0} for o, row in zip(design.outputs, rd.S_tilde)},
                "spillover": [{"exact": _c(sp["exact"]), "stabilized": _c(sp["stabilized"]), "relative_shift": sp["relative_shift"]} for sp in rd.spillover],
                "predicted_error_rms": {o: float(v) for o, v in zip(design.outputs, rd.predicted_rms)},
                "predicted_error_per_harmonic": [
                    {"order": int(k), "hz": float(k * design.reference.frequency_hz), "error": {o: _c(e) for o, e in zip(design.outputs, row)}}
                    for k, row in zip(rd.orders, rd.predicted_error)
                ],
                "candidates": rd.candidates,
                "seconds": rd.seconds,
            },
        }
    m = res.metrics
    if m is not None:
        doc["errors"] = {lab: dict(v) for lab, v in m.errors.items()}
        doc["summary"] = dict(m.summary)
        doc["forces"] = {k: dict(v) for k, v in m.forces.items()}
        doc["average_force_rms"] = m.average_force_rms
        doc["last_period"] = res.last_period
    doc["timings"] = {k: float(v) for k, v in res.timings.items()}
    return doc


def _fmt_pole(p) -> str:
    return f"{p.real:10.4g} {'+' if p.imag >= 0 else '-'} {abs(p.imag):.4g}j"


def print_solve(doc, res) -> None:
    print(f"solve {doc['name']}: outputs {' '.join(doc['outputs'])}")
    rd = res.redefinition
    if rd is not None:
        ex = rd.exact
        kind = "regular" if ex.regular else f"singular (descriptor, {ex.n_infinite} infinite poles)"
        print(f"exact internal dynamics (Eq. 7): {kind}; finite poles [1/s]:")
        for p in rd.exact_poles:
            print(f"  {_fmt_pole(p)}{'   <- unstable' if p.real > 0 else ''}")
        if rd.internal is not None:
            print(f"stabilized internal dynamics (Eq. 9): {len(rd.stabilized_poles)} poles, max real part {rd.internal.max_real:.4g} 1/s")
            for p in rd.stabilized_poles:
                print(f"  {_fmt_pole(p)}")
        print(f"redefinition: {rd.message}")
    if not res.success:
        return
    m = res.metrics
    print("forces:            RMS [N]      MAX [N]")
    for k, v in m.forces.items():
        print(f"  {k:6s}      {v['rms']:10.4g}   {v['max']:10.4g}")
    print(f"  average RMS {m.average_force_rms:.4g} N")
    print("tracking errors:   RMS          MAX          (m; deg for rotations)")
    for lab, v in m.errors.items():
        tag = "imposed" if lab in res.design.outputs else ""
        print(f"  {lab:6s}      {v['rms']:10.4g}   {v['max']:10.4g}   {tag}")
    s = m.summary
    print(f"max e_eta {s['max_e_eta']:.4g} m, max e_yni {s['max_e_yni']:.4g} m, max e_phi {s['max_e_phi']:.4g} deg, max e_yt {s['max_e_yt']:.4g} m")
    print("last period, RMS error: simulated vs frequency-domain prediction")
    for lab, v in res.last_period.items():
        print(f"  {lab:6s}      {v['simulated_rms']:10.4g}   {v['predicted_rms']:10.4g}")
    t = res.timings
    print(f"timings: redefinition {t.get('redefinition_s', 0):.3f} s, inversion {t.get('inversion_s', 0):.4f} s, simulation {t.get('simulation_s', 0):.4f} s")


def save_series(path, res) -> None:
    """Time series of a run as .npz (no pickle): t, forces, z, desired and error series."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    m = res.metrics
    arrays = {
        "t": res.simulation.t,
        "f": res.inversion.f,
        "z": res.simulation.z,
        "z_planned": res.inversion.z_planned,
        "dofs": np.array(res.system.labels),
        "forces": np.array(res.system.forces),
        "error_labels": np.array(m.labels),
        "errors": m.error_series,
    }
    for k, v in m.histories.items():
        arrays[k] = v
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp.npz", dir=path.parent)
    os.close(fd)
    try:
        np.savez_compressed(tmp, **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def cmd_solve(args) -> int:
    from .solver.pipeline import solve

    design = load_model(args.model)
    if args.integrator:
        design = design.with_changes(simulation=design.simulation.__class__(**{**design.simulation.__dict__, "integrator": args.integrator}))
    res = solve(design)
    doc = solve_report(res)
    print_solve(doc, res)
    if args.json:
        write_json_atomic(args.json, doc)
    if not res.success:
        print(f"workbench solve: error: {res.message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.series:
        save_series(args.series, res)
    return 0


# ------------------------------------------------------------------ dsm/study
def dsm_report(design, dsm) -> dict:
    from .solver.study import table1

    return {
        "parameters": {r["name"]: {k: r[k] for k in ("original", "modified", "lower", "upper", "change", "paper_modified", "active")} for r in table1(design, dsm)},
        "dsm": {
            "cost_initial": dsm.cost_initial,
            "cost_final": dsm.cost_final,
            "converged": dsm.converged,
            "message": dsm.message,
            "harmonics_hz": [float(w / (2 * np.pi)) for w in dsm.problem.w],
            "steps": [{"lambda": st.lam, "cost": st.cost, "true_cost": st.true_cost, "success": st.success, "p": {n: float(v) for n, v in zip(dsm.names, st.p, strict=True)}} for st in dsm.steps],
            "unassigned": {lab: [float(zk[i]) for zk in dsm.z_f] for i, lab in enumerate(dsm.free_labels)},
            "seconds": dsm.seconds,
        },
    }


def _g(x, unit="") -> str:
    return "-" if x is None else f"{x:.4g}{unit}"


def print_table1(doc) -> None:
    print("Table 1: design variables (original, bounds, modified; the paper's modified value)")
    print(f"  {'':6s} {'original':>11s} {'lower':>11s} {'upper':>11s} {'modified':>11s} {'paper':>11s}")
    for name, r in doc["parameters"].items():
        flag = f"  at {r['active']} bound" if r["active"] else ""
        print(f"  {name:6s} {_g(r['original']):>11s} {_g(r['lower']):>11s} {_g(r['upper']):>11s} {_g(r['modified']):>11s} {_g(r['paper_modified']):>11s}{flag}")
    d = doc["dsm"]
    print(f"DSM cost {d['cost_initial']:.6g} at p = 0 -> {d['cost_final']:.6g}; {d['message']}; {d['seconds']:.3f} s")


def cmd_dsm(args) -> int:
    from .solver.dsm import structural_modification

    design = load_model(args.model)

    def progress(k, lam, cost, p):
        print(f"  homotopy step {k:2d}: lambda {lam:.2f}  cost {cost:.6g}")

    dsm = structural_modification(design, callback=progress)
    doc = dsm_report(design, dsm)
    if design.name == "paper-feeder":
        doc["dsm"]["cost_at_paper_values"] = dsm.problem.best_unassigned(np.array([v.paper for v in design.dsm.variables]))[1]
    print_table1(doc)
    if args.json:
        write_json_atomic(args.json, doc)
    return 0


def print_table2(rows) -> None:
    print("Table 2: original against modified (m, deg, N)")
    print(f"  {'':28s} {'original':>10s} {'modified':>10s} {'var %':>7s}   {'paper orig':>10s} {'paper mod':>10s} {'var %':>7s}")
    for r in rows:
        pv = "" if r["paper_variation_pct"] is None else f"{r['paper_variation_pct']:+7.1f}"
        print(f"  {r['label']:28s} {r['original']:10.3g} {r['modified']:10.3g} {r['variation_pct']:+7.1f}   {_g(r['paper_original']):>10s} {_g(r['paper_modified']):>10s} {pv:>7s}")


def cmd_study(args) -> int:
    from .solver.study import run_study

    design = load_model(args.model)
    st = run_study(design)
    doc = dsm_report(design, st.dsm)
    doc["original"] = solve_report(st.original)
    doc["modified"] = solve_report(st.modified)
    doc["table2"] = st.table2
    doc["seconds"] = st.seconds
    print_table1(doc)
    for which, res in (("original", st.original), ("modified", st.modified)):
        print(f"{which}: {res.message}")
    if st.success:
        print_table2(st.table2)
    print(f"study: {st.seconds:.2f} s")
    if args.json:
        write_json_atomic(args.json, doc)
    if not st.success:
        bad = st.original if not st.original.success else st.modified
        print(f"workbench study: error: {bad.message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0


# ----------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="workbench", description="Feeder workbench: inverse dynamics and DSM of linear vibratory feeders")
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("model", help="print the coordinates, natural frequencies and dominant harmonics of a model")
    m.add_argument("model", help="model file (TOML)")
    m.add_argument("--json", metavar="FILE", help="write the report as JSON (SPEC §7)")
    m.set_defaults(func=cmd_model)
    sv = sub.add_parser("solve", help="causal inverse dynamics with output redefinition, verified by simulation")
    sv.add_argument("model", help="model file (TOML)")
    sv.add_argument("--json", metavar="FILE", help="write the results as JSON (SPEC §7)")
    sv.add_argument("--series", metavar="FILE.npz", help="write the time series (t, forces, motion, errors)")
    sv.add_argument("--integrator", choices=("rk4", "exact"), help="override simulation.integrator")
    sv.set_defaults(func=cmd_solve)
    dm = sub.add_parser("dsm", help="dynamic structural modification by homotopy (Table 1)")
    dm.add_argument("model", help="model file (TOML)")
    dm.add_argument("--json", metavar="FILE", help="write the results as JSON (SPEC §7)")
    dm.set_defaults(func=cmd_dsm)
    sd = sub.add_parser("study", help="DSM, then original against modified through the inverse dynamics (Tables 1 and 2)")
    sd.add_argument("model", help="model file (TOML)")
    sd.add_argument("--json", metavar="FILE", help="write the results as JSON (SPEC §7)")
    sd.set_defaults(func=cmd_study)
    return p




def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return EXIT_BAD_INPUT if exc.code else 0
    try:
        return args.func(args)
    except (ModelFileError, DesignError, CliError) as exc:
        print(f"workbench {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        print(f"workbench {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
