"""One cold solve of the paper's feeder followed through the code: which workbench modules it
enters, and how often.

The solve (``solve(load_model("models/paper-feeder.toml"))``, no cache) runs under
``sys.setprofile``; every workbench module is imported first, so what is traced is the
computation, not Python's imports.  Control is in the module of the innermost workbench frame
(a numpy or scipy frame leaves it where it was).

* a *stop* is a call whose callee is in another workbench module than its caller's frame;
* a module is *entered* by each stop into one of its functions (the solve's own module counts
  its first call); a generator resumed from another module is a stop too, and so is a call
  of a compiled (numba) kernel, which numba reports to the profiler;
* control also *comes back* to a module when a module it called returns to it: those
  returns are counted apart (``control transfers``), they are not entries.

A property or method is a call, and so is a dataclass's ``__post_init__`` run by its
constructor; reading a field (whatever computed it at construction) is not.

Printed: the stops (and how many of them call a method or property of the data's classes,
such as ``MechanicalSystem.index``), the distinct modules, each module's entries with the
worst and how many are over two, the control transfers (entries and returns), and the calls
between modules that happen most often, by module and by function.

    .venv/bin/python benchmarks/trace_solve.py [--with-load] [--edges N] [--functions N]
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


_COMPREHENSIONS = ("<listcomp>", "<dictcomp>", "<setcomp>", "<genexpr>")


def _is_method(frame) -> bool:
    """A method or property of a class (its first argument ``self`` or ``cls``); a
    comprehension is its enclosing function's."""
    while frame is not None and frame.f_code.co_name in _COMPREHENSIONS:
        frame = frame.f_back
    if frame is None:
        return False
    code = frame.f_code
    return code.co_argcount > 0 and code.co_varnames[0] in ("self", "cls")


class _View:
    """The module entries and the stops between modules of one traced run."""

    def __init__(self, memo: dict):
        self.memo = memo
        self.entries: list[str] = []
        self.transfers: list[str] = []
        self.edges: Counter = Counter()
        self.functions: Counter = Counter()
        self.method_stops = 0
        self.outside = 0

    def module(self, frame) -> str | None:
        return _module_of(frame.f_code.co_filename, self.memo)

    def owner(self, frame):
        while frame is not None:
            m = self.module(frame)
            if m is not None:
                return m, frame
            frame = frame.f_back
        return None, None

    def transfer(self, m: str | None) -> None:
        if m is not None and (not self.transfers or self.transfers[-1] != m):
            self.transfers.append(m)

    def event(self, frame, event, running=None) -> None:
        m = self.module(frame)
        if m is None:
            return
        # a compiled kernel's call (numba reports one with a frame of its own, not linked to
        # the stack) comes from the frame running when it was reported
        below = frame.f_back if frame.f_back is not None or running is frame else running
        if event == "call":
            caller, at = self.owner(below)
            if caller is not None and caller != m:
                self.edges[(caller, m)] += 1
                self.method_stops += _is_method(frame)
                self.functions[
                    (f"{caller}:{at.f_code.co_name}", f"{m}:{frame.f_code.co_name}")
                ] += 1
            if caller is None:
                if not self.entries:
                    self.entries.append(m)  # the solve's own module
                else:
                    self.outside += 1  # no workbench frame below (another stack)
            elif caller != m:
                self.entries.append(m)
            self.transfer(m)
        else:
            self.transfer(self.owner(below)[0])


def trace(fn, *args):
    """Run ``fn(*args)`` under the profiler; its result and the run's :class:`_View`."""
    view = _View({})

    def profile(frame, event, arg):
        if event in ("call", "return"):
            view.event(frame, event, sys._getframe(1))

    sys.setprofile(profile)
    try:
        out = fn(*args)
    finally:
        sys.setprofile(None)
    return out, view


def summary(v: _View) -> dict:
    """The run's figures: stops, modules, entries per module, the worst and those over two."""
    per = Counter(v.entries)
    back = Counter(v.transfers)
    return {
        "stops": sum(v.edges.values()),
        "method_stops": v.method_stops,
        "modules": len(per),
        "entries": dict(per),
        "max_entries": max(per.values()),
        "over_two": sorted(m for m, n in per.items() if n > 2),
        "transfers": dict(back),
        "max_transfers": max(back.values()),
        "outside": v.outside,
    }


def _report(v: _View, n_edges: int, n_functions: int, sequence: bool) -> None:
    f = summary(v)
    per, back = f["entries"], f["transfers"]
    print(f"stops (calls into another workbench module): {f['stops']}")
    print(f"  of which into methods and properties of the data's classes: {f['method_stops']}")
    print(f"distinct stops: {len(v.functions)} caller -> callee functions, {len(v.edges)} pairs")
    print(f"distinct modules: {f['modules']}")
    print(f"module entries: {len(v.entries)} (re-entries: {len(v.entries) - len(per)})")
    print(
        f"max entries: {f['max_entries']}; modules entered more than twice: "
        f"{len(f['over_two'])} of {f['modules']}"
    )
    if f["outside"]:
        print(f"calls with no workbench caller below them (not entries): {f['outside']}")
    print(
        f"control transfers (entries and returns): {len(v.transfers)}, "
        f"worst module {f['max_transfers']}"
    )
    print("\nentries  transfers  module")
    for m, n in sorted(per.items(), key=lambda kv: (-kv[1], kv[0])):
        print(f"{n:7d}  {back.get(m, 0):9d}  {m}")
    if n_edges:
        print(f"\ncalls  caller -> callee module (the {n_edges} most frequent)")
        for (a, b), n in v.edges.most_common(n_edges):
            print(f"{n:5d}  {a} -> {b}")
    if n_functions:
        print(f"\ncalls  caller -> callee function (the {n_functions} most frequent)")
        for (a, b), n in v.functions.most_common(n_functions):
            print(f"{n:5d}  {a} -> {b}")
    if sequence:
        print("\nsequence of control transfers")
        for i, m in enumerate(v.transfers):
            print(f"{i:4d}  {m}")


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
    from workbench.solver.pipeline.solving import solve

    if args.with_load:
        res, view = trace(lambda: solve(load_model(args.model)))
    else:
        design = load_model(args.model)
        res, view = trace(solve, design)
    if not res.success:
        print(f"the solve failed: {res.message}", file=sys.stderr)
        return 1
    print(f"cold solve of {Path(args.model).name}{' (with load_model)' if args.with_load else ''}")
    _report(view, args.edges, args.functions, args.sequence)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
