"""The task runner: a real worker process; run, progress, cancel, a killed worker, isolation."""

import os
import signal
import time
from pathlib import Path

import pytest

from workbench.app.runner import TaskRunner

pytestmark = pytest.mark.slow  # see pyproject: `pytest -m "not slow"`

TEXT = (Path(__file__).resolve().parents[2] / "models" / "paper-feeder.toml").read_text()


@pytest.fixture
def runner():
    r = TaskRunner()
    yield r
    r.close()


def test_dsm_runs_in_a_worker_with_progress(runner):
    runner.start(TEXT, "dsm")
    assert runner.status == "running"
    assert runner.wait(120) == "done", runner.message
    rec = runner.result
    summary, arrays = rec.summary, rec.arrays
    assert (
        rec.kind == "dsm"
        and rec.ok
        and summary["dsm"]["cost_final"] < summary["dsm"]["cost_initial"]
    )
    assert arrays["p"].shape == (14,)
    steps = [s for s in runner.steps if "homotopy step" in s["text"]]
    assert len(steps) == 11 and runner.progress == 1.0
    assert runner.worker_pid is not None and runner.worker_pid != os.getpid()


def test_outputs_are_read_only(runner):
    with pytest.raises(TypeError):
        runner.status = "done"


def test_a_study_runs_in_the_worker_with_its_forked_helper_and_leaves_no_process(runner):
    """The study solves the modified design in a helper forked from the (daemon) worker."""
    runner.start(TEXT, "study")
    assert runner.wait(120) == "done", runner.message
    summary = runner.result.summary
    assert runner.result.ok and summary["table2"] and summary["modified"]["success"]
    pid = runner.worker_pid
    children = open(f"/proc/{pid}/task/{pid}/children").read().split()
    assert children == []


def test_a_second_start_while_running_is_refused_and_cancel_works(runner):
    runner.start(TEXT, "study")
    with pytest.raises(RuntimeError, match="already running"):
        runner.start(TEXT, "dsm")
    pid = runner.worker_pid
    runner.cancel()
    assert runner.status == "cancelled" and runner.worker_pid is None
    runner.start(TEXT, "dsm")
    assert runner.wait(120) == "done" and runner.worker_pid != pid


def test_a_killed_worker_is_reported_and_replaced(runner, no_store):
    # killed in the middle of a study (searched cold: no store; a worker that starts at once
    # could finish a study read from the store within a fixed wait)
    runner.start(TEXT, "study")
    while runner.poll() and not runner.steps:  # the worker has started the study
        time.sleep(0.01)
    os.kill(runner.worker_pid, signal.SIGKILL)
    assert runner.wait(60) == "failed"
    assert "worker process was killed (SIGKILL)" in runner.message
    runner.start(TEXT, "dsm")
    assert runner.wait(120) == "done"


def test_a_bad_model_fails_in_the_worker_without_killing_it(runner):
    runner.start(TEXT.replace("mass = 23.0           # m_a1 [kg]", "mass = -1.0"), "solve")
    assert runner.wait(60) == "failed" and "actuators.a1.mass" in runner.message
    pid = runner.worker_pid
    runner.start(TEXT, "dsm")
    assert runner.wait(120) == "done" and runner.worker_pid == pid


def test_two_runners_never_share_a_worker():
    a, b = TaskRunner(), TaskRunner()
    try:
        a.start(TEXT, "dsm")
        b.start(TEXT, "dsm")
        assert a.worker_pid != b.worker_pid
        assert a.wait(120) == "done" and b.wait(120) == "done"
        assert a.result.summary["dsm"]["cost_final"] == b.result.summary["dsm"]["cost_final"]
    finally:
        a.close()
        b.close()


def test_the_worker_never_outlives_its_parent(tmp_path):
    """A killed parent (a server that died) takes its idle worker with it."""
    import subprocess
    import sys

    code = (
        "import sys, time\n"
        "from workbench.app.runner import TaskRunner\n"
        "r = TaskRunner(); r._ensure_worker(); print(r._proc.pid, flush=True); time.sleep(60)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    pid = int(parent.stdout.readline())
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait(10)
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.2)
    os.kill(pid, signal.SIGKILL)
    pytest.fail("the worker outlived its killed parent")


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie waiting for its reaper counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_cancelling_a_study_leaves_no_helper_behind(runner, no_store):
    """Cancel kills the worker while the study's forked helper solves the modified design;
    the helper must end (its answer's pipe is closed), not wait forever on it."""
    runner.start(TEXT, "study")
    pid = runner.worker_pid
    helpers, deadline = [], time.time() + 30
    while time.time() < deadline and not helpers:
        try:
            helpers = [int(c) for c in open(f"/proc/{pid}/task/{pid}/children").read().split()]
        except OSError:
            pass
        time.sleep(0.01)
    assert helpers, "the study never forked its helper"
    runner.cancel()
    deadline = time.time() + 30
    while time.time() < deadline and any(_alive(h) for h in helpers):
        time.sleep(0.1)
    assert not any(_alive(h) for h in helpers)


def test_workers_come_from_the_fork_server_with_the_runners_environment_and_folder(
    tmp_path, monkeypatch
):
    """A worker is forked from the fork server (the solver imported once), yet reads the
    redefinition store's folder and the working folder the runner had when it started the
    worker, as a spawned worker would: a relative store folder set after the fork server
    started ends up under the folder the runner was in."""
    from multiprocessing import forkserver

    from workbench.modelfile import dumps_model
    from workbench.solver.model.family import random_feeder
    from workbench.store import ENV

    first = TaskRunner()
    try:
        first._ensure_worker()  # the fork server runs, with this process's environment
        server_pid = forkserver._forkserver._forkserver_pid
        assert server_pid is not None
    finally:
        first.close()
    d = random_feeder(1, elements=(4, 4), actuators=(2, 2))
    d = d
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv(ENV, "store-here")
    r = TaskRunner()
    try:
        r.start(dumps_model(d), "solve")
        with open(f"/proc/{r.worker_pid}/stat") as fh:
            ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
        assert ppid == server_pid  # forked by the fork server, not by this process
        assert r.wait(120) == "done", r.message
    finally:
        r.close()
    kept = list((tmp_path / "store-here").glob("*.redef"))
    assert len(kept) == 1, sorted(p.name for p in tmp_path.rglob("*"))


def test_the_worker_events_are_read_without_ever_blocking():
    """The runner's end of the event pipe: an event is taken once its frame is whole, a big
    one written while the runner reads, a record larger than the pipe in one call, and half a
    frame (a worker killed while it wrote its result) never makes the read wait for the rest
    (with a blocking read, the server's poll hung there: seen with a worker killed while it
    sent a study's record)."""
    import multiprocessing as mp
    import pickle
    import threading

    import numpy as np

    from workbench.app.runner import _FRAME, _Events, _frame_writer

    reader, writer = mp.Pipe(duplex=False)
    events, put = _Events(reader), _frame_writer(writer)
    big = (1, "done", {"z": np.arange(2_000_000, dtype=float)})  # 16 MB: many pipe-fulls
    t = threading.Thread(target=put, args=(big,))
    t.start()
    got, deadline = [], time.monotonic() + 30
    while not got and time.monotonic() < deadline:
        got = events.take()  # returns at once, whole or not
    t.join(10)
    assert len(got) == 1 and np.array_equal(got[0][2]["z"], big[2]["z"])
    # a run's record (a study's: megabytes) comes whole in one call, not a pipe-full a poll
    record = (4, "done", {"z": np.arange(500_000, dtype=float)})
    t = threading.Thread(target=put, args=(record,))
    t.start()
    time.sleep(0.05)  # the writer has filled the pipe and waits for it to drain
    got = events.take(budget=10.0)
    t.join(10)
    assert len(got) == 1 and np.array_equal(got[0][2]["z"], record[2]["z"])
    put((2, "progress", {"text": "a"}))
    data = pickle.dumps((3, "done", {"x": 1.0}))
    frame = _FRAME.pack(len(data)) + data
    os.write(writer.fileno(), frame[: len(frame) // 2])  # the writer dies here
    t0 = time.monotonic()
    assert events.take() == [(2, "progress", {"text": "a"})]
    assert events.take() == []
    assert time.monotonic() - t0 < 5.0  # two 50 ms waits, not a read that blocks for ever
    os.write(writer.fileno(), frame[len(frame) // 2 :])  # (or the rest arrives)
    assert events.take() == [(3, "done", {"x": 1.0})]
    writer.close()
    assert events.take() == []  # the writer gone: nothing, and no error
    events.close()


DECOY = r"""
import sys
from dataclasses import replace
from workbench.app.runner import TaskRunner, start_fork_server
from workbench.modelfile import dumps_model
from workbench.solver.model.family import random_feeder

if __name__ == "__main__":
    start_fork_server()  # as `workbench serve` does, from a folder with a decoy workbench/
    d = random_feeder(1, elements=(4, 4), actuators=(2, 2))
    r = TaskRunner()
    r.start(dumps_model(d), "solve")
    print(r.wait(120), r.message, flush=True)
    r.close()
"""


def test_a_workbench_folder_where_the_server_starts_does_not_shadow_the_workers_code(tmp_path):
    """Python 3.11's fork server ignores the server's module path and, started with -c, looks
    in its working folder first: a ``workbench/`` there was what the workers imported (an
    older copy ran old code; an empty folder left them without the package's set-up).  The
    fork server gets the server's path, and a worker that still finds other code refuses."""
    import subprocess
    import sys

    (tmp_path / "workbench").mkdir()
    (tmp_path / "workbench" / "__init__.py").write_text(  # imports fine, and says it did
        "import os\nopen(os.path.join(os.path.dirname(__file__), 'imported'), 'w').close()\n"
    )
    script = tmp_path / "run" / "server.py"  # its own folder first on the path, not the cwd
    script.parent.mkdir()
    script.write_text(DECOY)
    out = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=180
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("done"), (out.stdout, out.stderr[-2000:])
    assert not (tmp_path / "workbench" / "imported").exists()  # nobody imported the decoy


REFUSING = r"""
import multiprocessing as mp
from workbench.app.runner import _Events, _worker_main

if __name__ == "__main__":
    jobs = mp.Queue()
    reader, writer = mp.Pipe(duplex=False)
    jobs.put((7, "", "solve", {}))
    jobs.put(None)
    _worker_main(jobs, writer, None, "/elsewhere/workbench/__init__.py")
    print(_Events(reader).take(), flush=True)
"""


def test_a_worker_that_runs_other_code_than_the_server_refuses_every_job(tmp_path):
    import subprocess
    import sys

    script = tmp_path / "refusing.py"
    script.write_text(REFUSING)
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("[(7, 'error', ") and len(out.stdout.splitlines()) == 1
    assert "the worker imported workbench from " in out.stdout, out.stdout
    assert "the server runs /elsewhere/workbench/__init__.py" in out.stdout


def test_robustness_and_sweep_runs_are_cancellable_and_a_refusal_stays():
    """Issue 31, item 4: every job kind has the same run state: while a robustness or sweep
    runs, every run button is off and Cancel on; a refused click says why, and the message
    outlives the job's progress updates until the next action."""
    from workbench.app.dashboard import DashboardSession

    root = Path(__file__).resolve().parents[2]
    d = DashboardSession(root / "models" / "paper-feeder.toml", root / "sessions")
    try:
        for start, kind in ((d.run_robustness, "robustness"), (d.run_sweep, "sweep")):
            d.run_panel.rb_samples.value = 5000
            d.run_panel.sw_vary.value = "frequency=30:40:40"
            start()
            assert d.runner.status == "running" and d.runner.kind == kind
            assert all(b.disabled for b in d.run_panel.job_buttons.values()), kind
            assert not d.run_panel.cancel_btn.disabled
            d.run("study")  # refused: one job at a time
            assert d.runner.kind == kind and d.run_panel.notice.visible
            refusal = d.run_panel.notice.object
            assert f"A {kind} is running" in refusal
            end = time.monotonic() + 1.2  # the status line is rewritten twice a second
            while time.monotonic() < end:
                d.poll()
                time.sleep(0.05)
            assert d.run_panel.notice.visible and d.run_panel.notice.object == refusal
            assert d.runner.status == "running"
            d.cancel()
            assert d.runner.status == "cancelled" and not d.run_panel.notice.visible
            assert not any(b.disabled for b in d.run_panel.job_buttons.values())
            assert d.run_panel.cancel_btn.disabled
    finally:
        d.close()
