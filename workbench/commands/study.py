"""``workbench dsm | study | tradeoff``: Tables 1 and 2 and the floor trade-off, printed."""

from __future__ import annotations

import sys

import numpy as np

from ..atomic import write_json_atomic
from ..format import dsm_value, eng, times
from ..glossary import KIND_UNITS
from ..modelfile import load_model
from ..parsing import CliError
from ..reports import dsm_report
from .common import EXIT_BAD_INPUT, record_run
from .solve import print_conveying


def print_table1(doc, design=None) -> None:
    """Table 1 with each variable's unit (``glossary.KIND_UNITS``); a modified value within
    ``format.SPAN_NOISE`` of its bound span from a bound is that bound."""
    kinds = {v.name: v.kind for v in design.dsm.variables} if design is not None else {}
    print("Table 1: design variables (original, bounds, modified; the paper's modified value)")
    print(
        f"  {'':6s} {'original':>12s} {'lower':>12s} {'upper':>12s} {'modified':>12s} "
        f"{'paper':>12s}"
    )
    for name, r in doc["parameters"].items():
        u = KIND_UNITS.get(kinds.get(name, ""), "")
        flag = f"  at {r['active']} bound" if r["active"] else ""
        cells = [
            eng(x, u, 4)
            for x in (r["original"], r["lower"], r["upper"], dsm_value(r), r["paper_modified"])
        ]
        print(f"  {name:6s} " + " ".join(f"{c:>12s}" for c in cells) + flag)
    d = doc["dsm"]
    print(
        f"DSM cost {d['cost_initial']:.6g} at p = 0 -> {d['cost_final']:.6g}; {d['message']}; "
        f"{eng(d['seconds'], 's')}"
    )


def cmd_dsm(args) -> int:
    from ..runs import compute_dsm, prepare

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
    print_table1(doc, design)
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
            f"non-minimum-phase floor: original {eng(f['original'], 'm')}, modified "
            f"{eng(f['modified'], 'm')} (x{f['ratio']:.3g}; "
            f"bound x{f['bound_ratio']:g}; unconstrained optimum "
            f"x{f.get('unconstrained_ratio', f['ratio']):.3g})"
        )
    if args.json:
        write_json_atomic(args.json, doc)
    record_run(args, "dsm", design, dsm, settings)
    return 0


def _floor_setting(args) -> dict:
    return {} if args.max_floor_ratio is None else {"max_floor_ratio": args.max_floor_ratio}


def _variation(v) -> str:
    return "" if v is None else f"{v:+.1f} %"


def print_table2(rows) -> None:
    """Table 2 in engineering units (each row's own), the paper's figures beside."""
    print("Table 2: original against modified (the paper's beside)")
    print(
        f"  {'':30s} {'original':>10s} {'modified':>10s} {'var':>8s}   {'paper orig':>10s} "
        f"{'paper mod':>10s} {'var':>8s}"
    )
    by_key = {r["key"]: r for r in rows}
    for r in rows:
        u = r.get("unit", "")
        # the running feeder beside the whole run: a start-up transient is not a design gain
        last = by_key.get(f"last_{r['key']}")
        steady = (
            ""
            if last is None or last["variation_pct"] is None
            else (
                f"   last period {eng(last['original'], u)} -> {eng(last['modified'], u)} "
                f"({_variation(last['variation_pct'])})"
            )
        )
        print(
            f"  {r['label']:30s} {eng(r['original'], u):>10s} {eng(r['modified'], u):>10s} "
            f"{_variation(r['variation_pct']):>8s}   {eng(r['paper_original'], u):>10s} "
            f"{eng(r['paper_modified'], u):>10s} {_variation(r['paper_variation_pct']):>8s}"
            f"{steady}"
        )


def cmd_study(args) -> int:
    from ..runs import compute_study, prepare, summarize_study

    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    settings = ({"methods": list(methods)} if methods != ("causal",) else {}) | _floor_setting(args)
    design = prepare(load_model(args.model), settings)
    st = compute_study(design, settings)
    doc = summarize_study(design, st)["summary"]
    doc["seconds"] = st.seconds
    print_table1(doc, design)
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
    print("distance to the limit (steady-state non-uniformity over the coordinates of interest):")
    for r in st.distance:
        print(
            f"  {r['method']:9s} {r['design']:9s} {eng(r['nonuniformity_rms'], 'm'):>10s}   limit "
            f"{eng(r['limit'], 'm'):>10s}   x{r['ratio_to_limit']:.2f}"
        )
    print(f"study: {eng(st.seconds, 's')}")
    if args.json:
        write_json_atomic(args.json, doc)
    record_run(args, "study", design, st, settings)
    if not st.success:
        bad = st.original if not st.original.success else st.modified
        print(f"workbench study: error: {bad.message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0


def cmd_tradeoff(args) -> int:
    from ..solver.dsm.study import floor_tradeoff

    design = load_model(args.model)
    ratios = []
    for item in args.ratios.split(","):
        item = item.strip().lower()
        try:
            ratios.append(None if item in ("none", "") else float(item))
        except ValueError:
            raise CliError(f"--ratios: {item!r} is not a number or 'none'") from None
    from ..solver.model.budget import check_count

    check_count("tradeoff.ratios", len(ratios))
    rows = floor_tradeoff(design, ratios)  # refuses a bad bound before the first study
    print(
        "floor bound | floor | whole run: e_yt e_yni e_phi [%] | last period: e_yt e_yni e_phi [%] "
        "| imposed error RMS (modified)"
    )
    for row in rows:
        bound = "none" if row["max_floor_ratio"] is None else f"x{row['max_floor_ratio']:g}"
        if not row["success"]:
            print(f"  {bound:>6s}   failed: {row['message']}")
            continue
        v = row["variation_pct"]
        print(
            f"  {bound:>6s}   {times(row['floor_ratio']):>8s}   "
            + " ".join(f"{v[k]:+6.1f}" for k in ("max_e_yt", "max_e_yni", "max_e_phi"))
            + "     "
            + " ".join(
                f"{v[k]:+6.1f}" for k in ("last_max_e_yt", "last_max_e_yni", "last_max_e_phi")
            )
            + "     "
            + " ".join(f"{o} {eng(e, 'm')}" for o, e in row["imposed_rms"].items())
        )
    if args.json:
        write_json_atomic(args.json, {"name": design.name, "tradeoff": rows})
    return 0 if all(r["success"] for r in rows) else EXIT_BAD_INPUT
