"""Command line: the parser of ``workbench model | solve ...`` and its entry point (SPEC §7).

Every command exits 0 on success and 2 with a one-line reason on bad input.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from . import blas
from .atomic import OutputPathError, check_output_path, write_json_atomic
from .commands.common import EXIT_BAD_INPUT, check_session_arg
from .commands.export import cmd_export_forces
from .commands.robustness import cmd_robustness
from .commands.serve import cmd_record, cmd_serve, cmd_view
from .commands.sessions import cmd_replay, cmd_sessions
from .commands.solve import cmd_model, cmd_solve
from .commands.study import cmd_dsm, cmd_study, cmd_tradeoff
from .commands.sweep import cmd_sweep
from .modelfile import ModelFileError
from .parsing import CliError
from .runs import METHODS
from .sessions import USER_SESSIONS, SessionError
from .solver.model.schema import DesignError

__all__ = ["build_parser", "main"]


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
            default=USER_SESSIONS,
            help="sessions folder (default: user-sessions, where the dashboard saves)",
        )
    return [rb, sw]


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
            default=USER_SESSIONS,
            help="sessions folder (default: user-sessions, where the dashboard saves)",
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


#: argparse ``dest`` -> the budget's name of a command-line number (solver/model/budget.CLI_LIMITS)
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
    blas.apply()  # the process policy, for this process and the ones it starts (workbench/blas.py)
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
