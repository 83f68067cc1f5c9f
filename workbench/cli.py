"""Command line: ``workbench model | solve ...`` (SPEC §7).

Every command exits 0 on success and 2 with a one-line reason on bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

import numpy as np

from .atomic import OutputPathError, atomic_path, check_output_path, write_json_atomic
from .modelfile import ModelFileError, load_model
from .parsing import CliError, _parse_tolerances, _parse_vary
from .reports import dsm_report, model_report, solve_report
from .runs import METHODS, RUN_KINDS
from .sessions import SessionError
from .solver.model.schema import DesignError

EXIT_BAD_INPUT = 2


# ------------------------------------------------------------------- sessions
def record_run(args, kind, design, result, settings=None) -> None:
    """Append the run ``kind`` (``result`` computed on the prepared ``design`` with
    ``settings``, ``runs.make_record``) to the session ``args.session`` (created from the
    model file if new)."""
    if getattr(args, "session", None) is None:
        return
    from .runs import make_record
    from .sessions import append_run

    text = Path(args.model).read_text(encoding="utf-8")
    record = make_record(kind, design, result, settings)
    # under the session's OS lock: re-read, append, save (concurrent runs into one session all land)
    run, sess = append_run(args.sessions_root, args.session, text, str(args.model), record)
    print(f"saved as {run.id} in session {sess.name} (revision {sess.revision})")


def check_session_arg(args) -> None:
    """``--session NAME`` is checked before any work: an empty or malformed name is refused."""
    if getattr(args, "session", None) is not None:
        from .sessions import check_name, session_path

        check_name(args.session)
        session_path(args.sessions_root, args.session)


def cmd_sessions(args) -> int:
    from .sessions import (
        SHIPPED_SESSIONS,
        USER_SESSIONS,
        delete_run,
        delete_session,
        export_session,
        list_sessions,
        load_session,
        session_path,
    )

    root = args.sessions_root or USER_SESSIONS  # the dashboard's default (serve --sessions-root)
    if args.action == "list":
        folders = [(root, "")]
        if args.sessions_root is None and Path(SHIPPED_SESSIONS).resolve() != Path(root).resolve():
            folders.append((SHIPPED_SESSIONS, " (shipped; --sessions-root sessions)"))
        for folder, note in folders:
            rows = list_sessions(folder)
            if not rows:
                print(f"no sessions in {folder}")
            elif note:
                print(f"in {folder}{note}:")
            for r in rows:
                print(
                    f"  {r['name']:24s} revision {r['revision']:3d}  {r['runs']} run(s)  "
                    f"{r['modified']}"
                    if r["ok"]
                    else f"  {r['name']:24s} UNREADABLE: {r['error']}"
                )
        return 0
    if not args.name:
        raise CliError(f"sessions {args.action}: a session name is required")
    if args.action == "show":
        s = load_session(session_path(root, args.name))
        print(
            f"session {s.name}: revision {s.revision}, written by workbench {s.workbench_version}, "
            f"model from {s.model_source or '(inline)'}"
        )
        for r in s.runs:
            print(f"  {r.id}  {r.kind:5s}  {r.status:6s}  {r.created}  {r.message[:100]}")
        return 0
    if args.action == "export":
        if not args.dest:
            raise CliError("sessions export: a destination (.zip) is required")
        if not str(args.dest).endswith(".zip"):
            raise CliError(
                f"sessions export: the destination must be a .zip file name, got {args.dest}"
            )
        print(f"exported to {export_session(root, args.name, args.dest)}")
        return 0
    if args.action == "delete-run":
        if not args.dest:
            raise CliError("sessions delete-run: a run id (run-NNNN) is required")
        sess = delete_run(root, args.name, args.dest)
        print(f"deleted {args.dest} from session {args.name} ({len(sess.runs)} run(s) left)")
        return 0
    delete_session(root, args.name)
    print(f"deleted session {args.name}")
    return 0


def _print_saved_summary(r) -> None:
    """A run's saved figures; a summary missing what it should hold says so (one line)."""
    doc = r.summary
    try:
        if r.kind == "solve" and "errors" in doc:
            print(
                "  imposed RMS: "
                + ", ".join(f"{o} {doc['errors'][o]['rms']:.4g}" for o in doc["outputs"])
            )
        if r.kind in ("dsm", "study"):
            print(f"  DSM cost {doc['dsm']['cost_initial']:.6g} -> {doc['dsm']['cost_final']:.6g}")
        if r.kind == "study" and doc.get("table2"):
            print_table2(doc["table2"])
        if r.kind == "robustness":
            print(
                "  "
                + "; ".join(
                    f"{w} max e_yt p50 {doc[w]['metrics']['max_e_yt']['p50']:.4g} p95 "
                    f"{doc[w]['metrics']['max_e_yt']['p95']:.4g} m"
                    for w in ("original", "modified")
                    if doc.get(w, {}).get("metrics")
                )
                + f"; {len(doc['failed'])} failed"
            )
        if r.kind == "sweep":
            print(
                f"  {len(doc['points'])} points over " + ", ".join(v["name"] for v in doc["vary"])
            )
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        print(f"  saved summary incomplete ({type(exc).__name__}: {exc})")


def cmd_replay(args) -> int:
    from .sessions import TOLERANCES, load_session, replay

    # the saved summaries need no array: those are decompressed only to compare a recomputation
    s = load_session(args.path, arrays=args.recompute, verify=False)
    print(f"session {s.name}: revision {s.revision}, {len(s.runs)} run(s)")
    if args.recompute:
        print(f"recomputing every run; tolerances: {TOLERANCES}")
    failed = 0
    for entry in replay(s, recompute=args.recompute):
        r = entry["run"]
        print(f"{r.id} {r.kind} [{r.status}] {r.message}")
        _print_saved_summary(r)
        if entry["differences"] is not None and r.fp_path != entry["fp_path"]:
            print(
                f"  saved on the floating-point path {r.fp_path or '(not recorded)'}, recomputed "
                f"on {entry['fp_path']}: a redefinition may settle elsewhere (workbench/fppath.py)"
            )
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
    """The parts on the tray (``solver/conveying.py``): speed, phase shares and hops per node."""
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
    from .runs import series_arrays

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
    from .runs import attach_conveying, compute_solve, prepare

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


# ------------------------------------------------------------------ dsm/study
def _g(x, unit="") -> str:
    return "-" if x is None else f"{x:.4g}{unit}"


def print_table1(doc) -> None:
    print("Table 1: design variables (original, bounds, modified; the paper's modified value)")
    print(
        f"  {'':6s} {'original':>11s} {'lower':>11s} {'upper':>11s} {'modified':>11s} "
        f"{'paper':>11s}"
    )
    for name, r in doc["parameters"].items():
        flag = f"  at {r['active']} bound" if r["active"] else ""
        print(
            f"  {name:6s} {_g(r['original']):>11s} {_g(r['lower']):>11s} {_g(r['upper']):>11s} "
            f"{_g(r['modified']):>11s} {_g(r['paper_modified']):>11s}{flag}"
        )
    d = doc["dsm"]
    print(
        f"DSM cost {d['cost_initial']:.6g} at p = 0 -> {d['cost_final']:.6g}; {d['message']}; "
        f"{d['seconds']:.3f} s"
    )


def cmd_dsm(args) -> int:
    from .runs import compute_dsm, prepare

    settings = _floor_setting(args)
    design = prepare(load_model(args.model), settings)

    def progress(k, lam, cost, p):
        print(f"  homotopy step {k:2d}: lambda {lam:.2f}  cost {cost:.6g}")

    dsm = compute_dsm(design, settings, callback=progress)
    doc = dsm_report(design, dsm)
    if design.dsm.variables and all(
        v.paper is not None for v in design.dsm.variables
    ):  # a published design to compare with
        doc["dsm"]["cost_at_paper_values"] = dsm.problem.best_unassigned(
            np.array([v.paper for v in design.dsm.variables])
        )[1]
    print_table1(doc)
    c = dsm.comparison
    if "uniformity_residual" in c:
        print("objective comparison (uniformity residual [m^2], Eq. 21 cost):")
        for k in ("p=0", "eq21", "uniformity"):
            print(
                f"  at the {k:10s} optimum: {c['uniformity_residual'][k]:.6g}   "
                f"{c['eq21_cost'][k]:.6g}"
            )
    if "floor" in c:
        f = c["floor"]
        print(
            f"non-minimum-phase floor: original {f['original']:.4g} m, modified "
            f"{f['modified']:.4g} m (x{f['ratio']:.3g}; "
            f"bound x{f['bound_ratio']:g}; unconstrained optimum "
            f"x{f.get('unconstrained_ratio', f['ratio']):.3g})"
        )
    if args.json:
        write_json_atomic(args.json, doc)
    record_run(args, "dsm", design, dsm, settings)
    return 0


def _floor_setting(args) -> dict:
    return {} if args.max_floor_ratio is None else {"max_floor_ratio": args.max_floor_ratio}


def print_table2(rows) -> None:
    print("Table 2: original against modified (m, deg, N)")
    print(
        f"  {'':28s} {'original':>10s} {'modified':>10s} {'var %':>7s}   {'paper orig':>10s} "
        f"{'paper mod':>10s} {'var %':>7s}"
    )
    by_key = {r["key"]: r for r in rows}
    for r in rows:
        pv = "" if r["paper_variation_pct"] is None else f"{r['paper_variation_pct']:+7.1f}"
        v = "" if r["variation_pct"] is None else f"{r['variation_pct']:+7.1f}"
        # the running feeder beside the whole run: a start-up transient is not a design gain
        last = by_key.get(f"last_{r['key']}")
        steady = (
            ""
            if last is None or last["variation_pct"] is None
            else (
                f"   last period {last['original']:.3g} -> {last['modified']:.3g} "
                f"({last['variation_pct']:+.1f} %)"
            )
        )
        print(
            f"  {r['label']:28s} {r['original']:10.3g} {r['modified']:10.3g} {v:>7s}   "
            f"{_g(r['paper_original']):>10s} {_g(r['paper_modified']):>10s} {pv:>7s}{steady}"
        )


def cmd_study(args) -> int:
    from .runs import compute_study, prepare, summarize_study

    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    settings = ({"methods": list(methods)} if methods != ("causal",) else {}) | _floor_setting(args)
    design = prepare(load_model(args.model), settings)
    st = compute_study(design, settings)
    doc = summarize_study(design, st)["summary"]
    doc["seconds"] = st.seconds
    print_table1(doc)
    for which, res in (("original", st.original), ("modified", st.modified)):
        print(f"{which}: {res.message}")
    if st.selection:
        print(f"DSM candidates: {st.selection['message']}")
    if st.success:
        print_table2(doc["table2"])  # with the conveying row group
    for which in ("original", "modified"):
        if "conveying" in doc[which]:
            print_conveying(doc[which]["conveying"], f"conveying, {which}")
    for m, rows in (st.tables or {}).items():
        o, mo = st.others[m]
        print(f"Table 2 with the {m} forces ({o.message}):")
        print_table2(doc.get(f"{m}_table2", rows))
    for m, (o, mo) in (st.others or {}).items():
        if not (o.success and mo.success):
            print(f"{m}: original: {o.message} | modified: {mo.message}")
    print(
        "distance to the limit (steady-state non-uniformity over the coordinates of interest, m):"
    )
    for r in st.distance:
        print(
            f"  {r['method']:9s} {r['design']:9s} {r['nonuniformity_rms']:10.4g}   limit "
            f"{r['limit']:10.4g}   x{r['ratio_to_limit']:.2f}"
        )
    print(f"study: {st.seconds:.2f} s")
    if args.json:
        write_json_atomic(args.json, doc)
    record_run(args, "study", design, st, settings)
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
    from .solver.model.budget import check_count

    check_count("tradeoff.ratios", len(ratios))
    rows = floor_tradeoff(design, ratios)  # refuses a bad bound before the first study
    print(
        "floor bound | floor | whole run: e_yt e_yni e_phi [%] | last period: e_yt e_yni e_phi [%] "
        "| imposed error RMS (modified) [m]"
    )
    for row in rows:
        bound = "none" if row["max_floor_ratio"] is None else f"x{row['max_floor_ratio']:g}"
        if not row["success"]:
            print(f"  {bound:>6s}   failed: {row['message']}")
            continue
        v = row["variation_pct"]
        print(
            f"  {bound:>6s}   x{row['floor_ratio']:5.2f}   "
            + " ".join(f"{v[k]:+6.1f}" for k in ("max_e_yt", "max_e_yni", "max_e_phi"))
            + "     "
            + " ".join(
                f"{v[k]:+6.1f}" for k in ("last_max_e_yt", "last_max_e_yni", "last_max_e_phi")
            )
            + "     "
            + " ".join(f"{o} {e:.3g}" for o, e in row["imposed_rms"].items())
        )
    if args.json:
        write_json_atomic(args.json, {"name": design.name, "tradeoff": rows})
    return 0 if all(r["success"] for r in rows) else EXIT_BAD_INPUT


# --------------------------------------------------------------------- record
@contextlib.contextmanager
def _bad_arrays(where):
    """A session's arrays that load but cannot be drawn or recorded (a crafted file: shapes
    that do not fit the run) are bad input, said in one line."""
    try:
        yield
    except (SessionError, CliError, DesignError, ModelFileError):
        raise
    except (ValueError, IndexError, TypeError, KeyError) as exc:
        raise CliError(
            f"{where}: a run's arrays have a bad array shape or content "
            f"({type(exc).__name__}: {str(exc).splitlines()[0][:160] if str(exc) else ''})"
        ) from None


def cmd_record(args) -> int:
    from .app.recording import record_session

    with _bad_arrays(args.path):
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

    for run in reversed(sess.runs):
        entries = run_entries(run.kind, run.arrays, run.design(), name=run.id)
        if entries:
            return entries
    return []


def scene_parts_of(sess) -> dict:
    """The conveyed parts (issue 19) of the run ``scene_entries`` shows."""
    from .app.scene import run_entries, scene_parts

    for run in reversed(sess.runs):
        if run_entries(run.kind, run.arrays, run.design(), name=run.id):
            return scene_parts(run.kind, run.arrays, name=run.id)
    return {}


def cmd_view(args) -> int:
    import time

    from .app.scene import TrayScene
    from .sessions import load_session

    with _bad_arrays(args.path):
        entries = scene_entries(load_session(args.path))
    if not entries:
        raise CliError(f"{args.path}: no solve or study run with time series to show")
    scene = TrayScene(host=args.address, port=args.port)
    scene.show(entries)
    scene.show_parts(
        scene_parts_of(load_session(args.path))
    )  # issue 19: the conveyed parts of the same run
    print(f"3D view at {scene.url} (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(1)
    except KeyboardInterrupt:
        scene.stop()
    return 0


# ---------------------------------------------------------------------- serve
def _is_loopback(address: str) -> bool:
    import ipaddress

    if address == "localhost":
        return True
    try:
        return ipaddress.ip_address(address).is_loopback
    except ValueError:
        return False  # a host name: treated as reachable from elsewhere


def serve_password(args) -> str | None:
    """The dashboard's password (``--password-file`` or ``WORKBENCH_PASSWORD``); required off
    loopback, with a warning printed."""
    import os

    from .modelfile import read_limited

    pw = None
    if getattr(args, "password_file", None):
        lines = read_limited(args.password_file, 4096).splitlines()
        pw = lines[0].strip() if lines else ""
    elif os.environ.get("WORKBENCH_PASSWORD") is not None:
        pw = os.environ["WORKBENCH_PASSWORD"]
    if pw is not None and len(pw) < 8:
        raise CliError("serve: the password must have at least 8 characters")
    if not _is_loopback(args.address):
        if pw is None:
            raise CliError(
                f"serve --address {args.address}: off loopback the dashboard needs a password "
                "(--password-file FILE or the WORKBENCH_PASSWORD environment variable)"
            )
        print(
            f"workbench serve: warning: serving on {args.address}: reachable from other machines; "
            "a password is asked "
            "(Panel's basic auth) but the traffic is plain HTTP: use a trusted network or put TLS "
            "in front",
            file=sys.stderr,
        )
    return pw


def cmd_serve(args) -> int:
    password = serve_password(args)  # refused off loopback without one, before anything starts
    from .app.server import USER_SESSIONS, PortInUse, serve

    load_model(args.model)  # a bad model file is refused before the server starts
    # the workers keep their cold redefinitions in the user's cache (``store``): a design solved
    # before, even by another server, is not searched again; WORKBENCH_CACHE_DIR="" turns it off
    import os

    from .store import ENV as STORE_ENV
    from .store import user_cache_dir

    if STORE_ENV not in os.environ:
        os.environ[STORE_ENV] = str(user_cache_dir())
    kw = {"password": password} if password is not None else {}
    try:
        serve(
            args.model,
            sessions_root=args.sessions_root or USER_SESSIONS,
            port=args.port,
            address=args.address,
            show=args.show,
            **kw,
        )
    except PortInUse as exc:
        raise CliError(str(exc)) from None
    return 0


# ---------------------------------------------------------- robustness/sweep
def _budget():
    from .solver.model import budget

    return budget


def _cluster_args(args):
    if args.workers is not None and args.scheduler is not None:
        raise CliError(
            "--workers and --scheduler: give one (a local cluster of W workers, or a running "
            "scheduler)"
        )
    if args.workers is not None and args.workers < 0:
        raise CliError(
            f"--workers: must be at least 0 (0: in this process, without Dask), got {args.workers}"
        )
    if args.scheduler is not None and args.host != "127.0.0.1":
        raise CliError(
            "--host: only for a local cluster (a running scheduler binds where it was started)"
        )
    from .distributed import check_scheduler_address, local_security

    if args.scheduler is not None:
        check_scheduler_address(args.scheduler)  # a malformed address before any work
    elif args.workers != 0:
        local_security(args.host, warn=False)  # off loopback without TLS: before any work
    return {"workers": args.workers, "scheduler": args.scheduler} | (
        {} if args.scheduler else {"host": args.host}
    )


def _open_cluster(stack, args):
    """The Dask client for ``--workers``/``--scheduler``; a scheduler that cannot be reached
    is bad input."""
    from .distributed import cluster

    if args.workers == 0:
        return None
    try:
        return stack.enter_context(cluster(**_cluster_args(args)))
    except (OSError, TimeoutError) as exc:
        raise CliError(
            f"--scheduler {args.scheduler}: cannot connect ({exc})"
            if args.scheduler
            else f"cannot start a local cluster: {exc}"
        ) from None


ROBUSTNESS_PRINT = ("max_e_yt", "max_e_yni", "max_e_phi", "max_e_eta", "last_max_e_yt", "rms_e_eta")


def print_robustness(doc, design) -> None:
    from .distributed import sensitivity_label

    tol = ", ".join(f"{n} {v['tolerance'] * 100:g}%" for n, v in doc["tolerances"].items())
    print(
        f"robustness {design.name}: {doc['samples']} samples, {doc['distribution']} (seed "
        f"{doc['seed']}); tolerances: {tol}"
    )
    keys = list(ROBUSTNESS_PRINT) + [f"rms_{o}" for o in design.outputs]
    for which in ("original", "modified"):
        b = doc.get(which)
        if b is None:
            continue
        print(f"{which}: {b['succeeded']} of {doc['samples']} samples succeeded (m, deg)")
        print(
            f"  {'':14s} {'nominal':>10s} {'min':>10s} {'p5':>10s} {'p50':>10s} {'p95':>10s} "
            f"{'max':>10s} {'spread':>7s}  most sensitive to (rank correlation of d or |d|)"
        )
        for k in keys:
            q = b["metrics"].get(k)
            if q is None:
                continue
            sp = b["relative_spread"].get(k)
            sens = "  ".join(sensitivity_label(s) for s in b["sensitivity"][k][:3])
            print(
                f"  {k:14s} {b['nominal'][k]:10.4g} "
                + " ".join(f"{q[c]:10.4g}" for c in ("min", "p5", "p50", "p95", "max"))
                + f" {'-' if sp is None else f'{sp * 100:6.1f}%':>7s}  {sens}"
            )
        if "resolved" in b:
            r = b["resolved"]
            print(
                f"  re-solved ({r['succeeded']} succeeded): "
                + ", ".join(
                    f"{k} p50 {q['p50']:.4g} p95 {q['p95']:.4g}"
                    for k, q in r["metrics"].items()
                    if k in ("max_e_yt", "last_max_e_yt", "rms_e_eta", "avg_rms_f")
                )
            )
            for f in r["failed"][:10]:
                print(f"    re-solve of sample {f['sample']} failed: {f['reason']}")
    if doc["failed"]:
        print(f"failed: {len(doc['failed'])} sample run(s)")
        for f in doc["failed"][:20]:
            par = ", ".join(f"{n} {v:.4g}" for n, v in f["parameters"].items())
            print(f"  sample {f['sample']} ({f['design']}): {f['reason']}  [{par}]")
        if len(doc["failed"]) > 20:
            print(f"  ... {len(doc['failed']) - 20} more in the JSON")
    print(
        f"{doc['workers']} worker(s), {doc['batches']} batches: samples "
        f"{doc['sample_seconds']:.2f} s, total {doc['seconds']:.2f} s"
    )


def cmd_robustness(args) -> int:
    import contextlib
    import time

    from .distributed import Progress, nominal_drives, robustness
    from .runs import with_integrator
    from .solver.robustness import DISTRIBUTIONS, expand_tolerances

    t0 = time.perf_counter()
    design = with_integrator(load_model(args.model), args.integrator)
    tolerances = _parse_tolerances(args.tolerance)
    expand_tolerances([design], tolerances)  # a bad name is refused before the study
    designs = tuple(d.strip() for d in args.designs.split(",") if d.strip())
    if not designs or set(designs) - {"original", "modified"}:
        raise CliError(f"--designs: original, modified or both; got {args.designs!r}")
    if args.samples < 1:
        raise CliError(f"--samples: must be at least 1, got {args.samples}")
    if args.distribution not in DISTRIBUTIONS:
        raise CliError(f"--distribution: one of {', '.join(DISTRIBUTIONS)}")
    if args.batch_size is not None and args.batch_size < 1:
        raise CliError(f"--batch-size: must be at least 1, got {args.batch_size}")
    _cluster_args(args)
    with contextlib.ExitStack() as stack:
        # a running scheduler is reached before the study (a bad address is bad input); a local
        # cluster starts after it (the study forks a helper: better before the client's threads)
        client = _open_cluster(stack, args) if args.scheduler else None
        from .runs import run_cache

        drives = nominal_drives(design, designs, cache=run_cache())
        if not args.scheduler:
            client = _open_cluster(stack, args)
        doc, records = robustness(
            drives,
            tolerances,
            samples=args.samples,
            seed=args.seed,
            distribution=args.distribution,
            resolve=args.resolve,
            client=client,
            batch_size=args.batch_size,
            progress=None if args.quiet else Progress(args.samples),
        )
    doc["name"] = design.name
    doc["seconds"] = time.perf_counter() - t0
    print_robustness(doc, design)
    if args.json:
        write_json_atomic(args.json, doc)
    settings = (
        {
            "samples": args.samples,
            "tolerances": tolerances,
            "seed": args.seed,
            "distribution": args.distribution,
            "designs": list(designs),
        }
        | ({"integrator": args.integrator} if args.integrator else {})
        | ({"resolve": True} if args.resolve else {})
    )
    record_run(args, "robustness", design, (doc, records), settings)
    solved = [doc[w]["succeeded"] for w in designs if isinstance(doc.get(w), dict)]
    if solved and not any(solved):
        print(
            f"workbench robustness: error: none of the {doc['samples']} samples could be "
            "evaluated (the tolerances take the plants out of the model's ranges?)",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    return 0


def print_sweep(doc, metrics) -> None:
    names = [v["name"] for v in doc["vary"]]
    study = doc["run"] == "study"
    head = " ".join(f"{n:>12s}" for n in names)
    cols = [f"{m} {w}" for m in metrics for w in (("orig", "mod", "var%") if study else ("",))]
    print(
        f"sweep {doc['name']} ({doc['run']}{'' if study else ', ' + doc['method']}): "
        f"{len(doc['points'])} points"
    )
    print(f"  {head} " + " ".join(f"{c.strip():>14s}" for c in cols))
    for p in doc["points"]:
        vals = " ".join(f"{p['values'][n]:12.5g}" for n in names)
        if not p["success"]:
            print(f"  {vals}  failed: {p['message']}")
            continue
        s = p["summary"]
        cells = []
        for m in metrics:
            if study:
                v = s["variation_pct"].get(m)
                cells += [
                    f"{s['original'].get(m, float('nan')):14.4g}",
                    f"{s['modified'].get(m, float('nan')):14.4g}",
                    f"{'-' if v is None else f'{v:+.1f}':>14s}",
                ]
            else:
                cells.append(f"{s.get(m, float('nan')):14.4g}")
        print(f"  {vals} " + " ".join(cells))
    print(
        f"{doc['workers']} worker(s): points {doc['point_seconds']:.2f} s, total "
        f"{doc['seconds']:.2f} s"
    )


def plot_sweep(doc, metrics, path) -> None:
    """The chosen metrics against the first varied name, one curve per value of the others
    (original and modified for a study, in the same colours everywhere)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .atomic import atomic_path

    names = [v["name"] for v in doc["vary"]]
    x_name = names[0]
    study = doc["run"] == "study"
    groups = {}
    for p in doc["points"]:
        key = tuple((n, p["values"][n]) for n in names[1:])
        groups.setdefault(key, []).append(p)
    fig, axes = plt.subplots(
        len(metrics), 1, figsize=(6.4, 2.6 * len(metrics)), squeeze=False, sharex=True
    )
    styles = ["-", "--", ":", "-."]
    for ax, m in zip(axes[:, 0], metrics, strict=True):
        for gi, (key, pts) in enumerate(groups.items()):
            label = ", ".join(f"{n}={v:.4g}" for n, v in key)
            ok = [p for p in pts if p["success"]]
            xs = [p["values"][x_name] for p in ok]
            series = (
                (("original", "#1f77b4"), ("modified", "#d62728"))
                if study
                else ((None, "#1f77b4"),)
            )  # the dashboard's colours
            for which, colour in series:
                ys = [
                    (p["summary"][which] if which else p["summary"]).get(m, float("nan"))
                    for p in ok
                ]
                lab = " ".join(t for t in (which, label) if t)
                ax.plot(
                    xs,
                    ys,
                    styles[gi % len(styles)],
                    marker="osD^v"[gi % 5],
                    color=colour,
                    label=lab or None,
                )
        ax.set_ylabel(
            m
            + (" [deg]" if "phi" in m else " [N]" if m.endswith("_f") or "_f" in m[-3:] else " [m]")
        )
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0] and (study or len(groups) > 1):
            ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel(x_name)
    fig.suptitle(f"sweep of {doc['name']} ({doc['run']})", fontsize=9)
    fig.tight_layout()
    with atomic_path(path, suffix=".tmp.png", what="--plot") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def cmd_sweep(args) -> int:
    import contextlib
    import time

    from .distributed import Progress, sweep
    from .solver.robustness import SweepProblem, sweep_grid

    t0 = time.perf_counter()
    design = load_model(args.model)
    vary = _parse_vary(args.vary)
    if args.method not in METHODS:
        raise CliError(f"--method: one of {', '.join(METHODS)}")
    metrics = [m.strip() for m in args.metrics.split(",") if m.strip()]
    if not metrics:
        raise CliError("--metrics: give at least one metric (e.g. max_e_yt,max_e_eta)")
    problem = SweepProblem(
        design=design, points=tuple(sweep_grid(vary)), run=args.run, method=args.method
    )
    for i in range(len(problem.points)):
        problem.design_at(i)  # every point checked before the cluster starts
    _cluster_args(args)
    with contextlib.ExitStack() as stack:
        client = _open_cluster(stack, args)
        doc = sweep(
            design,
            vary,
            run=args.run,
            method=args.method,
            client=client,
            progress=None if args.quiet else Progress(len(problem.points), "points"),
        )
    doc["seconds"] = time.perf_counter() - t0
    known = set()
    for p in doc["points"]:
        if p["success"]:
            known |= set(p["summary"]["original"] if args.run == "study" else p["summary"])
    bad = [m for m in metrics if known and m not in known]
    if bad:
        raise CliError(
            f"--metrics: {', '.join(bad)} is not a figure of the run (figures: "
            f"{', '.join(sorted(known))})"
        )
    print_sweep(doc, metrics)
    if args.json:
        write_json_atomic(args.json, doc)
    if args.plot:
        plot_sweep(doc, metrics, args.plot)
        print(f"plot written to {args.plot}")
    settings = {"vary": [list(v) for v in vary], "run": args.run} | (
        {"method": args.method} if args.method != "causal" else {}
    )
    record_run(args, "sweep", design, doc, settings)
    return 0 if any(p["success"] for p in doc["points"]) else EXIT_BAD_INPUT


def add_distributed_parsers(sub) -> list:
    """The ``robustness`` and ``sweep`` subcommands (Dask distributed, SPEC §7)."""
    rb = sub.add_parser(
        "robustness",
        help="Monte Carlo robustness of the open-loop drive to the plant's parameters (original "
        "and modified)",
    )
    rb.add_argument("model", help="model file (TOML)")
    rb.add_argument(
        "--samples", type=int, default=100, help="number of sampled plants (default 100)"
    )
    rb.add_argument(
        "--tolerance",
        action="append",
        metavar="NAME=PCT",
        help="relative tolerance of a physical parameter (kx, ka2, ma1, EI, rhoA, m2, alpha, ...) "
        "or a group "
        "(stiffness, mass, damping), in percent: a standard deviation (normal) or half-width "
        "(uniform); repeatable",
    )
    rb.add_argument("--seed", type=int, default=0)
    rb.add_argument("--distribution", default="normal", help="normal (default) or uniform")
    rb.add_argument(
        "--designs",
        default="original,modified",
        help="the study's designs to drive: original, modified or both (default)",
    )
    rb.add_argument(
        "--integrator",
        choices=("rk4", "exact"),
        help="override simulation.integrator (nominal and samples)",
    )
    rb.add_argument(
        "--resolve",
        action="store_true",
        help="also re-solve each sample (a perfectly identified plant; about 1 s a sample)",
    )
    rb.add_argument(
        "--batch-size", type=int, help="samples per task (default: about 8 tasks per worker)"
    )
    rb.add_argument("--json", metavar="FILE", help="write the results as JSON (SPEC §7)")
    rb.set_defaults(func=cmd_robustness)
    sw = sub.add_parser(
        "sweep",
        help="solve or study the design at each point of a grid of settings or physical parameters",
    )
    sw.add_argument("model", help="model file (TOML)")
    sw.add_argument(
        "--vary",
        action="append",
        metavar="NAME=LO:HI:N",
        help="a setting (reference.frequency_hz or frequency, amplitude, simulation.duration, ...) "
        "or a physical "
        "parameter (kx, ka2, EI, ...: absolute values) from LO to HI in N points; repeatable (a "
        "grid)",
    )
    sw.add_argument(
        "--run",
        choices=("solve", "study"),
        default="solve",
        help="what runs at each point (default solve)",
    )
    sw.add_argument("--method", default="causal", help=f"solve method ({', '.join(METHODS)})")
    sw.add_argument(
        "--metrics",
        default="max_e_yt,max_e_eta,rms_e_eta,avg_rms_f",
        help="figures in the table and the plot",
    )
    sw.add_argument(
        "--plot", metavar="FILE.png", help="plot the metrics against the first varied name"
    )
    sw.add_argument("--json", metavar="FILE", help="write the points as JSON (SPEC §7)")
    sw.set_defaults(func=cmd_sweep)
    for sp in (rb, sw):
        g = sp.add_mutually_exclusive_group()
        g.add_argument(
            "--workers",
            type=int,
            help="local cluster of W single-threaded worker processes on 127.0.0.1 (default: the "
            "cores; "
            "0: in this process, without Dask)",
        )
        g.add_argument(
            "--scheduler",
            metavar="ADDRESS",
            help="send the work to a running Dask scheduler (tcp://host:port)",
        )
        sp.add_argument(
            "--host",
            default="127.0.0.1",
            help="interface the local cluster's scheduler and workers bind (default 127.0.0.1)",
        )
        sp.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
        sp.add_argument(
            "--session", metavar="NAME", help="record this run in session NAME (created if new)"
        )
        sp.add_argument(
            "--sessions-root",
            metavar="DIR",
            default="sessions",
            help="sessions folder (default: sessions)",
        )
    return [rb, sw]


# -------------------------------------------------------------- export-forces
def cmd_export_forces(args) -> int:
    """A run's forces as a drive signal (CSV): from a session's run, or a fresh solve of a model."""
    from .drive import forces_csv, resample_forces, stored_forces

    src = Path(args.source)
    if src.is_file():  # a model file: the causal solve, its forces
        from .runs import compute_solve, series_arrays

        design = load_model(src)
        _check_export_size(args, design)  # before the solve
        res = compute_solve(design, {"method": args.method})
        if not res.success:
            raise CliError(f"{src}: the solve failed: {res.message}")
        arrays, pre = series_arrays(res, dtype=np.float64), ""
    else:
        from .sessions import load_session

        sess = load_session(src)
        design = sess.design()
        _check_export_size(args, design)
        runs = [
            r
            for r in sess.runs
            if RUN_KINDS[r.kind].designs and (args.run is None or r.id == args.run)
        ]
        if not runs:
            raise CliError(
                f"{src}: no solve or study run with forces"
                + (f" with id {args.run}" if args.run else "")
            )
        run = runs[-1]
        design = run.design()  # the period of the design the forces were computed with
        arrays = run.arrays
        names = RUN_KINDS[run.kind].design_names()  # {"design": ""} or a study's two
        pre = names.get(args.design, names.get("design", ""))
        if pre + "f" not in arrays:
            raise CliError(f"{src}: run {run.id} holds no forces for {args.design!r}")
    try:
        t, f = resample_forces(
            *stored_forces(arrays, pre, args.span),
            args.rate,
            args.span,
            1.0 / design.reference.frequency_hz,
        )
    except ValueError as exc:
        raise CliError(str(exc)) from None
    text = forces_csv(t, f, [f"f{i + 1}" for i in range(f.shape[1])])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out, suffix=".tmp.csv", what="--out") as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    print(f"wrote {len(t)} samples of {f.shape[1]} forces ({args.span}, {args.rate:g} Hz) to {out}")
    return 0


def _check_export_size(args, design) -> None:
    span = design.simulation.duration if args.span == "run" else 1.0 / design.reference.frequency_hz
    _budget().check_export_samples(args.rate, span)


def add_export_forces_parser(sub) -> None:
    ex = sub.add_parser(
        "export-forces",
        help="a run's forces as a drive signal (CSV: one steady period or the whole run, at a "
        "chosen rate)",
    )
    ex.add_argument(
        "source",
        help="a session folder (its latest solve or study run) or a model file (solved with "
        "--method)",
    )
    ex.add_argument(
        "--out", required=True, metavar="FILE.csv", help="the CSV to write: t [s], f1 [N], ..."
    )
    ex.add_argument(
        "--rate",
        type=float,
        default=14000.0,
        metavar="HZ",
        help="samples per second (default 14000)",
    )
    ex.add_argument(
        "--span",
        choices=("period", "run"),
        default="period",
        help="the last full period (default) or the whole run",
    )
    ex.add_argument(
        "--design",
        choices=("original", "modified"),
        default="modified",
        help="a study's design (default modified)",
    )
    ex.add_argument(
        "--run", metavar="ID", help="a session's run id (default: its latest solve or study)"
    )
    ex.add_argument("--method", choices=tuple(METHODS), default="causal", help="for a model file")
    ex.set_defaults(func=cmd_export_forces)


# ----------------------------------------------------------------------- main
class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (exit 2), as every other refusal."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message.splitlines()[0]}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="workbench",
        description="Feeder workbench: inverse dynamics and DSM of linear vibratory feeders",
    )
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser(
        "model", help="print the coordinates, natural frequencies and dominant harmonics of a model"
    )
    m.add_argument("model", help="model file (TOML)")
    m.add_argument("--json", metavar="FILE", help="write the report as JSON (SPEC §7)")
    m.set_defaults(func=cmd_model)
    sv = sub.add_parser(
        "solve", help="causal inverse dynamics with output redefinition, verified by simulation"
    )
    sv.add_argument("model", help="model file (TOML)")
    sv.add_argument("--json", metavar="FILE", help="write the results as JSON (SPEC §7)")
    sv.add_argument(
        "--series", metavar="FILE.npz", help="write the time series (t, forces, motion, errors)"
    )
    sv.add_argument("--integrator", choices=("rk4", "exact"), help="override simulation.integrator")
    sv.add_argument(
        "--method",
        choices=tuple(METHODS),
        default="causal",
        help="; ".join(f"{m}: {what}" for m, what in METHODS.items()),
    )
    sv.add_argument(
        "--progress",
        action="store_true",
        help="print the redefinition's starts and rounds on stderr (default: only when stderr is a "
        "terminal)",
    )
    sv.set_defaults(func=cmd_solve)
    dm = sub.add_parser("dsm", help="dynamic structural modification by homotopy (Table 1)")
    dm.add_argument("model", help="model file (TOML)")
    dm.add_argument("--json", metavar="FILE", help="write the results as JSON (SPEC §7)")
    dm.set_defaults(func=cmd_dsm)
    sd = sub.add_parser(
        "study",
        help="DSM, then original against modified through the inverse dynamics (Tables 1 and 2)",
    )
    sd.add_argument("model", help="model file (TOML)")
    sd.add_argument("--json", metavar="FILE", help="write the results as JSON (SPEC §7)")
    sd.add_argument(
        "--methods",
        default="causal",
        help="comma-separated: causal, periodic, uniform, optimal (default causal)",
    )
    sd.set_defaults(func=cmd_study)
    tr = sub.add_parser(
        "tradeoff",
        help="the study for several bounds on the modified design's NMP floor: uniformity against "
        "imposed error",
    )
    tr.add_argument("model", help="model file (TOML)")
    tr.add_argument(
        "--ratios",
        default="none,4,3,2,1.5",
        help="comma-separated bounds (x the original's floor), 'none' for unbounded",
    )
    tr.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    tr.set_defaults(func=cmd_tradeoff)
    for sp in (dm, sd):
        sp.add_argument(
            "--max-floor-ratio",
            type=float,
            metavar="R",
            help="keep the modified design's NMP floor within R x the original's "
            "(dsm.max_floor_ratio)",
        )
    for sp in (sv, dm, sd):
        sp.add_argument(
            "--session", metavar="NAME", help="record this run in session NAME (created if new)"
        )
        sp.add_argument(
            "--sessions-root",
            metavar="DIR",
            default="sessions",
            help="sessions folder (default: sessions)",
        )
    se = sub.add_parser("serve", help="start the design dashboard (Panel) on http://127.0.0.1:5006")
    se.add_argument(
        "--model",
        default="models/paper-feeder.toml",
        help="model file loaded at start (default: the paper's feeder)",
    )
    se.add_argument("--port", type=int, default=5006)
    se.add_argument("--address", default="127.0.0.1", help="interface to bind (default 127.0.0.1)")
    se.add_argument(
        "--sessions-root",
        metavar="DIR",
        default=None,
        help="where the dashboard saves sessions (default: user-sessions, ignored by git); "
        "sessions/ is listed too",
    )
    se.add_argument("--show", action="store_true", help="open a browser")
    se.add_argument(
        "--password-file",
        metavar="FILE",
        help="ask for the password on this file's first line (Panel basic auth); or set "
        "WORKBENCH_PASSWORD; "
        "required with an --address off loopback",
    )
    se.set_defaults(func=cmd_serve)
    ss = sub.add_parser(
        "sessions", help="list, show, export or delete saved sessions, or delete one run"
    )
    ss.add_argument("action", choices=("list", "show", "export", "delete", "delete-run"))
    ss.add_argument("name", nargs="?")
    ss.add_argument("dest", nargs="?", help="export: the .zip to write; delete-run: the run id")
    ss.add_argument(
        "--sessions-root",
        metavar="DIR",
        default=None,
        help="sessions folder (default: user-sessions, where the dashboard saves; list also "
        "shows the shipped sessions/)",
    )
    ss.set_defaults(func=cmd_sessions)
    vw = sub.add_parser("view", help="the deformed tray of a session's latest run in 3D (viser)")
    vw.add_argument("path", help="the session folder, e.g. sessions/paper-study")
    vw.add_argument("--port", type=int, default=8080)
    vw.add_argument("--address", default="127.0.0.1")
    vw.set_defaults(func=cmd_view)
    rc = sub.add_parser(
        "record", help="write a rerun recording (.rrd) of a session's runs beside it"
    )
    rc.add_argument("path", help="the session folder, e.g. sessions/paper-study")
    rc.add_argument("--run", help="only this run id")
    rc.set_defaults(func=cmd_record)
    rp = sub.add_parser("replay", help="print a saved session's results; --recompute checks them")
    rp.add_argument("path", help="the session folder, e.g. sessions/paper-study")
    rp.add_argument(
        "--recompute",
        action="store_true",
        help="recompute every run and report each difference beyond tolerance",
    )
    rp.set_defaults(func=cmd_replay)
    add_distributed_parsers(sub)
    add_export_forces_parser(sub)
    return p


#: the output-path options (argparse ``dest``, flag): checked before any work
OUTPUT_OPTIONS = (("json", "--json"), ("series", "--series"), ("plot", "--plot"), ("out", "--out"))


def check_output_args(args) -> None:
    """Every output path the command will write is absent or a regular file (atomic.py)."""
    for dest, flag in OUTPUT_OPTIONS:
        value = getattr(args, dest, None)
        if value:
            check_output_path(value, flag)
    if args.command == "sessions" and getattr(args, "dest", None):
        check_output_path(args.dest, "sessions export")


#: argparse ``dest`` -> the budget's name of a command-line number (solver/budget.CLI_LIMITS)
NUMBER_OPTIONS = {
    "rate": "--rate",
    "samples": "--samples",
    "batch_size": "--batch-size",
    "seed": "--seed",
    "port": "--port",
}


def check_number_args(args) -> None:
    """Every command-line number within the budget's limits, before any work."""
    import os

    from .solver.model.budget import check_cli_number, max_workers

    for dest, name in NUMBER_OPTIONS.items():
        value = getattr(args, dest, None)
        if value is not None:
            check_cli_number(name, value)
    if getattr(args, "workers", None) is not None:
        check_cli_number("--workers", args.workers, hi=max_workers(os.cpu_count()))


def write_failure_json(args, message: str) -> None:
    """A command refused or failed with ``--json FILE``: the file still says so (SPEC §7)."""
    path = getattr(args, "json", None)
    if not path:
        return
    try:
        write_json_atomic(path, {"command": args.command, "success": False, "message": message})
    except (OSError, ValueError):  # the path itself is what was refused
        pass


def _fail(args, message: str) -> int:
    print(f"workbench {args.command}: error: {message}", file=sys.stderr)
    write_failure_json(args, message)
    return EXIT_BAD_INPUT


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
            check_output_args(args)
            check_number_args(args)
            check_session_arg(args)
            return args.func(args)
    except OutputPathError as exc:
        print(f"workbench {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (ModelFileError, DesignError, CliError, SessionError) as exc:
        return _fail(args, str(exc))
    except MemoryError:
        return _fail(
            args,
            f"out of memory while running {args.command}: the model or the arguments ask for more "
            "memory than this process may use",
        )
    except OSError as exc:
        return _fail(args, str(exc))
    except (
        np.linalg.LinAlgError,
        FloatingPointError,
        OverflowError,
        RecursionError,
    ) as exc:
        # a last net: numbers the budget (solver/model/budget.py) let through but the linear algebra
        # cannot take
        return _fail(
            args,
            f"numerical failure ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else ''}); "
            "the model's numbers are probably out of scale",
        )


if __name__ == "__main__":
    sys.exit(main())
