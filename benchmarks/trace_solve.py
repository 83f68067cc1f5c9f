"""One cold solve of the paper's feeder followed through the code: which workbench modules it
enters, and how often.

The solve (``solve(load_model("models/paper-feeder.toml"))``, no cache) runs under
``sys.setprofile``; every workbench module is imported first, so what is traced is the
computation, not Python's imports.  Control is in the module of the innermost workbench frame
(a numpy or scipy frame leaves it where it was).

* a *stop* is a call whose callee is in another workbench module than its caller's frame;
* a module is *entered* each time control comes to it from another module: by a call, or by
  a return to it from a module it called (the solve's own module counts its first entry).

Printed: the stops, the distinct modules, the re-entries (entries beyond each module's
first), each module's entries and the calls between modules that happen most often.

    .venv/bin/python benchmarks/trace_solve.py [--with-load] [--edges N] [--sequence]
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections import Counter
from pathlib import Path

import workbench
from workbench import blas

blas.apply()  # an entry point: the workbench's single-threaded BLAS

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path(workbench.__file__).resolve().parent


def _import_all() -> None:
    """Import every module of the solver and the model file package (no import in the trace)."""
    for pkg in ("workbench.solver", "workbench.modelfile"):
        mod = importlib.import_module(pkg)
        for info in pkgutil.walk_packages(mod.__path__, pkg + "."):
            if not info.name.endswith(".__main__"):
                importlib.import_module(info.name)


def _module_of(filename: str, memo: dict) -> str | None:
    """``solver/pipeline/causal`` for a workbench file, None for any other."""
    got = memo.get(filename, False)
    if got is False:
        p = Path(filename)
        try:
            rel = p.resolve().relative_to(PACKAGE)
        except (ValueError, OSError):
            got = None
        else:
            got = rel.with_suffix("").as_posix() if p.suffix == ".py" else None
        memo[filename] = got
    return got


def trace(fn, *args):
    """Run ``fn(*args)`` under the profiler; its result, the sequence of module entries and
    the counted calls between modules, by module (caller, callee) and by function."""
    memo: dict = {}
    entries: list[str] = []
    edges: Counter = Counter()
    functions: Counter = Counter()

    def owner(frame):
        while frame is not None:
            m = _module_of(frame.f_code.co_filename, memo)
            if m is not None:
                return m, frame
            frame = frame.f_back
        return None, None

    def enter(m: str | None) -> None:
        if m is not None and (not entries or entries[-1] != m):
            entries.append(m)

    def profile(frame, event, arg):
        if event == "call":
            m = _module_of(frame.f_code.co_filename, memo)
            if m is None:
                return
            caller, at = owner(frame.f_back)
            if caller is not None and caller != m:
                edges[(caller, m)] += 1
                functions[(f"{caller}:{at.f_code.co_name}", f"{m}:{frame.f_code.co_name}")] += 1
            enter(m)
        elif event == "return":
            if _module_of(frame.f_code.co_filename, memo) is not None:
                enter(owner(frame.f_back)[0])

    sys.setprofile(profile)
    try:
        out = fn(*args)
    finally:
        sys.setprofile(None)
    return out, entries, edges, functions


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--model", default=str(ROOT / "models" / "paper-feeder.toml"))
    ap.add_argument("--with-load", action="store_true", help="trace load_model too")
    ap.add_argument("--edges", type=int, default=12, help="how many module-to-module calls")
    ap.add_argument("--functions", type=int, default=0, help="how many function-to-function")
    ap.add_argument("--sequence", action="store_true", help="print every entry in order")
    args = ap.parse_args(argv)

    _import_all()
    from workbench.modelfile import load_model
    from workbench.solver.pipeline.solve import solve

    if args.with_load:
        res, entries, edges, functions = trace(lambda: solve(load_model(args.model)))
    else:
        design = load_model(args.model)
        res, entries, edges, functions = trace(solve, design)
    if not res.success:
        print(f"the solve failed: {res.message}", file=sys.stderr)
        return 1
    per = Counter(entries)
    stops = sum(edges.values())
    print(f"cold solve of {Path(args.model).name}{' (with load_model)' if args.with_load else ''}")
    print(f"stops (calls into another workbench module): {stops}")
    print(f"distinct stops: {len(functions)} caller -> callee functions, {len(edges)} module pairs")
    print(f"distinct modules: {len(per)}")
    print(f"module entries: {len(entries)} (re-entries: {len(entries) - len(per)})")
    worst = max(per.values())
    print(
        f"worst module: {worst} entries; modules entered more than twice: "
        f"{sum(1 for n in per.values() if n > 2)}"
    )
    print("\nentries  module")
    for m, n in sorted(per.items(), key=lambda kv: (-kv[1], kv[0])):
        print(f"{n:7d}  {m}")
    print(f"\ncalls  caller -> callee (the {args.edges} most frequent)")
    for (a, b), n in edges.most_common(args.edges):
        print(f"{n:5d}  {a} -> {b}")
    if args.functions:
        print(f"\ncalls  caller -> callee function (the {args.functions} most frequent)")
        for (a, b), n in functions.most_common(args.functions):
            print(f"{n:5d}  {a} -> {b}")
    if args.sequence:
        print("\nsequence")
        for i, m in enumerate(entries):
            print(f"{i:4d}  {m}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
