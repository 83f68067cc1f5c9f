"""The Dask cluster: a local or running scheduler, its security, batches mapped over it."""

from __future__ import annotations

import contextlib
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence

from ..solver.model.schema import DesignError


class Progress:
    """A one-line text progress bar (``\\r``-rewritten) on ``stream`` (stderr by default)."""

    def __init__(self, total: int, what: str = "samples", stream=None, width: int = 30):
        self.total, self.what, self.width = total, what, width
        self.stream = sys.stderr if stream is None else stream
        self.t0 = time.perf_counter()
        self.done = self.failed = 0

    def __call__(self, done: int, failed: int = 0) -> None:
        self.done, self.failed = done, failed
        frac = done / self.total if self.total else 1.0
        bar = "#" * int(round(frac * self.width))
        el = time.perf_counter() - self.t0
        eta = el / frac - el if frac > 0 else float("nan")
        tail = f", {failed} failed" if failed else ""
        self.stream.write(
            f"\r[{bar:<{self.width}s}] {done}/{self.total} {self.what}{tail}, {el:.1f} s"
            + (f", ~{eta:.0f} s left" if done < self.total and math.isfinite(eta) else "")
            + " "
        )
        if done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


def split(n: int, batch_size: int) -> list[list[int]]:
    """Indices 0..n-1 in consecutive batches of ``batch_size``."""
    return [list(range(i, min(n, i + batch_size))) for i in range(0, n, batch_size)]


def _run_task(fn: Callable, problem, indices: Sequence[int]) -> list:
    """One task: ``fn(problem, indices)`` with single-threaded BLAS and freed memory kept for
    the next arrays (``keep_freed_memory``)."""
    from threadpoolctl import threadpool_limits

    keep_freed_memory()
    with threadpool_limits(1):
        return fn(problem, indices)


def keep_freed_memory() -> bool:
    """glibc's allocator told to serve large arrays from its heap and to keep up to 256 MiB
    it freed, so that a batch's many short-lived work arrays (megabytes for every sample) reuse
    pages instead of mapping and faulting in fresh ones for each (Dask's workers trim at 64 KiB,
    which maps every array above 128 KiB anew).  Returns whether the allocator took it (False
    where there is no ``mallopt``)."""
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3
    return bool(mallopt(m_trim_threshold, 256 << 20)) and bool(mallopt(m_mmap_threshold, 32 << 20))


def _warm() -> int:
    """Set a Dask worker up before the timed part: the BLAS policy, the solver imported."""
    import workbench.solver.analysis.robustness  # noqa: F401
    import workbench.solver.pipeline.solving  # noqa: F401
    from workbench import blas

    blas.apply()

    return os.getpid()


#: a Dask scheduler's first message (its handshake) is about 100 bytes
MAX_HANDSHAKE_BYTES = 1 << 20
#: the largest message this process reads from a running scheduler; dask config
#: ``workbench.max-message-bytes`` changes it (the problem scattered and a batch's records
#: are a few MB)
MAX_MESSAGE_BYTES = 256 * 2**20
CONNECT_TIMEOUT_S = 10.0


def check_scheduler_address(address: str) -> tuple[str, str, int]:
    """(protocol, host, port) of ``tcp://host:port`` or ``tls://host:port`` (``host:port``:
    tcp); anything else (no port, another scheme, spaces) is refused naming ``--scheduler``."""
    import re

    m = re.fullmatch(r"(?:(tcp|tls)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):([0-9]{1,5})", address)
    if m is None:
        raise DesignError(
            "--scheduler",
            f"{address!r} is not a scheduler address (tcp://HOST:PORT or tls://HOST:PORT)",
        )
    proto, host, port = m.group(1) or "tcp", m.group(2).strip("[]"), int(m.group(3))
    if not 1 <= port <= 65535:
        raise DesignError("--scheduler", f"port {port} is not in 1..65535")
    return proto, host, port


def probe_scheduler(address: str, timeout: float | None = None) -> str:
    """Check, before Dask connects, that a Dask scheduler answers at ``address``: the TCP
    connection within ``timeout`` and (tcp://) its handshake, a small first message, within
    ``timeout`` more.  A peer that accepts and stays silent, or whose first message declares
    an absurd size, is refused here, where Dask would wait or allocate.  Returns the address
    with its protocol."""
    import socket
    import struct

    timeout = CONNECT_TIMEOUT_S if timeout is None else timeout
    proto, host, port = check_scheduler_address(address)
    where = f"{proto}://{host}:{port}"
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except socket.gaierror as exc:
        raise DesignError("--scheduler", f"cannot resolve {host!r} ({exc.strerror})") from None
    except TimeoutError:
        raise DesignError("--scheduler", f"no answer from {where} within {timeout:g} s") from None
    except OSError as exc:
        raise DesignError("--scheduler", f"cannot connect to {where} ({exc.strerror})") from None
    with sock:
        if proto != "tcp":
            return where  # TLS: Dask's own handshake, under its timeouts
        sock.settimeout(timeout)
        try:
            head = _recv_exactly(sock, 8)
            (n,) = struct.unpack("<Q", head)
            if n > MAX_HANDSHAKE_BYTES:
                raise DesignError(
                    "--scheduler",
                    f"the peer at {where} is not a Dask scheduler (its first message declares "
                    f"{n} bytes)",
                )
            _check_handshake(_recv_exactly(sock, n), where)
        except TimeoutError:
            raise DesignError(
                "--scheduler",
                f"the peer at {where} accepted the connection but sent no Dask handshake within "
                f"{timeout:g} s: not a Dask scheduler",
            ) from None
        except (ConnectionError, EOFError, OSError) as exc:
            raise DesignError(
                "--scheduler", f"the peer at {where} closed the connection ({exc})"
            ) from None
    return where


def _check_handshake(data: bytes, where: str) -> None:
    """A Dask handshake: frame count, frame lengths that add up, and a msgpack table that
    names the peer's Python (what ``distributed.comm.core`` sends on every new connection)."""
    import struct

    import msgpack

    bad = DesignError("--scheduler", f"the peer at {where} is not a Dask scheduler (no handshake)")
    if len(data) < 16:
        raise bad
    (count,) = struct.unpack_from("<Q", data, 0)
    if not 1 <= count <= 64 or len(data) < 8 * (1 + count):
        raise bad
    sizes = struct.unpack_from(f"<{count}Q", data, 8)
    if 8 * (1 + count) + sum(sizes) != len(data):
        raise bad
    start = 8 * (1 + count)
    try:
        msg = msgpack.unpackb(data[start : start + sizes[0]], raw=False)
    except Exception:  # noqa: BLE001 -- whatever the bytes, they are not a handshake
        raise bad from None
    if not isinstance(msg, dict) or "python" not in msg:
        raise bad


def _recv_exactly(sock, n: int) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        chunk = sock.recv(min(n - len(buf), 1 << 16))
        if not chunk:
            raise EOFError(f"after {len(buf)} of {n} bytes")
        buf += chunk
    return bytes(buf)


def limit_messages(limit: int | None = None) -> int:
    """Make this process refuse a Dask TCP message larger than ``limit`` bytes (default: dask
    config ``workbench.max-message-bytes``, else :data:`MAX_MESSAGE_BYTES`) before allocating
    it: a peer's length prefix is otherwise trusted.  Returns the limit."""
    import dask
    from distributed.comm import tcp

    if limit is None:
        limit = int(dask.config.get("workbench.max-message-bytes", MAX_MESSAGE_BYTES))
    real = getattr(tcp.read_bytes_rw, "__wrapped__", tcp.read_bytes_rw)

    async def limited(stream, n):
        if n > limit:
            raise OSError(f"a Dask peer sent a {n}-byte message, more than the {limit} allowed")
        return await real(stream, n)

    limited.__wrapped__ = real
    tcp.read_bytes_rw = limited
    return limit


def _is_loopback(host: str) -> bool:
    import ipaddress
    import socket

    if host == "localhost":
        return True
    try:
        infos = socket.getaddrinfo(host, None)
    except socket.gaierror as exc:
        raise DesignError("--host", f"cannot resolve {host!r} ({exc.strerror})") from None
    return all(ipaddress.ip_address(i[4][0].split("%")[0]).is_loopback for i in infos)


def local_security(host: str, warn: bool = True):
    """The ``Security`` of a local cluster on ``host``: None on loopback; off it, Dask's TLS
    settings (dask config ``distributed.comm.tls``) are required, with a plain warning."""
    if _is_loopback(host):
        return None
    from distributed.security import Security

    sec = Security()  # from dask config: distributed.comm.tls.*
    if not (sec.tls_ca_file and sec.tls_scheduler_cert and sec.tls_worker_cert):
        raise DesignError(
            "--host",
            f"{host} is off loopback: anyone who reaches the Dask scheduler can run code here. "
            "Set Dask's TLS settings (distributed.comm.tls.ca-file, .scheduler.cert, "
            ".worker.cert, .client.cert) or keep 127.0.0.1",
        )
    if warn:
        print(
            f"workbench: warning: the Dask scheduler and workers listen on {host} (TLS): reachable "
            "from other machines that hold a certificate of that CA",
            file=sys.stderr,
        )
    return sec


@contextlib.contextmanager
def cluster(
    workers: int | None = None, scheduler: str | None = None, host: str = "127.0.0.1"
) -> Iterator:
    """A Dask ``Client``: on a running scheduler at ``scheduler`` (``tcp://host:port``), or
    on a new ``LocalCluster`` of ``workers`` single-threaded worker processes whose scheduler
    and workers bind ``host`` (127.0.0.1 unless asked otherwise; default size: the machine's
    cores).  Closed (and the local cluster stopped) on exit.

    A running scheduler is checked first (:func:`probe_scheduler`: its address, an answer
    within a timeout, a small handshake) and this process then refuses messages above
    :func:`limit_messages`.  A local cluster off loopback needs Dask's TLS settings
    (:func:`local_security`); its scratch space is a temporary folder removed on exit."""
    import shutil
    import tempfile

    if scheduler is not None:
        if workers is not None:
            raise DesignError(
                "workers",
                "give either --workers (a local cluster) or --scheduler (a running one), not both",
            )
        scheduler = probe_scheduler(scheduler)
        limit_messages()
        from distributed import Client

        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, DesignError):
            raise
        except Exception as exc:  # noqa: BLE001 -- a peer that breaks the protocol after the probe
            raise DesignError(
                "--scheduler",
                f"the peer at {scheduler} broke the Dask protocol ({type(exc).__name__}: "
                f"{str(exc).splitlines()[0][:120] if str(exc) else ''})",
            ) from None
        try:
            try:
                client.wait_for_workers(1, timeout=60)
            except TimeoutError:
                raise DesignError(
                    "scheduler", f"no worker joined the scheduler at {scheduler} within 60 s"
                ) from None
            yield client
        finally:
            client.close()
        return
    n = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise DesignError("workers", f"must be a positive integer, got {workers!r}")
    security = local_security(host)
    import dask
    from distributed import Client, LocalCluster

    scratch = tempfile.mkdtemp(prefix="workbench-dask-")
    try:
        with dask.config.set({"temporary-directory": scratch}):
            lc = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                host=host,
                dashboard_address=None,
                # no dashboard, and the scheduler's HTTP routes on a free port of ``host``
                # (by default Dask takes :8787, shared with anything else on the machine)
                scheduler_kwargs={"dashboard": False, "dashboard_address": f"{host}:0"},
                silence_logs=logging.ERROR,
                local_directory=scratch,
                **({"security": security, "protocol": "tls://"} if security else {}),
            )
            client = Client(lc, **({"security": security} if security else {}))
            try:
                yield client
            finally:
                client.close()
                lc.close()
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def n_workers(client) -> int:
    """How many workers the client's scheduler has."""
    return len(client.scheduler_info().get("workers", {}))


def map_batches(
    fn: Callable,
    problem,
    batches: Sequence[Sequence[int]],
    *,
    client=None,
    failure: Callable[[Sequence[int], str], list] | None = None,
    progress: Callable[[int, int], None] | None = None,
    is_failed: Callable[[dict], bool] | None = None,
) -> list:
    """``fn(problem, batch)`` for every batch; the records of all batches (any order).

    With a ``client`` the problem is scattered once (broadcast to every worker) and each
    batch is one task; results are taken as they complete.  A task that raised (a worker
    lost, a bug) gives ``failure(batch, reason)`` records for its samples.  ``progress(done,
    failed)`` is called after each batch with the records so far.
    """
    records: list = []
    failed = 0

    def take(batch, recs):
        nonlocal failed
        records.extend(recs)
        if is_failed is not None:
            failed += sum(1 for r in recs if is_failed(r))
        if progress is not None:
            progress(len(records), failed)

    if client is None:
        for b in batches:
            take(b, _run_task(fn, problem, b))
        return records
    from distributed import as_completed

    shared = client.scatter(problem, broadcast=True, hash=False)
    futures = {client.submit(_run_task, fn, shared, list(b), pure=False): b for b in batches}
    for fut in as_completed(futures):
        b = futures[fut]
        try:
            recs = fut.result()
        except Exception as exc:  # noqa: BLE001 - reported per sample, never dropped
            if failure is None:
                raise
            recs = failure(b, f"the task failed: {type(exc).__name__}: {exc}")
        take(b, recs)
        fut.release()
    return records
