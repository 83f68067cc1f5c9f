"""A task runner that owns long work: inversion, DSM and study in a separate worker process.

One :class:`TaskRunner` per browser session (never shared).  Its outputs -- ``status``,
``progress``, ``message``, ``result`` -- are constant parameters changed only inside it.  The
work runs in a separate process, so the server stays responsive; ``poll()`` (called by the UI
on a timer, or ``wait()`` headless) collects progress and results.  ``cancel()`` ends the
worker; a crashed or killed worker is noticed, reported and replaced on the next start.
The job travels as model-file text (no pickled objects of ours cross the boundary); the
worker's events come back on a pipe of their own, each a length-prefixed frame that the runner
reads without blocking for more than 50 ms (:class:`_Events`): a worker killed while it writes
its result leaves half a frame, which is dropped, never a read that waits for the rest.

Workers come from multiprocessing's fork server with the solver imported once
(:func:`worker_context`): a new worker starts in milliseconds instead of the second its
imports take (numpy, scipy, the solver), and ``workbench serve`` starts that server when it
starts (:func:`start_fork_server`), so a page's first run does not wait for it either.  What
a worker reads from the environment at run time (the redefinition store's folder) and the
working folder are the runner's at the moment it starts the worker, as with a spawned one;
the fork server is given the server's module path, and a worker that imported another copy
of ``workbench`` than the server's refuses every job, saying so.
"""

from __future__ import annotations

import fcntl
import multiprocessing as mp
import os
import pickle
import queue
import select
import struct
import sys
import threading
import time
import traceback

import param
from param.parameterized import edit_constant

from ..runs import RUN_KINDS, RunRecord
from ..store import ENV as STORE_ENV

__all__ = ["TaskRunner", "start_fork_server", "worker_context"]

# imported once, by the fork server, for every worker (what _worker_main and a run import)
PRELOAD = [
    "workbench.app.lifetime",
    "workbench.modelfile",
    "workbench.runs",
    "workbench.solver.inverse.redefinition",
    "workbench.solver.dsm.study",
    "workbench.store",
]
# what a worker reads from the environment after it started: passed as the runner sees it
WORKER_ENV = (STORE_ENV, "XDG_CACHE_HOME", "PYTHONPATH", "PYTHONSAFEPATH")


def worker_context():
    """The multiprocessing context of the workers: the fork server, with :data:`PRELOAD`
    imported in it (each worker is a fork of that single-threaded process, never of the
    server and its threads)."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ctx


_STARTING = threading.Lock()
_ORIGIN = os.path.realpath(sys.modules["workbench"].__file__)


def start_fork_server() -> None:
    """Start the workers' fork server now (again, if it ended); it imports :data:`PRELOAD`
    in the background.  It gets this process's module path: Python 3.11's fork server
    ignores the ``sys.path`` it is handed and, started with ``-c``, would look in its working
    folder first (a ``workbench/`` folder there would shadow the installed package), so it
    starts with ``PYTHONSAFEPATH=1`` and ``PYTHONPATH`` = this ``sys.path`` (each worker then
    gets the runner's own values back, :data:`WORKER_ENV`)."""
    from multiprocessing import forkserver

    worker_context()
    with _STARTING:
        saved = {name: os.environ.get(name) for name in ("PYTHONPATH", "PYTHONSAFEPATH")}
        os.environ["PYTHONSAFEPATH"] = "1"
        os.environ["PYTHONPATH"] = os.pathsep.join(os.path.abspath(p) for p in sys.path if p)
        try:
            forkserver.ensure_running()
        finally:
            for name, value in saved.items():
                if value is None:
                    os.environ.pop(name, None)
                else:
                    os.environ[name] = value


KINDS = tuple(
    RUN_KINDS
)  # robustness and sweep run serially in the worker; the CLI spreads them on Dask


_FRAME = struct.Struct("!Q")  # an event's length in bytes, before its pickle


class _Events:
    """The runner's end of the worker's event pipe: frames are collected as they arrive and
    an event is taken once its frame is whole; a read waits at most ``take``'s budget (the
    file descriptor is non-blocking), so neither a slow nor a killed writer can hold up the
    server."""

    def __init__(self, conn, pipe_size: int = 1 << 20):
        self.conn = conn
        os.set_blocking(conn.fileno(), False)
        try:  # a result in fewer pieces (Linux: up to /proc/sys/fs/pipe-max-size, 1 MiB)
            fcntl.fcntl(conn.fileno(), fcntl.F_SETPIPE_SZ, pipe_size)
        except (AttributeError, OSError):
            pass
        self._buf = bytearray()

    def _pending(self) -> bool:
        """Whether the buffer ends in a frame that is not whole yet."""
        if not self._buf:
            return False
        if len(self._buf) < _FRAME.size:
            return True
        start = 0
        while len(self._buf) - start >= _FRAME.size:
            (n,) = _FRAME.unpack_from(self._buf, start)
            if len(self._buf) - start < _FRAME.size + n:
                return True
            start += _FRAME.size + n
        return start < len(self._buf)

    def take(self, budget: float = 0.05) -> list:
        """The whole events written since the last call, oldest first.  While a frame is
        coming in, its rest is waited for up to ``budget`` seconds (a run's record is larger
        than the pipe: without the wait it would come one pipe-full per poll)."""
        fd = self.conn.fileno()
        deadline = time.monotonic() + budget
        eof = False
        while True:
            while True:
                try:
                    chunk = os.read(fd, 1 << 20)
                except (BlockingIOError, OSError):
                    break
                if not chunk:
                    eof = True  # every writer is gone: a half frame stays half
                    break
                self._buf += chunk
            left = deadline - time.monotonic()
            if eof or not self._pending() or left <= 0:
                break
            try:
                if not select.select([fd], [], [], left)[0]:
                    break
            except (OSError, ValueError):
                break
        out = []
        while len(self._buf) >= _FRAME.size:
            (n,) = _FRAME.unpack_from(self._buf)
            if len(self._buf) < _FRAME.size + n:
                break  # the rest of this frame is still on its way (or never comes)
            out.append(pickle.loads(bytes(self._buf[_FRAME.size : _FRAME.size + n])))
            del self._buf[: _FRAME.size + n]
        return out

    def close(self) -> None:
        self.conn.close()


def _frame_writer(conn):
    """The worker's end: ``put(event)`` writes the event's frame whole (blocking)."""
    fd = conn.fileno()

    def put(event) -> None:
        data = pickle.dumps(event, protocol=pickle.HIGHEST_PROTOCOL)
        view = memoryview(_FRAME.pack(len(data)) + data)
        while view:
            view = view[os.write(fd, view) :]

    return put


def _worker_main(jobs, events, env=None, origin=None) -> None:
    """Worker process: run jobs until told to stop; every outcome goes back as an event on
    the pipe ``events`` (a write-only connection).  ``env`` ({name: value or None}): the
    runner's, when it started this worker (its working folder is the runner's too);
    ``origin``: the runner's ``workbench/__init__.py``, which this worker must run too."""
    from workbench.app.lifetime import die_with_parent

    parent = mp.parent_process()
    # never outlive the server, even killed: the kernel's parent-death signal (from the
    # process that forked this one: the fork server, which ends when the server and its
    # workers have), and a watchdog on the server itself (its end of the pipe this worker
    # came through), which does not wait for a write to a pipe nobody reads
    die_with_parent(alive=parent.is_alive if parent is not None else None)
    put = _frame_writer(events)
    for name, value in (env or {}).items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    import workbench
    from workbench import blas

    blas.apply()  # a worker is an entry point: single-threaded BLAS for its runs

    if origin is not None and os.path.realpath(workbench.__file__ or "") != origin:
        refusal = (
            f"the worker imported workbench from {workbench.__file__}, the server runs "
            f"{origin}: not running another version's code"
        )
        while (job := jobs.get()) is not None:
            put((job[0], "error", refusal))
        return

    from workbench.modelfile import loads_model
    from workbench.runs import execute  # single-threaded BLAS for every run
    from workbench.solver.inverse.redefinition import RedefinitionCache
    from workbench.store import default_store

    # kept between jobs: a design seen is not solved again, an edited one starts warm; with
    # WORKBENCH_CACHE_DIR set, the cold results of earlier workers and runs are read too
    cache = default_store()
    cache = cache if cache is not None else RedefinitionCache()
    while True:
        try:
            job = jobs.get(timeout=1.0)
        except queue.Empty:
            if parent is not None and not parent.is_alive():
                return  # the server is gone (even killed): never outlive it
            continue
        if job is None:
            return
        job_id, model_text, kind, settings = job
        try:
            design = loads_model(model_text, "dashboard model")
            put((job_id, "progress", {"fraction": 0.05, "text": f"{kind} started"}))

            def callback(k, lam, cost, p, job_id=job_id, kind=kind):
                fraction, text = RUN_KINDS[kind].progress(k, lam, cost)
                put((job_id, "progress", {"fraction": fraction, "text": text}))

            def progress(event, job_id=job_id):  # the redefinition's starts and rounds (solve)
                put(
                    (
                        job_id,
                        "progress",
                        {"fraction": 0.05 + 0.9 * event["fraction"], "text": event["text"]},
                    )
                )

            record = execute(
                design, kind, settings, callback=callback, cache=cache, progress=progress
            )
            put((job_id, "done", record.as_dict()))  # plain values cross the pipe
        except Exception as exc:  # reported to the user, never raised into the server
            put((job_id, "error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}"))


def _death(code) -> str:
    """How the worker ended, for the user: killed by a signal, or exited with a code."""
    if code is not None and code < 0:
        import signal

        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"the worker process was killed ({name}); a new one starts with the next run"
    return f"the worker process died (exit code {code}); a new one starts with the next run"


class TaskRunner(param.Parameterized):
    """Runs one job at a time in its own worker process."""

    status = param.Selector(
        objects=["idle", "running", "done", "failed", "cancelled"], default="idle", constant=True
    )
    progress = param.Number(default=0.0, bounds=(0.0, 1.0), constant=True)
    message = param.String(default="", constant=True)
    kind = param.String(default="", constant=True)
    result = param.Parameter(
        default=None,
        constant=True,
        doc="the workbench.runs.RunRecord of the last job",
    )
    steps = param.List(default=[], constant=True, doc="progress events of the running job")

    def __init__(self, **params):
        super().__init__(**params)
        self._ctx = worker_context()
        self._proc = None
        self._jobs = None
        self._events = None
        self._job_id = 0

    # ------------------------------------------------------------------ worker
    def _ensure_worker(self) -> None:
        if self._proc is not None and self._proc.is_alive():
            return
        if self._events is not None:
            self._events.close()  # a dead worker's pipe, and any half frame in it
        start_fork_server()  # (a no-op while it runs)
        self._jobs = self._ctx.Queue()
        reader, writer = self._ctx.Pipe(duplex=False)
        env = {name: os.environ.get(name) for name in WORKER_ENV}
        self._proc = self._ctx.Process(
            target=_worker_main,
            args=(self._jobs, writer, env, _ORIGIN),
            daemon=True,
            name="feeder-worker",
        )
        self._proc.start()
        writer.close()  # the worker holds the write end
        self._events = _Events(reader)

    @property
    def worker_pid(self) -> int | None:
        return self._proc.pid if self._proc is not None and self._proc.is_alive() else None

    def _set(self, **values) -> None:
        with edit_constant(self):
            self.param.update(**values)

    # ------------------------------------------------------------------- jobs
    def start(self, model_text: str, kind: str, settings: dict | None = None) -> int:
        """Start ``kind`` on the model (TOML text); refused while a job runs."""
        if kind not in KINDS:
            raise ValueError(f"kind: one of {', '.join(KINDS)}, got {kind!r}")
        if self.status == "running":
            raise RuntimeError("a job is already running: wait for it or cancel it")
        self._ensure_worker()
        self._job_id += 1
        self._set(
            status="running",
            progress=0.0,
            message=f"{kind} queued",
            kind=kind,
            result=None,
            steps=[],
        )
        self._jobs.put((self._job_id, model_text, kind, dict(settings or {})))
        return self._job_id

    def poll(self) -> bool:
        """Collect the worker's events; True while the job is still running."""
        if self.status != "running":
            return False
        events = self._events.take()
        dead = self._proc is not None and not self._proc.is_alive()
        if dead:
            events += self._events.take()  # what it wrote before it ended
        for job_id, what, payload in events:
            if job_id != self._job_id:
                continue  # a cancelled job's late events
            if what == "progress":
                self._set(
                    progress=min(payload["fraction"], 0.99),
                    message=payload["text"],
                    steps=[*self.steps, payload],
                )
            elif what == "done":
                record = RunRecord.from_dict(payload)
                self._set(
                    status="done" if record.ok else "failed",
                    progress=1.0,
                    message=record.message,
                    result=record,
                )
                return False
            else:
                self._set(
                    status="failed", progress=1.0, message=payload.splitlines()[0], result=None
                )
                return False
        if dead:
            code = self._proc.exitcode
            self._proc = None
            self._set(status="failed", message=_death(code))
            return False
        return True

    def wait(self, timeout: float = 600.0, interval: float = 0.05) -> str:
        """Poll until the job ends (headless use); returns the final status."""
        end = time.monotonic() + timeout
        while self.poll():
            if time.monotonic() > end:
                raise TimeoutError(f"{self.kind} still running after {timeout} s")
            time.sleep(interval)
        return self.status

    def cancel(self) -> None:
        """Stop the running job by ending its worker (a fresh one serves the next run)."""
        if self.status != "running":
            return
        self._kill()
        self._set(status="cancelled", message=f"{self.kind} cancelled", progress=0.0)

    def _kill(self) -> None:
        if self._proc is not None:
            self._proc.terminate()
            self._proc.join(5)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join(5)
        self._proc = None

    def close(self) -> None:
        """End the worker (at session end)."""
        if self._proc is not None and self._proc.is_alive() and self.status != "running":
            self._jobs.put(None)
            self._proc.join(5)
        self._kill()
        if self._events is not None:
            self._events.close()
            self._events = None
