"""``workbench model`` and ``workbench solve``: the model's report and one solve, printed."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..atomic import atomic_path, write_json_atomic
from ..format import eng, eng_all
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
        "natural frequencies: " + ", ".join(eng(f, "Hz", 4) for f in rep["natural_frequencies_hz"])
    )
    print("dominant harmonics of the reference (amplitude of each output):")
    for h in rep["harmonics"]:
        amps = "  ".join(
            f"{lab} {a}"
            for lab, a in zip(
                rep["outputs"],
                eng_all([h["amplitude"][lab] for lab in rep["outputs"]], "m", 4),
                strict=True,
            )
        )
        print(f"  {eng(h['hz'], 'Hz', 4):>10s} (k={h['order']}):  {amps}")
    if args.json:
        write_json_atomic(args.json, rep)
    return 0


# ---------------------------------------------------------------------- solve
def _fmt_pole(p) -> str:
    """A pole or zero [1/s] as ``re +/- im j`` in engineering notation."""
    return f"{eng(p.real, sig=4):>9s} {'+' if p.imag >= 0 else '-'} {eng(abs(p.imag), sig=4)}j"


def _unit_of(label: str) -> str:
    return "deg" if label.startswith("phi") else "m"


def _columns(rows: dict, keys) -> dict:
    """{label: [text per key]}: each coordinate's figures with its unit, the round-off below
    ``format.NOISE`` of the largest figure of its unit (m or deg) shown as 0."""
    out = {lab: [""] * len(keys) for lab in rows}
    for u in ("m", "deg"):
        labs = [lab for lab in rows if _unit_of(lab) == u]
        flat = eng_all([rows[lab][k] for lab in labs for k in keys], u)
        for i, lab in enumerate(labs):
            out[lab] = flat[i * len(keys) : (i + 1) * len(keys)]
    return out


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
                f"part {eng(rd.internal.max_real, '1/s', 4)}"
            )
            for p in rd.stabilized_poles:
                print(f"  {_fmt_pole(p)}")
        print(f"redefinition: {rd.message}")
    elif res.method != "causal":
        print(f"method: {res.message}")
    if not res.success:
        return
    m = res.metrics
    print(f"forces:       {'RMS':>10s}   {'MAX':>10s}")
    for k, v in m.forces.items():
        print(f"  {k:6s}      {eng(v['rms'], 'N'):>10s}   {eng(v['max'], 'N'):>10s}")
    print(f"  average RMS {eng(m.average_force_rms, 'N')}")
    print(f"tracking errors: {'RMS':>7s}   {'MAX':>10s}")
    cells = _columns(m.errors, ("rms", "max"))
    for lab, (rms, mx) in cells.items():
        tag = "imposed" if lab in res.design.outputs else ""
        print(f"  {lab:6s}      {rms:>10s}   {mx:>10s}   {tag}".rstrip())
    s = m.summary
    print(
        f"max e_eta {eng(s['max_e_eta'], 'm')}, max e_yni {eng(s['max_e_yni'], 'm')}, max e_phi "
        f"{eng(s['max_e_phi'], 'deg')}, max e_yt {eng(s['max_e_yt'], 'm')}"
    )
    if res.floor is not None and res.floor.zeros.size:
        fl = res.floor
        zs = ", ".join(
            f"{_fmt_pole(z).strip()} (alignment {a:.3g})"
            for z, a in zip(fl.zeros, fl.alignment, strict=False)
        )
        print(
            f"non-minimum-phase floor: e_eta RMS over the run >= {eng(fl.rms, 'm')} for any causal "
            "forces from rest "
            f"(right-half-plane zeros {zs}); this run {eng(s['rms_e_eta'], 'm')}"
        )
    if res.steady:
        st = res.steady
        print(
            f"steady state ({res.method}): non-uniformity RMS {eng(st['nonuniformity_rms'], 'm')} "
            "over the coordinates of interest"
        )
        if "static_offset" in st:
            print(f"  steady error:  {'RMS':>8s}   {'static offset':>13s}   {'vibration RMS':>13s}")
            rows = {
                lab: {"rms": v, "offset": st["static_offset"][lab], "vib": st["vibration_rms"][lab]}
                for lab, v in st["errors_rms"].items()
            }
            for lab, (rms, off, vib) in _columns(rows, ("rms", "offset", "vib")).items():
                print(f"  {lab:6s}      {rms:>10s}   {off:>13s}   {vib:>13s}")
    for row in res.steady.get("tradeoff", []):
        print(
            f"  trade-off mu {row['mu']:8.2g}: non-uniformity "
            f"{eng(row['nonuniformity_rms'], 'm')}, force RMS "
            + " ".join(eng(v, "N") for v in row["force_rms"])
        )
    print("last period, RMS error: simulated vs frequency-domain prediction")
    rows = {
        lab: {"sim": v["simulated_rms"], "pred": v["predicted_rms"]}
        for lab, v in res.last_period.items()
    }
    for lab, (sim, pred) in _columns(rows, ("sim", "pred")).items():
        print(f"  {lab:6s}      {sim:>10s}   {pred:>10s}")
    if "conveying" in doc:
        print_conveying(doc["conveying"])
    if "actuators" in doc:
        print_actuators(doc["actuators"])
    t = res.timings
    print(
        f"timings: redefinition {eng(t.get('redefinition_s', 0), 's')}, inversion "
        f"{eng(t.get('inversion_s', 0), 's')}, simulation {eng(t.get('simulation_s', 0), 's')}"
    )


def _pct(share) -> str:
    """A share as a percentage with one decimal, the conveying tables' one convention."""
    return "-" if share is None else f"{100 * share:.1f} %"


def print_conveying(c, title: str = "conveying") -> None:
    """The parts on the tray (``solver.analysis.conveying``): speed, phase shares, hops and the
    throw number per node."""
    print(
        f"{title} (a part at each node; mu_s {c['mu_s']:g}, mu_k {c['mu_k']:g}, inclination "
        f"{c['inclination_deg']:g} deg, "
        f"towards {c['direction']}; over the last {c['steady_periods']} periods):"
    )
    throw = any("throw_number" in n for n in c["nodes"].values())
    print(
        f"  {'node':8s} {'speed':>11s} {'stuck':>7s} {'fwd':>7s} {'back':>7s} {'flight':>7s} "
        f"{'max hop':>9s}" + (f" {'throw no.':>9s}" if throw else "")
    )
    for name, n in c["nodes"].items():
        sh = n["shares"]
        print(
            f"  {name:8s} {eng(n['speed'], 'm/s'):>11s} {_pct(sh['stuck']):>7s} "
            f"{_pct(sh['forward']):>7s} {_pct(sh['backward']):>7s} {_pct(sh['flight']):>7s} "
            f"{eng(n['max_flight_height'], 'm'):>9s}"
            + (f" {n['throw_number']:9.2f}" if throw and "throw_number" in n else "")
        )
    rel = "-" if c["relative_spread"] is None else f"{_pct(c['relative_spread'])} of the mean"
    print(
        f"  mean {eng(c['mean_speed'], 'm/s')}, spread along the tray {eng(c['spread'], 'm/s')} "
        f"({rel})"
    )
    if throw:
        print(
            "  throw number Gamma: the tray's peak normal acceleration over g cos(inclination + "
            "slope); above 1 the part lifts off"
        )


def _share(x) -> str:
    return "not rated" if x is None else f"{100 * x:.1f} %"


def print_actuators(rows) -> None:
    """Each actuator's stroke, peak force and mean power against its ratings (the model
    file's ``max_stroke`` and ``max_force``, else its force bound, said below)."""
    print(
        "actuators (stroke and peak force over the run, against the ratings; mean power over "
        "the last period):"
    )
    print(
        f"  {'':6s} {'stroke':>9s} {'rating':>9s} {'share':>9s}   {'peak force':>10s} "
        f"{'rating':>9s} {'share':>9s}   {'mean power':>10s}"
    )
    for name, a in rows.items():
        over = [
            w
            for w, share in (("stroke", a["stroke_share"]), ("force", a["force_share"]))
            if share is not None and share > 1.0
        ]
        print(
            f"  {name:6s} {eng(a['stroke'], 'm'):>9s} {eng(a['max_stroke'], 'm'):>9s} "
            f"{_share(a['stroke_share']):>9s}   {eng(a['peak_force'], 'N'):>10s} "
            f"{eng(a['max_force'], 'N'):>9s} {_share(a['force_share']):>9s}   "
            f"{eng(a['mean_power'], 'W'):>10s}"
            + (f"   OVER the {' and '.join(over)} rating{'s' * (len(over) > 1)}" if over else "")
        )
    if any(a.get("force_rated_by") == "force bound" for a in rows.values()):
        print("  (a force rating not given per actuator is the model's force bound)")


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
