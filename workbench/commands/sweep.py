"""``workbench sweep``: a grid of settings or parameters, solved or studied, printed (Dask)."""

from __future__ import annotations

from ..atomic import write_json_atomic
from ..modelfile import load_model
from ..parsing import CliError, _parse_vary
from ..plots import plot_sweep
from ..runs import METHODS
from .common import EXIT_BAD_INPUT, _cluster_args, _open_cluster, record_run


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
