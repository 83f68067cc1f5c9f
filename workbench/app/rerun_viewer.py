"""A local rerun web viewer for a recording, bound to 127.0.0.1, started on demand.

``rerun --serve-web --bind 127.0.0.1`` serves the web viewer over HTTP and the recording
over gRPC, both on loopback (``rr.serve_grpc``/``rr.serve_web_viewer`` would bind every
interface, hence the CLI).  The dashboard starts one per browser session when asked and
stops it when the session ends or another recording replaces it.
"""

from __future__ import annotations

import atexit
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import weakref
from pathlib import Path
from urllib.parse import quote

from .lifetime import preexec_die_with_parent

__all__ = ["RerunViewer", "free_port"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rerun_cli() -> str:
    """The viewer binary itself when it can be found (one process, which the parent-death
    signal reaches), else the ``rerun`` entry point (which runs the binary as its child)."""
    try:
        import rerun_cli

        binary = Path(rerun_cli.__file__).with_name("rerun")
        if binary.is_file() and os.access(binary, os.X_OK):
            return str(binary)
    except ImportError:
        pass
    local = Path(sys.executable).with_name("rerun")
    return str(local) if local.exists() else (shutil.which("rerun") or "rerun")


_LIVE: weakref.WeakSet[RerunViewer] = weakref.WeakSet()


@atexit.register
def _stop_all() -> None:
    """The viewers run in their own process groups: end them with the server."""
    for v in list(_LIVE):
        v.stop()


class RerunViewer:
    """One ``rerun`` web-viewer process serving one .rrd on loopback."""

    def __init__(self):
        _LIVE.add(self)
        self.proc = None
        self.web_port = None
        self.grpc_port = None
        self.path = None

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    @property
    def url(self) -> str:
        grpc = quote(f"rerun+http://127.0.0.1:{self.grpc_port}/proxy", safe="")
        return f"http://127.0.0.1:{self.web_port}/?url={grpc}"

    def start(self, rrd_path, timeout: float = 30.0) -> str:
        """Serve ``rrd_path``; returns the viewer's address."""
        self.stop()
        self.path = Path(rrd_path)
        self.web_port, self.grpc_port = free_port(), free_port()
        env = {**os.environ, "RERUN_ANALYTICS": "false"}
        self.proc = subprocess.Popen(
            [
                _rerun_cli(),
                "--serve-web",
                "--bind",
                "127.0.0.1",
                "--web-viewer-port",
                str(self.web_port),
                "--port",
                str(self.grpc_port),
                str(self.path),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
            preexec_fn=preexec_die_with_parent,
        )  # SIGKILL when the server dies, however it dies
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the rerun viewer exited (code {self.proc.returncode})")
            try:
                with socket.create_connection(("127.0.0.1", self.web_port), timeout=0.5):
                    return self.url
            except OSError:
                time.sleep(0.2)
        self.stop()
        raise TimeoutError("the rerun viewer did not start")

    def stop(self) -> None:
        if self.proc is not None:
            # the `rerun` entry point runs the viewer binary as a child: end the whole group
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline and self._port_open():
                time.sleep(0.1)
        self.proc = None

    def _port_open(self) -> bool:
        try:
            with socket.create_connection(("127.0.0.1", self.web_port), timeout=0.2):
                return True
        except OSError:
            return False
