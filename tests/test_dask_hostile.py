"""Dask at arm's length (issue 32): a scheduler address is checked before any work; a peer
that accepts and stays silent, or sends garbage, is refused within the connect timeout with
one line; a local cluster off loopback needs TLS; Dask's scratch space is removed."""

import os
import socket
import struct
import tempfile
import threading
import time
from pathlib import Path

import pytest

from workbench.cli import main
from workbench.distributed import clusters as wd
from workbench.solver.model.schema import DesignError

ROOT = Path(__file__).resolve().parents[1]
MODEL = str(ROOT / "models" / "paper-feeder.toml")


class Peer:
    """A TCP server on 127.0.0.1 that accepts connections and sends ``reply`` (or nothing)."""

    def __init__(self, reply: bytes = b""):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.reply, self.conns = reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)  # kept open, never read
            if self.reply:
                c.sendall(self.reply)

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize(
    "address", ["not a url", "ftp://127.0.0.1:8786", "tcp://127.0.0.1", "tcp://h:99999"]
)
def test_a_malformed_scheduler_address_is_refused_before_any_work(address, capsys):
    t0 = time.monotonic()
    code = main(["robustness", MODEL, "--tolerance", "kx=5", "--scheduler", address])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "--scheduler" in err
    assert time.monotonic() - t0 < 5  # no study ran


@pytest.mark.parametrize(
    "reply, message",
    [
        (b"", "sent no Dask handshake within 1 s"),
        (struct.pack("<Q", 6 * 2**60), "is not a Dask scheduler"),  # a 6 EiB "message"
    ],
)
def test_a_silent_or_garbage_peer_is_refused_within_the_timeout(
    reply, message, capsys, monkeypatch
):
    monkeypatch.setattr(wd, "CONNECT_TIMEOUT_S", 1.0)
    peer = Peer(reply)
    try:
        t0 = time.monotonic()
        code = main(
            [
                "robustness",
                MODEL,
                "--tolerance",
                "kx=5",
                "--scheduler",
                f"tcp://127.0.0.1:{peer.port}",
            ]
        )
        took = time.monotonic() - t0
    finally:
        peer.close()
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and message in err, err
    assert took < 10


def test_a_closed_port_is_a_one_line_refusal():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    with pytest.raises(DesignError, match="cannot connect"):
        wd.probe_scheduler(f"127.0.0.1:{port}", timeout=2)


def test_the_message_limit_refuses_before_allocating():
    import asyncio

    from distributed.comm import tcp

    real = tcp.read_bytes_rw
    try:
        wd.limit_messages(1000)
        with pytest.raises(OSError, match="more than the 1000 allowed"):
            asyncio.run(tcp.read_bytes_rw(None, 6 * 2**60))
        wd.limit_messages(2000)  # re-applied, never stacked
        assert tcp.read_bytes_rw.__wrapped__ is getattr(real, "__wrapped__", real)
    finally:
        tcp.read_bytes_rw = real


@pytest.mark.parametrize("host", ["0.0.0.0", "no-such-host.invalid"])
def test_a_local_cluster_off_loopback_or_unresolvable_is_refused(host, capsys):
    code = main(["robustness", MODEL, "--tolerance", "kx=5", "--host", host, "--workers", "1"])
    err = capsys.readouterr().err.strip()
    assert (
        code == 2
        and len(err.splitlines()) == 1
        and err.startswith("workbench robustness: error: --host:")
    )
    assert ("off loopback" in err) if host == "0.0.0.0" else ("cannot resolve" in err)


def test_the_local_cluster_binds_loopback_and_removes_its_scratch(monkeypatch, tmp_path):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where mkdtemp makes the scratch
    with wd.cluster(workers=1) as client:
        info = client.scheduler_info()
        assert client.scheduler.address.startswith("tcp://127.0.0.1:")
        assert all(w.startswith("tcp://127.0.0.1:") for w in info["workers"])
        http = client.run_on_scheduler(
            lambda dask_scheduler: [
                s.getsockname() for s in dask_scheduler.http_server._sockets.values()
            ]
        )
        assert all(addr[0] == "127.0.0.1" and addr[1] != 8787 for addr in http)
        (scratch,) = [p for p in tmp_path.iterdir() if p.name.startswith("workbench-dask-")]
        dirs = client.run(lambda dask_worker: dask_worker.local_directory)
        assert all(Path(d).is_relative_to(scratch) for d in dirs.values())
    assert not scratch.exists() and os.listdir(tmp_path) == []
