"""``workbench sessions`` and ``workbench replay``: list, show, export, delete, replay."""

from __future__ import annotations

from pathlib import Path

from ..format import eng
from ..parsing import CliError
from ..runs import failed_runs
from .study import print_table2


def cmd_sessions(args) -> int:
    from ..sessions import (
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
                + ", ".join(
                    f"{o} {eng(doc['errors'][o]['rms'], 'deg' if o.startswith('phi') else 'm')}"
                    for o in doc["outputs"]
                )
            )
        if r.kind in ("dsm", "study"):
            print(f"  DSM cost {doc['dsm']['cost_initial']:.6g} -> {doc['dsm']['cost_final']:.6g}")
        if r.kind == "study" and doc.get("table2"):
            print_table2(doc["table2"])
        if r.kind == "robustness":
            print(
                "  "
                + "; ".join(
                    f"{w} max e_yt p50 {eng(doc[w]['metrics']['max_e_yt']['p50'], 'm')} p95 "
                    f"{eng(doc[w]['metrics']['max_e_yt']['p95'], 'm')}"
                    for w in ("original", "modified")
                    if doc.get(w, {}).get("metrics")
                )
                + (f"; {failed_runs(doc)}" if doc["failed"] else "; none failed")
            )
        if r.kind == "sweep":
            print(
                f"  {len(doc['points'])} points over " + ", ".join(v["name"] for v in doc["vary"])
            )
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        print(f"  saved summary incomplete ({type(exc).__name__}: {exc})")


def cmd_replay(args) -> int:
    from ..sessions import TOLERANCES, load_session, replay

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
