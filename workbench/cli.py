"""Command line: ``workbench model | solve ...`` (SPEC §7).

Every command exits 0 on success and 2 with a one-line reason on bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .atomic import atomic_path, write_json_atomic
from .modelfile import ModelFileError, load_model
from .reports import dsm_report, model_report, solve_report
from .sessions import SessionError
from .solver.design import DesignError

EXIT_BAD_INPUT = 2


class CliError(Exception):
    """Bad input detected by a command: printed as one line, exit code 2."""


# ------------------------------------------------------------------- sessions
def record_run(args, kind, make_record, settings=None) -> None:
    """Append a run to the session ``args.session`` (created from the model file if new);
    ``make_record()`` gives (status, message, timings, summary, arrays)."""
    if not getattr(args, "session", None):
        return
    from .sessions import Session, load_session, session_path

    path = session_path(args.sessions_root, args.session)
    if (path / "manifest.json").exists():
        sess = load_session(path)
    else:
        sess = Session(name=args.session, model_text=Path(args.model).read_text(encoding="utf-8"), model_source=str(args.model))
    if Path(args.model).read_text(encoding="utf-8") != sess.model_text:
        raise CliError(f"session {args.session!r} holds another model than {args.model}; choose another session name")
    status, message, timings, summary, arrays = make_record()
    run = sess.add_run(kind, settings or {}, status, message, timings, summary, arrays)
    sess.save(args.sessions_root)
    print(f"saved as {run.id} in session {sess.name} (revision {sess.revision})")


def cmd_sessions(args) -> int:
    from .sessions import delete_session, export_session, list_sessions, load_session, session_path

    root = args.sessions_root
    if args.action == "list":
        rows = list_sessions(root)
        if not rows:
            print(f"no sessions in {root}")
        for r in rows:
            print(f"  {r['name']:24s} revision {r['revision']:3d}  {r['runs']} run(s)  {r['modified']}" if r["ok"] else f"  {r['name']:24s} UNREADABLE: {r['error']}")
        return 0
    if not args.name:
        raise CliError(f"sessions {args.action}: a session name is required")
    if args.action == "show":
        s = load_session(session_path(root, args.name))
        print(f"session {s.name}: revision {s.revision}, written by workbench {s.workbench_version}, model from {s.model_source or '(inline)'}")
        for r in s.runs:
            print(f"  {r.id}  {r.kind:5s}  {r.status:6s}  {r.created}  {r.message[:100]}")
        return 0
    if args.action == "export":
        if not args.dest:
            raise CliError("sessions export: a destination (.zip) is required")
        print(f"exported to {export_session(root, args.name, args.dest)}")
        return 0
    delete_session(root, args.name)
    print(f"deleted session {args.name}")
    return 0


def cmd_replay(args) -> int:
    from .sessions import load_session, replay

    s = load_session(args.path)
    print(f"session {s.name}: revision {s.revision}, {len(s.runs)} run(s)")
    failed = 0
    for entry in replay(s, recompute=args.recompute):
        r = entry["run"]
        print(f"{r.id} {r.kind} [{r.status}] {r.message}")
        doc = r.summary
        if r.kind == "solve" and "errors" in doc:
            print("  imposed RMS: " + ", ".join(f"{o} {doc['errors'][o]['rms']:.4g}" for o in doc["outputs"]))
        if r.kind in ("dsm", "study"):
            print(f"  DSM cost {doc['dsm']['cost_initial']:.6g} -> {doc['dsm']['cost_final']:.6g}")
        if r.kind == "study" and doc.get("table2"):
            print_table2(doc["table2"])
        if entry["differences"] is not None:
            if entry["differences"]:
                failed += 1
                print(f"  recomputed: {len(entry['differences'])} difference(s) beyond tolerance:")
                for d in entry["differences"][:50]:
                    print(f"    {d}")
            else:
                print("  recomputed: identical within tolerance")
    return 1 if failed else 0


# ---------------------------------------------------------------------- model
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
    print(f"max e_eta {s['max_e_eta']:.4g} m, max e_yni {s['max_e_yni']:.4g} m, max e_phi {s['max_e_phi']:.4g} deg, max e_yt {s['max_e_yt']:.4g} m")
    if res.floor is not None and res.floor.zeros.size:
        fl = res.floor
        zs = ", ".join(f"{_fmt_pole(z)} (alignment {a:.3g})" for z, a in zip(fl.zeros, fl.alignment))
        print(f"non-minimum-phase floor: e_eta RMS over the run >= {fl.rms:.4g} m for any causal forces from rest "
              f"(right-half-plane zeros {zs}); this run {s['rms_e_eta']:.4g} m")
    if res.steady:
        print(f"steady state ({res.method}): non-uniformity RMS {res.steady['nonuniformity_rms']:.4g} m over the coordinates of interest")
    for row in res.steady.get("tradeoff", []):
        print(f"  trade-off mu {row['mu']:8.2g}: non-uniformity {row['nonuniformity_rms']:.4g} m, force RMS "
              + " ".join(f"{v:.3g}" for v in row["force_rms"]) + " N")
    print("last period, RMS error: simulated vs frequency-domain prediction")
    for lab, v in res.last_period.items():
        print(f"  {lab:6s}      {v['simulated_rms']:10.4g}   {v['predicted_rms']:10.4g}")
    t = res.timings
    print(f"timings: redefinition {t.get('redefinition_s', 0):.3f} s, inversion {t.get('inversion_s', 0):.4f} s, simulation {t.get('simulation_s', 0):.4f} s")


def save_series(path, res) -> None:
    """Time series of a run as .npz (no pickle): t, forces, z, desired and error series."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    from .runs import series_arrays

    arrays = series_arrays(res, dtype=np.float64)  # the schema the sessions and the dashboard read
    arrays.update({"z_planned": res.inversion.z_planned, "dofs": np.array(res.system.labels), "forces": np.array(res.system.forces)})
    with atomic_path(path, suffix=".tmp.npz") as tmp:
        np.savez_compressed(tmp, **arrays)


def cmd_solve(args) -> int:
    from .solver.pipeline import solve

    design = load_model(args.model)
    if args.integrator:
        design = design.with_changes(simulation=design.simulation.__class__(**{**design.simulation.__dict__, "integrator": args.integrator}))
    res = solve(design, method=args.method)
    doc = solve_report(res)
    print_solve(doc, res)
    if args.json:
        write_json_atomic(args.json, doc)
    if not res.success:
        print(f"workbench solve: error: {res.message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.series:
        save_series(args.series, res)
    from .runs import summarize_solve

    settings = {k: v for k, v in (("integrator", args.integrator), ("method", args.method)) if v and not (k == "method" and v == "causal")}
    record_run(args, "solve", lambda: summarize_solve(res), settings)
    return 0


# ------------------------------------------------------------------ dsm/study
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

    design = _with_floor_ratio(load_model(args.model), args)

    def progress(k, lam, cost, p):
        print(f"  homotopy step {k:2d}: lambda {lam:.2f}  cost {cost:.6g}")

    dsm = structural_modification(design, callback=progress)
    doc = dsm_report(design, dsm)
    if design.name == "paper-feeder":
        doc["dsm"]["cost_at_paper_values"] = dsm.problem.best_unassigned(np.array([v.paper for v in design.dsm.variables]))[1]
    print_table1(doc)
    c = dsm.comparison
    if "uniformity_residual" in c:
        print("objective comparison (uniformity residual [m^2], Eq. 21 cost):")
        for k in ("p=0", "eq21", "uniformity"):
            print(f"  at the {k:10s} optimum: {c['uniformity_residual'][k]:.6g}   {c['eq21_cost'][k]:.6g}")
    if "floor" in c:
        f = c["floor"]
        print(f"non-minimum-phase floor: original {f['original']:.4g} m, modified {f['modified']:.4g} m (x{f['ratio']:.3g}; "
              f"bound x{f['bound_ratio']:g}; unconstrained optimum x{f.get('unconstrained_ratio', f['ratio']):.3g})")
    if args.json:
        write_json_atomic(args.json, doc)
    from .runs import summarize_dsm

    record_run(args, "dsm", lambda: summarize_dsm(design, dsm), _floor_setting(args))
    return 0


def _with_floor_ratio(design, args):
    """The design with ``--max-floor-ratio`` applied (validated like the model file's key)."""
    return design if args.max_floor_ratio is None else design.with_floor_ratio(args.max_floor_ratio)


def _floor_setting(args) -> dict:
    return {} if args.max_floor_ratio is None else {"max_floor_ratio": args.max_floor_ratio}


def print_table2(rows) -> None:
    print("Table 2: original against modified (m, deg, N)")
    print(f"  {'':28s} {'original':>10s} {'modified':>10s} {'var %':>7s}   {'paper orig':>10s} {'paper mod':>10s} {'var %':>7s}")
    for r in rows:
        pv = "" if r["paper_variation_pct"] is None else f"{r['paper_variation_pct']:+7.1f}"
        print(f"  {r['label']:28s} {r['original']:10.3g} {r['modified']:10.3g} {r['variation_pct']:+7.1f}   {_g(r['paper_original']):>10s} {_g(r['paper_modified']):>10s} {pv:>7s}")


def cmd_study(args) -> int:
    from .solver.study import run_study

    design = _with_floor_ratio(load_model(args.model), args)
    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    st = run_study(design, methods=methods)
    from .runs import summarize_study

    doc = summarize_study(design, st)[3]
    doc["seconds"] = st.seconds
    print_table1(doc)
    for which, res in (("original", st.original), ("modified", st.modified)):
        print(f"{which}: {res.message}")
    if st.success:
        print_table2(st.table2)
    for m, rows in (st.tables or {}).items():
        o, mo = st.others[m]
        print(f"Table 2 with the {m} forces ({o.message}):")
        print_table2(rows)
    for m, (o, mo) in (st.others or {}).items():
        if not (o.success and mo.success):
            print(f"{m}: original: {o.message} | modified: {mo.message}")
    print("distance to the limit (steady-state non-uniformity over the coordinates of interest, m):")
    for r in st.distance:
        print(f"  {r['method']:9s} {r['design']:9s} {r['nonuniformity_rms']:10.4g}   limit {r['limit']:10.4g}   x{r['ratio_to_limit']:.2f}")
    print(f"study: {st.seconds:.2f} s")
    if args.json:
        write_json_atomic(args.json, doc)
    from .runs import summarize_study

    record_run(args, "study", lambda: summarize_study(design, st),
               ({"methods": list(methods)} if methods != ("causal",) else {}) | _floor_setting(args))
    if not st.success:
        bad = st.original if not st.original.success else st.modified
        print(f"workbench study: error: {bad.message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0


def cmd_tradeoff(args) -> int:
    from .solver.study import floor_tradeoff

    design = load_model(args.model)
    ratios = []
    for item in args.ratios.split(","):
        item = item.strip().lower()
        try:
            ratios.append(None if item in ("none", "") else float(item))
        except ValueError:
            raise CliError(f"--ratios: {item!r} is not a number or 'none'") from None
    rows = floor_tradeoff(design, ratios)  # refuses a bad bound before the first study
    print("floor bound | floor | whole run: e_yt e_yni e_phi [%] | last period: e_yt e_yni e_phi [%] | imposed error RMS (modified) [m]")
    for row in rows:
        bound = "none" if row["max_floor_ratio"] is None else f"x{row['max_floor_ratio']:g}"
        if not row["success"]:
            print(f"  {bound:>6s}   failed: {row['message']}")
            continue
        v = row["variation_pct"]
        print(f"  {bound:>6s}   x{row['floor_ratio']:5.2f}   " + " ".join(f"{v[k]:+6.1f}" for k in ("max_e_yt", "max_e_yni", "max_e_phi"))
              + "     " + " ".join(f"{v[k]:+6.1f}" for k in ("last_max_e_yt", "last_max_e_yni", "last_max_e_phi"))
              + "     " + " ".join(f"{o} {e:.3g}" for o, e in row["imposed_rms"].items()))
    if args.json:
        write_json_atomic(args.json, {"name": design.name, "tradeoff": rows})
    return 0 if all(r["success"] for r in rows) else EXIT_BAD_INPUT


# --------------------------------------------------------------------- record
def cmd_record(args) -> int:
    from .app.recording import record_session

    paths = record_session(args.path, args.run)
    if not paths:
        raise CliError(f"{args.path}: no solve or study run with time series to record")
    for p in paths:
        print(f"wrote {p}")
    return 0


# ----------------------------------------------------------------------- view
def scene_entries(sess):
    """(name, design, t, z) of a session's latest solve or study run with time series."""
    from .app.scene import run_entries

    design = sess.design()
    for run in reversed(sess.runs):
        entries = run_entries(run.kind, run.arrays, design, name=run.id)
        if entries:
            return entries
    return []


def cmd_view(args) -> int:
    import time

    from .app.scene import TrayScene
    from .sessions import load_session

    entries = scene_entries(load_session(args.path))
    if not entries:
        raise CliError(f"{args.path}: no solve or study run with time series to show")
    scene = TrayScene(host=args.address, port=args.port)
    scene.show(entries)
    print(f"3D view at {scene.url} (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(1)
    except KeyboardInterrupt:
        scene.stop()
    return 0


# ---------------------------------------------------------------------- serve
def cmd_serve(args) -> int:
    from .app.dashboard import serve

    from .app.dashboard import USER_SESSIONS

    load_model(args.model)  # a bad model file is refused before the server starts
    serve(args.model, sessions_root=args.sessions_root or USER_SESSIONS, port=args.port, address=args.address, show=args.show)
    return 0


# -------------------------------------------------------------- export-forces
def cmd_export_forces(args) -> int:
    """A run's forces as a drive signal (CSV): from a session's run, or a fresh solve of a model."""
    from .drive import forces_csv, resample_forces

    src = Path(args.source)
    if src.is_file():  # a model file: the causal solve, its forces
        from .runs import series_arrays
        from .solver.pipeline import solve

        design = load_model(src)
        res = solve(design, method=args.method)
        if not res.success:
            raise CliError(f"{src}: the solve failed: {res.message}")
        arrays, pre = series_arrays(res, dtype=np.float64), ""
    else:
        from .sessions import load_session

        sess = load_session(src)
        design = sess.design()
        runs = [r for r in sess.runs if r.kind in ("solve", "study") and (args.run is None or r.id == args.run)]
        if not runs:
            raise CliError(f"{src}: no solve or study run with forces" + (f" with id {args.run}" if args.run else ""))
        run = runs[-1]
        arrays = run.arrays
        pre = "" if run.kind == "solve" else f"{args.design}_"
        if pre + "f" not in arrays:
            raise CliError(f"{src}: run {run.id} holds no forces for {args.design!r}")
    try:
        t, f = resample_forces(arrays[pre + "t"], arrays[pre + "f"], args.rate, args.span, 1.0 / design.reference.frequency_hz)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    text = forces_csv(t, f, [f"f{i + 1}" for i in range(f.shape[1])])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out, suffix=".tmp.csv") as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    print(f"wrote {len(t)} samples of {f.shape[1]} forces ({args.span}, {args.rate:g} Hz) to {out}")
    return 0


def add_export_forces_parser(sub) -> None:
    ex = sub.add_parser("export-forces", help="a run's forces as a drive signal (CSV: one steady period or the whole run, at a chosen rate)")
    ex.add_argument("source", help="a session folder (its latest solve or study run) or a model file (solved with --method)")
    ex.add_argument("--out", required=True, metavar="FILE.csv", help="the CSV to write: t [s], f1 [N], ...")
    ex.add_argument("--rate", type=float, default=14000.0, metavar="HZ", help="samples per second (default 14000)")
    ex.add_argument("--span", choices=("period", "run"), default="period", help="the last full period (default) or the whole run")
    ex.add_argument("--design", choices=("original", "modified"), default="modified", help="a study's design (default modified)")
    ex.add_argument("--run", metavar="ID", help="a session's run id (default: its latest solve or study)")
    ex.add_argument("--method", choices=("causal", "periodic", "uniform", "optimal"), default="causal", help="for a model file")
    ex.set_defaults(func=cmd_export_forces)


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
    sv.add_argument("--method", choices=("causal", "periodic", "uniform", "optimal"), default="causal",
                    help="causal (the paper's), periodic (exact periodic inverse), uniform (best-uniformity forces) "
                         "or optimal (least-squares forces from rest)")
    sv.set_defaults(func=cmd_solve)
    dm = sub.add_parser("dsm", help="dynamic structural modification by homotopy (Table 1)")
    dm.add_argument("model", help="model file (TOML)")
    dm.add_argument("--json", metavar="FILE", help="write the results as JSON (SPEC §7)")
    dm.set_defaults(func=cmd_dsm)
    sd = sub.add_parser("study", help="DSM, then original against modified through the inverse dynamics (Tables 1 and 2)")
    sd.add_argument("model", help="model file (TOML)")
    sd.add_argument("--json", metavar="FILE", help="write the results as JSON (SPEC §7)")
    sd.add_argument("--methods", default="causal", help="comma-separated: causal, periodic, uniform, optimal (default causal)")
    sd.set_defaults(func=cmd_study)
    tr = sub.add_parser("tradeoff", help="the study for several bounds on the modified design's NMP floor: uniformity against imposed error")
    tr.add_argument("model", help="model file (TOML)")
    tr.add_argument("--ratios", default="none,4,3,2,1.5", help="comma-separated bounds (x the original's floor), 'none' for unbounded")
    tr.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    tr.set_defaults(func=cmd_tradeoff)
    for sp in (dm, sd):
        sp.add_argument("--max-floor-ratio", type=float, metavar="R",
                        help="keep the modified design's NMP floor within R x the original's (dsm.max_floor_ratio)")
    for sp in (sv, dm, sd):
        sp.add_argument("--session", metavar="NAME", help="record this run in session NAME (created if new)")
        sp.add_argument("--sessions-root", metavar="DIR", default="sessions", help="sessions folder (default: sessions)")
    se = sub.add_parser("serve", help="start the design dashboard (Panel) on http://127.0.0.1:5006")
    se.add_argument("--model", default="models/paper-feeder.toml", help="model file loaded at start (default: the paper's feeder)")
    se.add_argument("--port", type=int, default=5006)
    se.add_argument("--address", default="127.0.0.1", help="interface to bind (default 127.0.0.1)")
    se.add_argument("--sessions-root", metavar="DIR", default=None,
                    help="where the dashboard saves sessions (default: user-sessions, ignored by git); sessions/ is listed too")
    se.add_argument("--show", action="store_true", help="open a browser")
    se.set_defaults(func=cmd_serve)
    ss = sub.add_parser("sessions", help="list, show, export or delete saved sessions")
    ss.add_argument("action", choices=("list", "show", "export", "delete"))
    ss.add_argument("name", nargs="?")
    ss.add_argument("dest", nargs="?", help="export: the .zip to write")
    ss.add_argument("--sessions-root", metavar="DIR", default="sessions")
    ss.set_defaults(func=cmd_sessions)
    vw = sub.add_parser("view", help="the deformed tray of a session's latest run in 3D (viser)")
    vw.add_argument("path", help="the session folder, e.g. sessions/paper-study")
    vw.add_argument("--port", type=int, default=8080)
    vw.add_argument("--address", default="127.0.0.1")
    vw.set_defaults(func=cmd_view)
    rc = sub.add_parser("record", help="write a rerun recording (.rrd) of a session's runs beside it")
    rc.add_argument("path", help="the session folder, e.g. sessions/paper-study")
    rc.add_argument("--run", help="only this run id")
    rc.set_defaults(func=cmd_record)
    rp = sub.add_parser("replay", help="print a saved session's results; --recompute checks them")
    rp.add_argument("path", help="the session folder, e.g. sessions/paper-study")
    rp.add_argument("--recompute", action="store_true", help="recompute every run and report each difference beyond tolerance")
    rp.set_defaults(func=cmd_replay)
    add_export_forces_parser(sub)
    return p




def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return EXIT_BAD_INPUT if exc.code else 0
    try:
        from threadpoolctl import threadpool_limits

        # the solver's matrices are small (N ~ 10-100): BLAS threads only contend
        with threadpool_limits(1):
            return args.func(args)
    except (ModelFileError, DesignError, CliError, SessionError) as exc:
        print(f"workbench {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        print(f"workbench {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
