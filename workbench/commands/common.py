"""What every subcommand shares: the exit code, the session record, the cluster options."""

from __future__ import annotations

import contextlib
from pathlib import Path

from ..modelfile import ModelFileError
from ..parsing import CliError
from ..sessions import SessionError
from ..solver.model.schema import DesignError

EXIT_BAD_INPUT = 2


def record_run(args, kind, design, result, settings=None) -> None:
    """Append the run ``kind`` (``result`` computed on the prepared ``design`` with
    ``settings``, ``runs.make_record``) to the session ``args.session`` (created from the
    model file if new)."""
    if getattr(args, "session", None) is None:
        return
    from ..runs import make_record
    from ..sessions import append_run

    text = Path(args.model).read_text(encoding="utf-8")
    record = make_record(kind, design, result, settings)
    # under the session's OS lock: re-read, append, save (concurrent runs into one session all land)
    run, sess = append_run(args.sessions_root, args.session, text, str(args.model), record)
    print(f"saved as {run.id} in session {sess.name} (revision {sess.revision})")


def check_session_arg(args) -> None:
    """``--session NAME`` is checked before any work: an empty or malformed name is refused."""
    if getattr(args, "session", None) is not None:
        from ..sessions import check_name, session_path

        check_name(args.session)
        session_path(args.sessions_root, args.session)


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
    from ..distributed import check_scheduler_address, local_security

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
    from ..distributed import cluster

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
