"""``workbench robustness``: the Monte Carlo study of the drive, printed (Dask)."""

from __future__ import annotations

import sys

from ..atomic import write_json_atomic
from ..format import eng, eng_all
from ..glossary import unit, words
from ..modelfile import load_model
from ..parsing import CliError, _parse_tolerances
from ..runs import failed_runs
from .common import EXIT_BAD_INPUT, _cluster_args, _open_cluster, record_run

ROBUSTNESS_PRINT = ("max_e_yt", "max_e_yni", "max_e_phi", "max_e_eta", "last_max_e_yt", "rms_e_eta")


def _quantiles(b, key) -> list[str]:
    """nominal, min, p5, p50, p95 and max of figure ``key``, in its unit (``glossary``)."""
    q = b["metrics"][key]
    return eng_all(
        [b["nominal"][key]] + [q[c] for c in ("min", "p5", "p50", "p95", "max")], unit(key)
    )


def print_robustness(doc, design) -> None:
    from ..distributed import sensitivity_label

    tol = ", ".join(f"{n} {v['tolerance'] * 100:g} %" for n, v in doc["tolerances"].items())
    print(
        f"robustness {design.name}: {doc['samples']} samples, {doc['distribution']} (seed "
        f"{doc['seed']}); tolerances: {tol}"
    )
    keys = list(ROBUSTNESS_PRINT) + [f"rms_{o}" for o in design.outputs]
    width = max(len(words(k)) for k in keys)
    for which in ("original", "modified"):
        b = doc.get(which)
        if b is None:
            continue
        print(f"{which}: {b['succeeded']} of {doc['samples']} samples succeeded")
        print(
            f"  {'':{width}s} {'nominal':>10s} {'min':>10s} {'p5':>10s} {'p50':>10s} {'p95':>10s} "
            f"{'max':>10s} {'spread':>8s}  most sensitive to (rank correlation of d or |d|)"
        )
        for k in keys:
            if b["metrics"].get(k) is None:
                continue
            sp = b["relative_spread"].get(k)
            sens = "  ".join(sensitivity_label(s) for s in b["sensitivity"][k][:3])
            print(
                f"  {words(k):{width}s} "
                + " ".join(f"{c:>10s}" for c in _quantiles(b, k))
                + f" {'-' if sp is None else f'{sp * 100:.1f} %':>8s}  {sens}"
            )
        if "resolved" in b:
            r = b["resolved"]
            print(
                f"  re-solved ({r['succeeded']} succeeded): "
                + ", ".join(
                    f"{words(k)} p50 {eng(q['p50'], unit(k))} p95 {eng(q['p95'], unit(k))}"
                    for k, q in r["metrics"].items()
                    if k in ("max_e_yt", "last_max_e_yt", "rms_e_eta", "avg_rms_f")
                )
            )
            for f in r["failed"][:10]:
                print(f"    re-solve of sample {f['sample']} failed: {f['reason']}")
    if doc["failed"]:
        print(f"failed: {failed_runs(doc)}")
        for f in doc["failed"][:20]:
            par = ", ".join(f"{n} {v:.4g}" for n, v in f["parameters"].items())
            print(f"  sample {f['sample']} ({f['design']}): {f['reason']}  [{par}]")
        if len(doc["failed"]) > 20:
            print(f"  ... {len(doc['failed']) - 20} more in the JSON")
    print(
        f"{doc['workers']} worker(s), {doc['batches']} batches: samples "
        f"{eng(doc['sample_seconds'], 's')}, total {eng(doc['seconds'], 's')}"
    )


def cmd_robustness(args) -> int:
    import contextlib
    import time

    from ..distributed import Progress, nominal_drives, robustness
    from ..runs import with_integrator
    from ..solver.analysis.perturbation import DISTRIBUTIONS, expand_tolerances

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
        from ..runs import run_cache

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
