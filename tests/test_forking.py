"""workbench/forking.py: the forked helper and the solver's ``spawn`` convention on it."""

import os

import pytest

from workbench.forking import Forked, can_fork, fork_spawn


def test_forks_only_from_the_main_thread():
    """Forking from a thread of a threaded program is unsafe: there ``fork_spawn`` runs
    inline; from the main thread of a machine with two cores it forks."""
    import threading

    got = []
    th = threading.Thread(target=lambda: got.append(can_fork()))
    th.start()
    th.join()
    assert got == [False]
    assert can_fork() == ((os.cpu_count() or 1) >= 2)
    assert Forked(sum, [1, 2]).result() == 3
    assert Forked(lambda: os._exit(3)).result() is None  # a child that dies answers None


def test_fork_spawn_keeps_the_spawn_convention():
    """``handle.result()`` is ``fn(*args)``: a None answer stays None, an exception is raised
    in this process (the child fails, the computation here raises it), in and out of a fork."""
    assert fork_spawn(sum, [1, 2]).result() == 3
    assert fork_spawn(lambda: None).result() is None

    def boom(x):
        raise ValueError(f"bad {x}")

    with pytest.raises(ValueError, match="bad 7"):
        fork_spawn(boom, 7).result()


_PARENT = os.getpid()
_HERE = []


_REAL_HALF = None


def _dying_half(design, methods=(), limit=None, cache=None, starts=None):
    """Stands in for the study's halves: dies in a child, works in the test's process."""
    if os.getpid() != _PARENT:
        os._exit(9)
    _HERE.append(design)
    return _REAL_HALF(design, methods, limit, cache=cache, starts=starts)


def test_a_dead_helper_falls_back_to_this_process(paper_design, monkeypatch, shared_store):
    """The forked helper dies before answering: the modified design is solved here instead."""
    from workbench.solver.dsm import study as study_mod

    global _REAL_HALF
    _REAL_HALF = study_mod._half
    monkeypatch.setattr(study_mod, "_half", _dying_half)
    st = study_mod.run_study(
        paper_design, methods=("causal", "optimal"), spawn=fork_spawn, cache=shared_store
    )
    assert st.success and st.table2 and st.tables["optimal"]
    # both halves solved here: the original, then the modified after the helper died
    assert [d is paper_design for d in _HERE] == [True, False]
    assert _HERE[1] == st.dsm.design


def test_a_forked_helper_dies_with_its_parent(tmp_path):
    """A process that forks a study helper is SIGKILLed: the helper goes too (the kernel's
    parent-death signal), instead of computing for nobody."""
    import signal
    import subprocess
    import sys
    import time

    pidfile = tmp_path / "helper.pid"
    code = (
        "import os, time\n"
        "from workbench.forking import Forked\n"
        "def work():\n"
        f"    open({str(pidfile)!r}, 'w').write(str(os.getpid()))\n"
        "    time.sleep(60)\n"
        "h = Forked(work)\n"
        "time.sleep(60)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", code])
    try:
        for _ in range(200):
            if pidfile.exists() and pidfile.read_text():
                break
            time.sleep(0.05)
        child = int(pidfile.read_text())
        os.kill(child, 0)  # alive
        parent.send_signal(signal.SIGKILL)
        parent.wait(10)
        for _ in range(100):
            try:
                os.kill(child, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            os.kill(child, signal.SIGKILL)
            raise AssertionError("the helper outlived its parent")
    finally:
        if parent.poll() is None:
            parent.kill()


def _waits_for_a_free_core(asked_fd, go_fd):
    """In a forked child: a helper asked for before the parent is idle waits (pending), is
    forked at the first poke after the parent's ``parent_idle()``, and answers from its own
    process; once the parent is idle, a new helper forks at once."""
    import time

    from workbench.forking import when_parent_idle

    me = os.getpid()
    h = when_parent_idle(os.getpid)
    first = h.pending
    os.write(asked_fd, b"x")  # the parent says it is idle only after this
    os.read(go_fd, 1)
    for _ in range(500):
        if h.poke():
            break
        time.sleep(0.01)
    other = h.result()
    later = when_parent_idle(os.getpid)
    later_pending = later.pending
    later.result()  # (reaps that child)
    return first, h.pending, other != me, later_pending


def test_a_helper_waits_for_its_parent_to_be_idle_then_forks():
    from workbench.forking import _InlineHandle, when_parent_idle

    if not can_fork():
        pytest.skip("one core: no helper is forked")
    assert isinstance(when_parent_idle(sum, [1]), _InlineHandle)  # not in a forked child
    asked_r, asked_w = os.pipe()
    go_r, go_w = os.pipe()
    try:
        child = Forked(_waits_for_a_free_core, asked_w, go_r)
        assert os.read(asked_r, 1) == b"x"  # the child has asked while this process "computes"
        child.parent_idle()
        os.write(go_w, b"x")
        pending_first, pending_after, forked, pending_later = child.result()
    finally:
        for fd in (asked_r, asked_w, go_r, go_w):
            os.close(fd)
    assert pending_first and not pending_after and forked
    assert not pending_later


def test_the_spawns_handles_are_the_solvers_handle():
    """``fork_spawn``'s handles (forked, or inline when this process may not fork),
    ``when_parent_idle``'s and ``Forked`` implement the solver's executor protocol."""
    import threading

    from workbench.forking import when_parent_idle
    from workbench.solver.pipeline.executor import Handle

    forked = fork_spawn(sum, [1, 2])
    deferred = when_parent_idle(sum, [3])  # not in a forked child: inline
    raw = Forked(sum, [4])
    got = []
    th = threading.Thread(target=lambda: got.append(fork_spawn(sum, [5])))  # may not fork here
    th.start()
    th.join()
    handles = [forked, deferred, raw, got[0]]
    assert all(isinstance(h, Handle) for h in handles)
    for h in (deferred, got[0]):
        h.parent_idle()  # nothing waits: a no-op
    assert [h.result() for h in handles] == [3, 3, 4, 5]


def test_cancelling_a_forked_handle_kills_and_reaps_its_child():
    import time

    if not can_fork():
        pytest.skip("one core: no helper is forked")
    h = fork_spawn(time.sleep, 60)
    pid = h.child.pid
    os.kill(pid, 0)  # running
    t0 = time.perf_counter()
    h.cancel()
    assert time.perf_counter() - t0 < 5
    with pytest.raises(ChildProcessError):  # reaped: no zombie left to wait for
        os.waitpid(pid, os.WNOHANG)
