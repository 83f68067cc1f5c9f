"""The workbench's process policy: a computation in a forked child, read back through a pipe.

The solver (``workbench.solver``) stays pure: a solver function that can run independent
pieces side by side (the causal chain's alternatives, the study's two designs) takes an
optional ``spawn(fn, *args) -> Handle`` (``workbench.solver.pipeline.executor``: ``result()``,
``cancel()``, ``parent_idle()``); ``spawn=None`` runs inline.  This module provides the spawns
the entry points pass (the CLI, ``runs``, the dashboard's worker), whose handles implement that
protocol:

* ``fork_spawn`` runs ``fn(*args)`` in a forked child (``Forked``) when this process may fork
  (``can_fork``), else inline when its result is asked for;
* ``auto_spawn()`` is ``fork_spawn`` while a second core looks free (``free_core``), else None.

The child runs the same code on the same inputs with the same BLAS setting, so its answer is
the one this process would have computed; a child that dies or fails is replaced by the
computation in this process.  POSIX only; the standard library only (no I/O beyond the pipe).
"""

from __future__ import annotations

import mmap
import os
import pickle
import signal
import threading

__all__ = ["Forked", "auto_spawn", "can_fork", "fork_spawn", "free_core", "when_parent_idle"]

_PARENT_IDLE = None  # in a forked child: the flag its parent sets when it only waits


def can_fork() -> bool:
    """Whether a helper may be forked.

    POSIX, at least two cores, and the main thread (forking from another thread of a threaded
    program is unsafe).

    Returns
    -------
    bool
    """
    return (
        hasattr(os, "fork")
        and (os.cpu_count() or 1) >= 2
        and threading.current_thread() is threading.main_thread()
    )


def free_core() -> bool:
    """Whether a second core looks free.

    The 1-minute load average (this process, busy, counts about 1) is below the core count minus
    one half.  A helper on a busy machine only slows both down (two processes on two loaded
    cores spin against each other).

    Returns
    -------
    bool
    """
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        return False
    return load < (os.cpu_count() or 1) - 0.5


def _die_with_parent(parent: int) -> None:
    """In a forked child: the kernel kills it when its parent dies (Linux PR_SET_PDEATHSIG), so
    a killed worker never leaves a helper computing for nobody."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent died before the signal was set
        os._exit(1)


class Forked:
    """``fn(*args)`` in a forked child; ``result()`` reads its pickled answer.

    The child closes its copy of the read end at once, so when this process dies its write
    fails and it exits; it leaves with ``os._exit`` (no cleanup of state shared with this
    process).  ``result()`` always reaps the child and returns None when it died or failed
    (the caller then computes the answer itself); ``cancel()`` kills and reaps it.
    """

    def __init__(self, fn, *args):
        global _PARENT_IDLE
        r, w = os.pipe()
        parent = os.getpid()
        self.idle = mmap.mmap(-1, 1)  # shared with the child: 1 once this process waits
        pid = os.fork()
        if pid == 0:  # the child
            code = 0
            try:
                os.close(r)
                _PARENT_IDLE = self.idle
                _die_with_parent(parent)
                data = pickle.dumps(fn(*args), protocol=pickle.HIGHEST_PROTOCOL)
                with os.fdopen(w, "wb") as fh:
                    fh.write(data)
            except BaseException:  # noqa: BLE001 - nothing may escape a forked child
                code = 1
            finally:
                os._exit(code)
        os.close(w)
        self.pid, self.fd = pid, r

    def result(self):
        try:
            with os.fdopen(self.fd, "rb") as fh:
                data = fh.read()
        finally:
            _, status = os.waitpid(self.pid, 0)
        if not data or status != 0:
            return None
        return pickle.loads(data)

    def parent_idle(self) -> None:
        """Tell the child that this process only waits for it now (``when_parent_idle``)."""
        self.idle[0] = 1

    def cancel(self) -> None:
        try:
            os.kill(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.close(self.fd)
        os.waitpid(self.pid, 0)


class _ForkHandle:
    """``fn(*args)`` running in a forked child; ``result()`` its answer, or, when the child
    died or failed, ``fn(*args)`` computed here (so an exception is raised here, as inline)."""

    def __init__(self, fn, args):
        self.fn, self.args = fn, args
        self.child = Forked(_answer, fn, *args)

    def result(self):
        got = self.child.result()
        if got is None:  # died (killed, out of memory) or failed: compute it here
            return self.fn(*self.args)
        return got[0]

    def parent_idle(self) -> None:
        self.child.parent_idle()

    def cancel(self) -> None:
        self.child.cancel()


class _InlineHandle:
    """``fn(*args)`` computed in this process when its result is asked for."""

    def __init__(self, fn, args):
        self.fn, self.args = fn, args

    def result(self):
        return self.fn(*self.args)

    def cancel(self) -> None:
        pass  # nothing runs before result()

    def parent_idle(self) -> None:
        pass  # nothing waits for this process


def _answer(fn, *args):
    """In the child: the answer wrapped, so that a None answer is told from a failure."""
    return (fn(*args),)


def fork_spawn(fn, *args):
    """The solver's ``spawn`` convention on a forked child.

    Parameters
    ----------
    fn : callable
        The computation; its answer must pickle.
    *args
        Its arguments (the child gets them by the fork, not by pickling).

    Returns
    -------
    Handle
        ``handle.result()`` returns ``fn(*args)``, from the child, or computed in this process
        when the child died or failed, or when this process may not fork (``can_fork``);
        ``handle.cancel()`` kills and reaps the child.  A child's side effects stay in the
        child; computed here, they happen here.
    """
    if can_fork():
        return _ForkHandle(fn, args)
    return _InlineHandle(fn, args)


class _DeferredHandle:
    """``fn(*args)`` forked as soon as this (forked) process's parent only waits: at once when
    it does already, else at a later ``poke()``; computed here when its result is asked for
    before that (``pending``: not started)."""

    def __init__(self, fn, args):
        self.fn, self.args = fn, args
        self.child = None
        self.poke()

    @property
    def pending(self) -> bool:
        return self.child is None

    def poke(self) -> bool:
        """Fork the child now if the parent has become idle; whether it runs."""
        if self.child is None and _PARENT_IDLE is not None and _PARENT_IDLE[0] == 1:
            if can_fork():
                self.child = _ForkHandle(self.fn, self.args)
        return self.child is not None

    def result(self):
        if self.child is not None:
            return self.child.result()
        return self.fn(*self.args)

    def cancel(self) -> None:
        if self.child is not None:
            self.child.cancel()

    def parent_idle(self) -> None:
        if self.child is not None:
            self.child.parent_idle()


def when_parent_idle(fn, *args):
    """A spawn for the work of a forked child (``Forked``): ``fork_spawn`` once its parent has
    said it only waits (``handle.parent_idle()``: its core is free), else inline.

    A study's modified design is solved in a helper while the study's process solves the
    original; once that process only waits, the helper's own pieces (the causal chain's
    alternatives) may run two at a time (the same numbers as one at a time).  In a forked
    child the handle forks at once when the parent is idle already, else at a later
    ``poke()``; asked for its result before, it computes it inline.
    """
    if _PARENT_IDLE is not None:
        return _DeferredHandle(fn, args)
    return _InlineHandle(fn, args)


def auto_spawn():
    """The spawn for a lone solve: ``fork_spawn`` while a second core looks free.

    Returns
    -------
    callable or None
        ``fork_spawn`` when this process may fork (``can_fork``) and a core looks free
        (``free_core``), else None (inline).
    """
    return fork_spawn if can_fork() and free_core() else None
