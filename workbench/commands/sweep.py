"""``workbench sweep``: a grid of settings or parameters, solved or studied, printed (Dask)."""

from __future__ import annotations

from ..atomic import write_json_atomic
from ..format import eng
from ..glossary import axis_unit, unit, words
from ..modelfile import load_model
from ..parsing import CliError, _parse_vary
from ..plots import plot_sweep
from ..runs import METHODS
from .common import EXIT_BAD_INPUT, _cluster_args, _open_cluster, record_run


def print_sweep(doc, metrics, design=None) -> None:
    """The sweep's points: the varied names with their units, each metric in words and units
    (``glossary``); a study's original, modified and variation."""
    names = [v["name"] for v in doc["vary"]]
    study = doc["run"] == "study"
    units = [v.get("unit", axis_unit(v["name"], design)) for v in doc["vary"]]
    wide = 11
    print(
        f"sweep {doc['name']} ({doc['run']}{'' if study else ', ' + doc['method']}): "
        f"{len(doc['points'])} points"
    )
    head = " ".join(f"{n:>14s}" for n in names)
    if study:  # a metric's words over its three columns: original, modified, variation
        group = 3 * wide + 2
        print(f"  {'':{len(head)}s} " + " ".join(f"{words(m):^{group}s}" for m in metrics))
        sub = " ".join(
            f"{'original':>{wide}s} {'modified':>{wide}s} {'var':>{wide}s}" for _ in metrics
        )
        print(f"  {head} {sub}")
    else:
        print(f"  {head} " + " ".join(f"{words(m):>{max(wide, len(words(m)))}s}" for m in metrics))
    for p in doc["points"]:
        vals = " ".join(
            f"{eng(p['values'][n], u, 4):>14s}" for n, u in zip(names, units, strict=True)
        )
        if not p["success"]:
            print(f"  {vals}  failed: {p['message']}")
            continue
        s = p["summary"]
        cells = []
        for m in metrics:
            u = unit(m)
            if study:
                v = s["variation_pct"].get(m)
                cells += [
                    eng(s["original"].get(m, float("nan")), u),
                    eng(s["modified"].get(m, float("nan")), u),
                    "-" if v is None else f"{v:+.1f} %",
                ]
            else:
                cells.append(eng(s.get(m, float("nan")), u).rjust(max(wide, len(words(m)))))
        print(f"  {vals} " + " ".join(f"{c:>{wide}s}" for c in cells))
    print(
        f"{doc['workers']} worker(s): points {eng(doc['point_seconds'], 's')}, total "
        f"{eng(doc['seconds'], 's')}"
    )


def cmd_sweep(args) -> int:
    import contextlib
    import time

    from ..distributed import Progress, sweep
    from ..solver.analysis.sweeps import SweepProblem, sweep_grid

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
    print_sweep(doc, metrics, design)
    if args.json:
        write_json_atomic(args.json, doc)
    if args.plot:
        plot_sweep(doc, metrics, args.plot, design)
        print(f"plot written to {args.plot}")
    settings = {"vary": [list(v) for v in vary], "run": args.run} | (
        {"method": args.method} if args.method != "causal" else {}
    )
    record_run(args, "sweep", design, doc, settings)
    return 0 if any(p["success"] for p in doc["points"]) else EXIT_BAD_INPUT
