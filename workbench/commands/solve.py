"""``workbench model`` and ``workbench solve``: the model's report and one solve, printed."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..atomic import atomic_path, write_json_atomic
from ..modelfile import load_model
from ..reports import model_report, solve_report
from .common import EXIT_BAD_INPUT, record_run


def cmd_model(args) -> int:
    design = load_model(args.model)
    rep = model_report(design)
    print(f"model {rep['name']}: {len(rep['dofs'])} coordinates, {len(rep['forces'])} actuators")
    print("coordinates: " + " ".join(rep["dofs"]))
    print("outputs:     " + " ".join(rep["outputs"]))
    print(
        "natural frequencies [Hz]: " + ", ".join(f"{f:.4g}" for f in rep["natural_frequencies_hz"])
    )
    print("dominant harmonics of the reference (amplitude [mm] of each output):")
    for h in rep["harmonics"]:
        amps = "  ".join(f"{lab} {h['amplitude'][lab] * 1e3:.4f}" for lab in rep["outputs"])
        print(f"  {h['hz']:8.2f} Hz (k={h['order']}):  {amps}")
    if args.json:
        write_json_atomic(args.json, rep)
    return 0


# ---------------------------------------------------------------------- solve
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
            print(
                f"stabilized internal dynamics (Eq. 9): {len(rd.stabilized_poles)} poles, max real "
                f"part {rd.internal.max_real:.4g} 1/s"
            )
            for p in rd.stabilized_poles:
                print(f"  {_fmt_pole(p)}")
        print(f"redefinition: {rd.message}")
    elif res.method != "causal":
        print(f"method: {res.message}")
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
    print(
        f"max e_eta {s['max_e_eta']:.4g} m, max e_yni {s['max_e_yni']:.4g} m, max e_phi "
        f"{s['max_e_phi']:.4g} deg, max e_yt {s['max_e_yt']:.4g} m"
    )
    if res.floor is not None and res.floor.zeros.size:
        fl = res.floor
        zs = ", ".join(
            f"{_fmt_pole(z)} (alignment {a:.3g})"
            for z, a in zip(fl.zeros, fl.alignment, strict=False)
        )
        print(
            f"non-minimum-phase floor: e_eta RMS over the run >= {fl.rms:.4g} m for any causal "
            "forces from rest "
            f"(right-half-plane zeros {zs}); this run {s['rms_e_eta']:.4g} m"
        )
    if res.steady:
        st = res.steady
        print(
            f"steady state ({res.method}): non-uniformity RMS {st['nonuniformity_rms']:.4g} m over "
            "the coordinates of interest"
        )
        if "static_offset" in st:
            print(
                "  steady error:      RMS          static offset   vibration RMS   (m; deg for "
                "rotations)"
            )
            for lab, v in st["errors_rms"].items():
                print(
                    f"  {lab:6s}      {v:10.4g}   {st['static_offset'][lab]:13.4g}   "
                    f"{st['vibration_rms'][lab]:13.4g}"
                )
    for row in res.steady.get("tradeoff", []):
        print(
            f"  trade-off mu {row['mu']:8.2g}: non-uniformity {row['nonuniformity_rms']:.4g} m, "
            "force RMS " + " ".join(f"{v:.3g}" for v in row["force_rms"]) + " N"
        )
    print("last period, RMS error: simulated vs frequency-domain prediction")
    for lab, v in res.last_period.items():
        print(f"  {lab:6s}      {v['simulated_rms']:10.4g}   {v['predicted_rms']:10.4g}")
    if "conveying" in doc:
        print_conveying(doc["conveying"])
    t = res.timings
    print(
        f"timings: redefinition {t.get('redefinition_s', 0):.3f} s, inversion "
        f"{t.get('inversion_s', 0):.4f} s, simulation {t.get('simulation_s', 0):.4f} s"
    )


def print_conveying(c, title: str = "conveying") -> None:
    """The parts on the tray (``solver.analysis.conveying``): speed, phase shares, hops per node."""
    print(
        f"{title} (a part at each node; mu_s {c['mu_s']:g}, mu_k {c['mu_k']:g}, inclination "
        f"{c['inclination_deg']:g} deg, "
        f"towards {c['direction']}; over the last {c['steady_periods']} periods):"
    )
    print(
        f"  {'node':8s} {'speed [m/s]':>12s} {'stuck':>6s} {'fwd':>6s} {'back':>6s} {'flight':>6s} "
        f"{'max hop [mm]':>13s}"
    )
    for name, n in c["nodes"].items():
        sh = n["shares"]
        print(
            f"  {name:8s} {n['speed']:12.4g} {sh['stuck']:6.1%} {sh['forward']:6.1%} "
            f"{sh['backward']:6.1%} {sh['flight']:6.1%} "
            f"{n['max_flight_height'] * 1e3:13.3g}"
        )
    rel = "-" if c["relative_spread"] is None else f"{100 * c['relative_spread']:.1f} % of the mean"
    print(f"  mean {c['mean_speed']:.4g} m/s, spread along the tray {c['spread']:.4g} m/s ({rel})")


def save_series(path, res) -> None:
    """Time series of a run as .npz (no pickle): t, forces, z, desired and error series."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    from ..runs import series_arrays

    arrays = series_arrays(res, dtype=np.float64)  # the schema the sessions and the dashboard read
    arrays.update(
        {
            "z_planned": res.inversion.z_planned,
            "dofs": np.array(res.system.labels),
            "forces": np.array(res.system.forces),
        }
    )
    with atomic_path(path, suffix=".tmp.npz", what="--series") as tmp:
        np.savez_compressed(tmp, **arrays)


def _solve_progress(args):
    """The redefinition's progress events as lines on stderr, with ``--progress`` or when
    stderr is a terminal (so a pipeline's stderr keeps its one-line errors)."""
    if not (getattr(args, "progress", False) or sys.stderr.isatty()):
        return None

    def show(event):
        print(f"workbench {args.command}: {event['text']}", file=sys.stderr, flush=True)

    return show


def cmd_solve(args) -> int:
    from ..runs import attach_conveying, compute_solve, prepare

    settings = {
        k: v
        for k, v in (("integrator", args.integrator), ("method", args.method))
        if v and not (k == "method" and v == "causal")
    }
    design = prepare(load_model(args.model), settings)
    res = compute_solve(design, settings, progress=_solve_progress(args))
    res = attach_conveying(res)  # once, here; the session record below reuses it
    doc = solve_report(res)
    print_solve(doc, res)
    if args.json:
        write_json_atomic(args.json, doc)
    if not res.success:
        print(f"workbench solve: error: {res.message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.series:
        save_series(args.series, res)
    record_run(args, "solve", design, res, settings)
    return 0
