"""Children never outlive the server.

Two mechanisms, both in the child:

* ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (Linux, via ctypes): the kernel kills the child the
  moment its parent dies, even by SIGKILL.  It survives ``execve``, so a viewer binary started
  with :func:`preexec_die_with_parent` has it too.  (It fires when the parent *thread* that
  started the child ends: the dashboard starts its children from the server's main thread.)
* a watchdog thread (:func:`watch_parent`, for our own Python children on any platform):
  polls ``os.getppid()`` and ends the process when it changes (the parent is gone), and,
  for a child that was forked by another process than the one it serves (the dashboard's
  workers come from multiprocessing's fork server), whether that one is still alive.

Nothing here kills by name: a child only ever ends itself.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading

__all__ = ["set_parent_death_signal", "preexec_die_with_parent", "watch_parent", "die_with_parent"]

PR_SET_PDEATHSIG = 1


def set_parent_death_signal(sig: int = signal.SIGKILL) -> bool:
    """Ask the kernel to send ``sig`` to this process when its parent dies (Linux only)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def preexec_die_with_parent() -> None:
    """``subprocess.Popen(preexec_fn=...)``: the child (and what it execs) dies with us."""
    set_parent_death_signal(signal.SIGKILL)


def watch_parent(parent_pid: int, interval: float = 0.5, alive=None) -> threading.Thread:
    """A daemon thread that ends this process (``os._exit``) once ``parent_pid`` is no longer
    its parent, or once ``alive()`` (when given) is False; never blocks on queues or pipes
    that only this process still holds."""

    def run():
        while True:
            if os.getppid() != parent_pid or (alive is not None and not alive()):
                os._exit(0)
            threading.Event().wait(interval)

    t = threading.Thread(target=run, name="parent-watchdog", daemon=True)
    t.start()
    return t


def die_with_parent(parent_pid: int | None = None, alive=None) -> None:
    """Both mechanisms, for a Python child: call it first thing in the child.  ``alive``:
    whether the process this child serves still runs, when that is not its parent (a
    multiprocessing child's ``parent_process().is_alive``)."""
    parent_pid = os.getppid() if parent_pid is None else parent_pid
    set_parent_death_signal(signal.SIGKILL)
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(0)
    if alive is not None and not alive():
        os._exit(0)
    watch_parent(parent_pid, alive=alive)
