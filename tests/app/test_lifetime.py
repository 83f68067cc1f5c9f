"""Issue 16, processes: no child outlives a server killed with SIGKILL (the worker in the
middle of a job, the fork server it came from, the multiprocessing resource tracker, the rerun
viewer), and the dashboard is never served off loopback without a password."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # see pyproject: `pytest -m "not slow"`

ROOT = Path(__file__).resolve().parents[2]
ENV = {
    **os.environ,
    "PYTHONPATH": str(ROOT),
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie waiting for its reaper counts as gone)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _gone_within(pids, seconds=10.0) -> list:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.1)
    return [p for p in pids if _alive(p)]


def _cleanup(pids):
    for p in pids:  # only processes this test started (through its own parent)
        if _alive(p):
            os.kill(p, signal.SIGKILL)


SERVER = r"""
import json, sys, time
from multiprocessing import resource_tracker
from workbench.app.runner import TaskRunner
text = open(sys.argv[1]).read()
r = TaskRunner()
r.start(text, "solve")
while r.poll() and not r.steps:  # the worker has the job and has started it
    time.sleep(0.02)
from multiprocessing import forkserver
tracker = resource_tracker._resource_tracker._pid
fork_server = forkserver._forkserver._forkserver_pid  # the workers' fork server
print(json.dumps({"worker": r.worker_pid, "tracker": tracker, "fork_server": fork_server,
                  "status": r.status}), flush=True)
time.sleep(600)
"""


def test_a_server_killed_during_a_job_takes_its_worker_and_the_resource_tracker(tmp_path):
    text = (
        (ROOT / "models" / "paper-feeder.toml")
        .read_text()
        .replace("duration = 0.3 ", "duration = 1.0 ")
    )
    model = tmp_path / "m.toml"
    model.write_text(text)
    server = subprocess.Popen(
        [sys.executable, "-c", SERVER, str(model)], stdout=subprocess.PIPE, text=True, env=ENV
    )
    info = json.loads(server.stdout.readline())
    pids = [info["worker"], info["tracker"], info["fork_server"]]
    try:
        assert info["status"] == "running" and all(_alive(p) for p in pids)
        os.kill(server.pid, signal.SIGKILL)
        server.wait(10)
        assert _gone_within(pids) == [], "a child outlived the killed server"
    finally:
        _cleanup(pids)


WATCHED = r"""
import os, subprocess, sys
code = ("import os, time, sys\nfrom workbench.app.lifetime import watch_parent\n"
        "watch_parent(os.getppid())\nprint(os.getpid(), flush=True)\ntime.sleep(600)\n")
child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
print(child.stdout.readline().strip(), flush=True)
import time; time.sleep(600)
"""


def test_the_watchdog_alone_ends_a_child_whose_parent_was_killed():
    """Without the parent-death signal (not Linux, or a parent thread that ended), the
    watchdog thread still notices the parent is gone."""
    parent = subprocess.Popen(
        [sys.executable, "-c", WATCHED], stdout=subprocess.PIPE, text=True, env=ENV
    )
    pid = int(parent.stdout.readline())
    try:
        assert _alive(pid)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(10)
        assert _gone_within([pid]) == []
    finally:
        _cleanup([pid])


VIEWER = r"""
import json, sys, time
import numpy as np
from workbench.app.recording import write_recording
from workbench.app.rerun_viewer import RerunViewer
t = np.linspace(0, 0.1, 50)
rrd = write_recording(sys.argv[1], {"f/f1": (t, np.sin(300 * t))})
v = RerunViewer()
v.start(rrd)
print(json.dumps({"pid": v.proc.pid, "web": v.web_port, "grpc": v.grpc_port}), flush=True)
time.sleep(600)
"""


def _port_open(port) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.3):
            return True
    except OSError:
        return False


def _group(pgid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                out.append(int(d))
    return out


def test_a_killed_server_takes_its_rerun_viewer(tmp_path):
    parent = subprocess.Popen(
        [sys.executable, "-c", VIEWER, str(tmp_path / "v.rrd")],
        stdout=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    info = json.loads(parent.stdout.readline())
    members = _group(info["pid"])  # the viewer runs in its own process group
    try:
        assert info["pid"] in members and _port_open(info["web"])
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(10)
        assert _gone_within(members) == [] and _group(info["pid"]) == []
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and (_port_open(info["web"]) or _port_open(info["grpc"])):
            time.sleep(0.1)
        assert not _port_open(info["web"]) and not _port_open(info["grpc"])
    finally:
        _cleanup(members)


# ------------------------------------------------------------------- serve auth
def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("address", ["0.0.0.0", "::", "192.0.2.1"])
def test_serve_off_loopback_without_a_password_is_refused(address):
    env = {k: v for k, v in ENV.items() if k != "WORKBENCH_PASSWORD"}
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "workbench",
            "serve",
            "--address",
            address,
            "--port",
            str(_free_port()),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
        cwd=ROOT,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert (
        len(r.stderr.strip().splitlines()) == 1
        and "password" in r.stderr
        and "loopback" in r.stderr
    )


def test_serve_with_a_password_asks_for_it_before_the_page(tmp_path):
    port = _free_port()
    pw = tmp_path / "pw"
    pw.write_text("correct horse battery\n")
    os.chmod(pw, 0o600)
    server = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "workbench",
            "serve",
            "--port",
            str(port),
            "--password-file",
            str(pw),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        cwd=ROOT,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not _port_open(port):
            assert server.poll() is None, server.stderr.read()
            time.sleep(0.2)

        class NoRedirect(urllib.request.HTTPRedirectHandler):
            def redirect_request(self, *a, **k):
                return None

        opener = urllib.request.build_opener(NoRedirect)
        with pytest.raises(urllib.error.HTTPError) as exc:
            opener.open(f"http://127.0.0.1:{port}/", timeout=20)
        assert exc.value.code in (302, 303) and "login" in exc.value.headers["Location"]
        login = urllib.request.urlopen(f"http://127.0.0.1:{port}/login", timeout=20).read().decode()
        assert "password" in login.lower() and "Feeder workbench" not in login
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait(20)


def test_serve_warns_off_loopback(tmp_path, capsys, monkeypatch):
    """Off loopback with a password: a warning, and the password goes to Panel's basic auth
    (checked without binding anything: ``serve`` is replaced)."""
    from workbench import cli

    seen = {}
    monkeypatch.setattr("workbench.app.server.serve", lambda *a, **k: seen.update(k))
    monkeypatch.setenv("WORKBENCH_PASSWORD", "a long enough secret")
    model = str(ROOT / "models" / "paper-feeder.toml")
    assert cli.main(["serve", "--address", "0.0.0.0", "--port", "1", "--model", model]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "0.0.0.0" in err and seen["password"] == "a long enough secret"
    monkeypatch.setenv("WORKBENCH_PASSWORD", "short")
    assert cli.main(["serve", "--address", "0.0.0.0", "--port", "1", "--model", model]) == 2
    assert "at least 8" in capsys.readouterr().err
