"""Hostile-input probe (issue 32): the cases of the issue, and variants, each run as a real
``workbench`` command in its own subprocess under a 4 GB address-space cap
(``resource.setrlimit(RLIMIT_AS)``) and a 30 s timeout, each in a fresh temporary folder.

Every outcome is one of:

* ``refusal``: exit 2 with exactly one line on stderr (``workbench CMD: error: ...``);
* ``accepted``: exit 0 (or 1: a replay's differences), no traceback;
* ``untidy``: exit 2 but more than one line on stderr;
* ``traceback``: a Python traceback on stderr;
* ``hang``: still running after the timeout (its process group is killed);
* ``runaway``: more than 1.5 GB peak resident memory, or "out of memory" said, or killed;
* ``escape``: the case's own check failed (a special file replaced or written through, a
  file written under another name than the one given, a temporary file left behind).

The goal is 0 tracebacks, 0 hangs, 0 runaways and 0 escapes.  Special files (FIFOs, a
private character device made with ``mknod`` when run as root, links to /proc/self/fd/1)
are made only inside each case's temporary folder; the real /dev is never touched.

    .venv/bin/python benchmarks/probe_hostile.py [--only SUBSTRING] [--timeout 30] [--list]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import signal
import socket
import stat
import struct
import subprocess
import sys
import tempfile
import threading
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MODEL_TEXT = (ROOT / "models" / "paper-feeder.toml").read_text()
SHIPPED = ROOT / "sessions" / "paper-study"
AS_LIMIT = 4 * 2**30
RUNAWAY_RSS = 1.5 * 2**30

# the child: the address-space cap is set by preexec_fn; the peak RSS is written at exit
WRAPPER = r"""
import atexit, os, resource, sys
def _report():
    r = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
            resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    with open(os.environ["PROBE_RSS_FILE"], "w") as fh:
        fh.write(str(r * 1024))
atexit.register(_report)
from workbench.cli import main
sys.exit(main(sys.argv[1:]))
"""

CASES: list = []


def case(name: str, expect: str = "refusal"):
    """Register ``fn(tmp) -> argv`` or ``(argv, check)`` (``check(tmp) -> None | str``)."""

    def deco(fn):
        CASES.append((name, expect, fn))
        return fn

    return deco


# ------------------------------------------------------------------ helpers
def put(table: str, key: str, value: str, text: str = MODEL_TEXT) -> str:
    """The model text with ``key = value`` in ``[table]`` (replaced, or added first)."""
    head = f"[{table}]\n"
    start = text.index(head) + len(head)
    end = text.find("\n[", start)
    body = text[start:end]
    line = re.compile(rf"^{re.escape(key)}\s*=.*$", re.M)
    body = line.sub(f"{key} = {value}", body) if line.search(body) else f"{key} = {value}\n" + body
    return text[:start] + body + text[end:]


def model(tmp: Path, text: str = MODEL_TEXT, name: str = "m.toml") -> str:
    (tmp / name).write_text(text)
    return name


def kind_of(p: Path) -> str:
    try:
        m = os.lstat(p).st_mode
    except FileNotFoundError:
        return "absent"
    for test, k in (
        (stat.S_ISLNK, "link"),
        (stat.S_ISFIFO, "fifo"),
        (stat.S_ISCHR, "chardev"),
        (stat.S_ISDIR, "dir"),
        (stat.S_ISREG, "file"),
    ):
        if test(m):
            return k
    return "other"


def special(tmp: Path, kind: str, name: str) -> Path:
    p = tmp / name
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "link-fd1":
        p.symlink_to("/proc/self/fd/1")
    elif kind == "link-stdout":
        p.symlink_to("/dev/stdout")  # a link in tmp; /dev itself is not touched
    elif kind == "dir":
        p.mkdir()
    elif kind == "chardev":
        if os.geteuid() != 0:
            os.mkfifo(p)  # without root: a FIFO stands in
        else:
            os.mknod(p, stat.S_IFCHR | 0o600, os.makedev(1, 3))
    return p


def unchanged(p: Path):
    before = kind_of(p)
    target = os.readlink(p) if before == "link" else None

    def check(tmp):
        now = kind_of(p)
        if now != before:
            return f"{p.name} was a {before}, is now a {now}"
        if target is not None and os.readlink(p) != target:
            return f"{p.name} now links elsewhere"
        return None

    return check


def copy_shipped(tmp: Path, name: str = "paper-study") -> Path:
    root = tmp / "sessions"
    root.mkdir(exist_ok=True)
    dest = root / name
    shutil.copytree(SHIPPED, dest)
    return dest


def small_session(tmp: Path, name: str = "s1", runs: int = 1) -> Path:
    from workbench.runs import RunRecord
    from workbench.sessions import Session

    s = Session(name=name, model_text=MODEL_TEXT, model_source="paper-feeder.toml")
    for i in range(runs):
        s.add_run(
            RunRecord(
                kind="solve",
                settings={},
                status="ok",
                message="stored",
                timings={"total_s": 0.0},
                summary={"i": i},
                arrays={"f": np.ones((4, 3)), "t": np.linspace(0, 1, 4)},
            )
        )
    s.save(tmp / "sessions")
    return tmp / "sessions" / name


def rewrite_arrays(session: Path, edit) -> None:
    """Apply ``edit(arrays)`` to the last run's .npz and update the manifest's shapes."""
    man = session / "manifest.json"
    doc = json.loads(man.read_text())
    entry = doc["runs"][-1]
    f = session / entry["arrays"]
    with np.load(f, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    edit(arrays)
    np.savez_compressed(f, **arrays)
    entry["array_shapes"] = {k: list(v.shape) for k, v in arrays.items()}
    man.write_text(json.dumps(doc))


def npy_header_only(shape: tuple, payload: bytes = b"\0" * 64) -> bytes:
    header = "{'descr': '<f8', 'fortran_order': False, 'shape': " + repr(shape) + ", }"
    header = header.ljust(117) + "\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode() + payload


def bomb_session(tmp: Path, files: int, declared: int) -> Path:
    """A session of ``files`` runs whose small .npz each declare ``declared`` bytes."""
    path = small_session(tmp, "bomb", runs=files)
    doc = json.loads((path / "manifest.json").read_text())
    for e in doc["runs"]:
        with zipfile.ZipFile(path / e["arrays"], "w") as zf:
            zf.writestr("f.npy", npy_header_only((declared // 8,)))
            zf.writestr("t.npy", npy_header_only((4,), b"\0" * 32))
        e.pop("array_shapes", None)
    (path / "manifest.json").write_text(json.dumps(doc))
    return path


class Peer:
    """A TCP server on 127.0.0.1 that accepts and sends ``reply`` (or nothing), never reads."""

    def __init__(self, reply: bytes = b"", repeat: bool = False):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.port = self.sock.getsockname()[1]
        self.reply, self.repeat, self.conns = reply, repeat, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            try:
                if self.reply:
                    c.sendall(self.reply)
                while self.repeat:
                    c.sendall(os.urandom(4096))
            except OSError:
                pass

    def close(self):
        for c in self.conns:
            try:
                c.close()
            except OSError:
                pass
        self.sock.close()


PEERS: list = []


def peer(reply=b"", repeat=False) -> str:
    p = Peer(reply, repeat)
    PEERS.append(p)
    return f"tcp://127.0.0.1:{p.port}"


ROB = ["robustness", "m.toml", "--tolerance", "kx=5", "--quiet"]


# ============================================================ 1. output paths
for _kind in ("fifo", "link-fd1", "link-stdout", "dir", "chardev"):

    @case(f"output: model --json onto a {_kind}")
    def _(tmp, k=_kind):
        p = special(tmp, k, "out.json")
        return ["model", model(tmp), "--json", p.name], unchanged(p)


@case("output: solve --json onto a FIFO")
def _(tmp):
    p = special(tmp, "fifo", "r.json")
    return ["solve", model(tmp), "--json", p.name], unchanged(p)


@case("output: solve --series onto a char device")
def _(tmp):
    p = special(tmp, "chardev", "s.npz")
    return ["solve", model(tmp), "--series", p.name], unchanged(p)


@case("output: sweep --plot onto a FIFO")
def _(tmp):
    p = special(tmp, "fifo", "p.png")
    return ["sweep", model(tmp), "--vary", "kx=1.7e5:1.9e5:2", "--plot", p.name], unchanged(p)


@case("output: export-forces --out onto a link to /proc/self/fd/1")
def _(tmp):
    p = special(tmp, "link-fd1", "d.csv")
    return ["export-forces", model(tmp), "--out", p.name], unchanged(p)


@case("output: export-forces --out onto a directory")
def _(tmp):
    p = special(tmp, "dir", "d.csv")
    return ["export-forces", str(SHIPPED), "--out", p.name], unchanged(p)


@case("output: sessions export to secret.txt")
def _(tmp):
    copy_shipped(tmp)

    def check(t):
        made = [n for n in ("secret.txt", "secret.zip") if (t / n).exists()]
        return f"wrote {made}" if made else None

    return ["sessions", "export", "paper-study", "secret.txt", "--sessions-root", "sessions"], check


@case("output: sessions export onto a FIFO .zip")
def _(tmp):
    copy_shipped(tmp)
    p = special(tmp, "fifo", "x.zip")
    return ["sessions", "export", "paper-study", p.name, "--sessions-root", "sessions"], unchanged(
        p
    )


@case("output: sessions export to a new .zip", expect="accepted")
def _(tmp):
    copy_shipped(tmp)

    def check(t):
        return None if zipfile.is_zipfile(t / "x.zip") else "x.zip is not the archive"

    return ["sessions", "export", "paper-study", "x.zip", "--sessions-root", "sessions"], check


# ===================================================== 2./3. non-blocking session files
@case("sessions: list with a FIFO manifest.json", expect="accepted")
def _(tmp):
    small_session(tmp, "good")
    (tmp / "sessions" / "bad").mkdir()
    os.mkfifo(tmp / "sessions" / "bad" / "manifest.json")
    return ["sessions", "list", "--sessions-root", "sessions"]


@case("sessions: replay of a FIFO manifest.json")
def _(tmp):
    (tmp / "bad").mkdir()
    os.mkfifo(tmp / "bad" / "manifest.json")
    return ["replay", "bad"]


@case("sessions: solve --session into a FIFO manifest.json")
def _(tmp):
    (tmp / "sessions" / "bad").mkdir(parents=True)
    os.mkfifo(tmp / "sessions" / "bad" / "manifest.json")
    return ["solve", model(tmp), "--session", "bad", "--sessions-root", "sessions"]


@case("sessions: replay with a FIFO run file")
def _(tmp):
    path = small_session(tmp)
    (path / "runs" / "run-0001.npz").unlink()
    os.mkfifo(path / "runs" / "run-0001.npz")
    return ["replay", str(path)]


@case("sessions: show with a run file that is a char device")
def _(tmp):
    path = small_session(tmp)
    (path / "runs" / "run-0001.npz").unlink()
    special(path / "runs", "chardev", "run-0001.npz")
    return ["sessions", "show", "s1", "--sessions-root", "sessions"]


# ========================================================== 4. CLI numbers
@case("numbers: export-forces --rate 1e9")
def _(tmp):
    return ["export-forces", model(tmp), "--out", "d.csv", "--rate", "1e9"]


@case("numbers: export-forces --rate 1e12 --span run")
def _(tmp):
    return ["export-forces", model(tmp), "--out", "d.csv", "--rate", "1e12", "--span", "run"]


@case("numbers: export-forces --rate nan")
def _(tmp):
    return ["export-forces", model(tmp), "--out", "d.csv", "--rate", "nan"]


@case("numbers: robustness --samples 1000000")
def _(tmp):
    model(tmp)
    return [*ROB, "--samples", "1000000"]


@case("numbers: robustness --samples 1e9")
def _(tmp):
    model(tmp)
    return [*ROB, "--samples", "1e9"]


@case("numbers: sweep --vary kx=1e5:2e5:1000000")
def _(tmp):
    return ["sweep", model(tmp), "--vary", "kx=1e5:2e5:1000000"]


@case("numbers: sweep grid 1000 x 1000")
def _(tmp):
    return ["sweep", model(tmp), "--vary", "kx=1e5:2e5:1000", "--vary", "ka1=4e5:5e5:1000"]


@case("numbers: robustness --workers 64")
def _(tmp):
    model(tmp)
    return [*ROB, "--workers", "64"]


@case("numbers: robustness --seed -1")
def _(tmp):
    model(tmp)
    return [*ROB, "--seed", "-1"]


@case("numbers: robustness --tolerance kx=1e308")
def _(tmp):
    return ["robustness", model(tmp), "--tolerance", "kx=1e308", "--quiet"]


@case("numbers: robustness --tolerance kx=500%")
def _(tmp):
    return ["robustness", model(tmp), "--tolerance", "kx=500%", "--quiet"]


@case("numbers: robustness --batch-size 0")
def _(tmp):
    model(tmp)
    return [*ROB, "--batch-size", "0"]


@case("numbers: serve --port 70000")
def _(tmp):
    return ["serve", "--port", "70000", "--model", str(ROOT / "models" / "paper-feeder.toml")]


@case("numbers: view --port -1")
def _(tmp):
    return ["view", str(SHIPPED), "--port", "-1"]


@case("numbers: dsm --max-floor-ratio 1e300")
def _(tmp):
    return ["dsm", model(tmp), "--max-floor-ratio", "1e300"]


# ====================================================== 5. JSON and refused solves
def _json_check(name):
    def check(t):
        try:
            doc = json.loads((t / name).read_text())
        except (OSError, ValueError) as exc:
            return f"no valid JSON written ({type(exc).__name__})"
        return None if doc.get("success") is False and doc.get("message") else "no success: false"

    return check


@case("json: solve redefinition.mode = none --json")
def _(tmp):
    return ["solve", model(tmp, put("redefinition", "mode", '"none"')), "--json", "r.json"], (
        _json_check("r.json")
    )


@case("json: solve with a zero manual matrix --json")
def _(tmp):
    rows = ", ".join(["[" + ", ".join(["0.0"] * 14) + "]"] * 3)
    text = put("redefinition", "mode", '"manual"')
    text = put("redefinition", "matrix", f"[{rows}]", text)
    return ["solve", model(tmp, text), "--json", "r.json"], _json_check("r.json")


@case("json: solve with a 1e300 manual matrix --json")
def _(tmp):
    rows = ", ".join(["[" + ", ".join(["1e300"] * 14) + "]"] * 3)
    text = put("redefinition", "mode", '"manual"')
    text = put("redefinition", "matrix", f"[{rows}]", text)
    return ["solve", model(tmp, text), "--json", "r.json"], _json_check("r.json")


@case("json: solve with a desired amplitude of 1e300 --json")
def _(tmp):
    return ["solve", model(tmp, put("reference.desired", "y2", "1e300")), "--json", "r.json"], (
        _json_check("r.json")
    )


@case("json: dsm with a DSM weight of 1e300 --json")
def _(tmp):
    text = MODEL_TEXT.replace("weight = 1.0", "weight = 1e300", 1)
    return ["dsm", model(tmp, text), "--json", "r.json"], _json_check("r.json")


@case("json: model refused on load still writes --json")
def _(tmp):
    return ["model", model(tmp, put("reference", "frequency_hz", "-1.0")), "--json", "r.json"], (
        _json_check("r.json")
    )


# ================================================================= 6. Dask
@case("dask: --host 0.0.0.0 local cluster")
def _(tmp):
    model(tmp)
    return [*ROB, "--host", "0.0.0.0", "--workers", "1"]


@case("dask: --host that does not resolve")
def _(tmp):
    model(tmp)
    return [*ROB, "--host", "no-such-host.invalid", "--workers", "1"]


@case("dask: --scheduler that accepts and never answers")
def _(tmp):
    model(tmp)
    return [*ROB, "--scheduler", peer()]


@case("dask: --scheduler that declares a 6 EiB message")
def _(tmp):
    model(tmp)
    return [*ROB, "--scheduler", peer(struct.pack("<Q", 6 * 2**60))]


@case("dask: --scheduler that sends garbage forever")
def _(tmp):
    model(tmp)
    return [*ROB, "--scheduler", peer(b"\x10\0\0\0\0\0\0\0", repeat=True)]


@case("dask: --scheduler 'not a url'")
def _(tmp):
    model(tmp)
    return [*ROB, "--scheduler", "not a url"]


@case("dask: --scheduler ftp://127.0.0.1:21")
def _(tmp):
    model(tmp)
    return [*ROB, "--scheduler", "ftp://127.0.0.1:21"]


@case("dask: --scheduler on a closed port")
def _(tmp):
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    model(tmp)
    return [*ROB, "--scheduler", f"tcp://127.0.0.1:{port}"]


@case("dask: sweep --scheduler that never answers")
def _(tmp):
    return ["sweep", model(tmp), "--vary", "kx=1.7e5:1.9e5:2", "--quiet", "--scheduler", peer()]


# ======================================================= 7. memory before parsing
DEEP = "a" + ".a" * 50_000 + " = 1\n"


@case("memory: a 100 kB dotted key 50,000 levels deep")
def _(tmp):
    return ["model", model(tmp, DEEP)]


@case("memory: arrays nested 50,000 deep")
def _(tmp):
    return ["model", model(tmp, 'name = "x"\nd = ' + "[" * 50_000 + "]" * 50_000 + "\n")]


@case("memory: 200,000 keys")
def _(tmp):
    return ["model", model(tmp, "".join(f"k{i} = 1\n" for i in range(200_000)))]


@case("memory: a session's model text 50,000 levels deep, replay --recompute")
def _(tmp):
    path = small_session(tmp)
    doc = json.loads((path / "manifest.json").read_text())
    doc["model"]["text"] = DEEP
    (path / "manifest.json").write_text(json.dumps(doc))
    return ["replay", str(path), "--recompute"]


@case("memory: three run files each declaring 1.9 GiB, replay --recompute")
def _(tmp):
    return ["replay", str(bomb_session(tmp, 3, int(1.9 * 2**30))), "--recompute"]


@case("memory: one run file declaring 1.9 GiB, replay (summaries)", expect="accepted")
def _(tmp):
    return ["replay", str(bomb_session(tmp, 1, int(1.9 * 2**30)))]


@case("memory: a run file declaring 3 GiB, sessions show")
def _(tmp):
    bomb_session(tmp, 1, 3 * 2**30)
    return ["sessions", "show", "bomb", "--sessions-root", "sessions"]


@case("memory: a negative array shape, replay --recompute")
def _(tmp):
    path = small_session(tmp)
    doc = json.loads((path / "manifest.json").read_text())
    with zipfile.ZipFile(path / doc["runs"][0]["arrays"], "w") as zf:
        zf.writestr("f.npy", npy_header_only((-1, 3)))
        zf.writestr("t.npy", npy_header_only((4,), b"\0" * 32))
    doc["runs"][0].pop("array_shapes", None)
    (path / "manifest.json").write_text(json.dumps(doc))
    return ["replay", str(path), "--recompute"]


# ===================================================== 8. absurd model values
for _table, _key, _value in [
    ("conveying", "gravity", "1e300"),
    ("conveying", "mu_s", "1e300"),
    ("conveying", "steady_periods", "1000000000000000000"),
    ("reference", "throw_angle_deg", "1e300"),
    ("reference", "amplitude", "1e-300"),
    ("reference", "rise_fraction", "1e-300"),
    ("redefinition", "sigma", "1e300"),
    ("redefinition", "max_pole", "1e300"),
    ("redefinition", "max_pole", "1e-300"),
    ("redefinition", "force_weight", "1e300"),
    ("redefinition", "score_tolerance", "1e300"),
    ("yardsticks", "force_bound", "1e300"),
    ("dsm", "omega", "[1e300, 1e3, 1.0]"),
    ("dsm", "omega", "[1e5, 1e3, 1.0, 1.0, 1.0, 1.0, 1.0]"),
]:

    @case(f"values: {_table}.{_key} = {_value[:24]}")
    def _(tmp, t=_table, k=_key, v=_value):
        return ["model", model(tmp, put(t, k, v))]


@case("values: reference.rise_fraction = 1e-300, solve")
def _(tmp):
    return ["solve", model(tmp, put("reference", "rise_fraction", "1e-300"))]


@case("values: redefinition.max_pole = 1e-300, solve")
def _(tmp):
    return ["solve", model(tmp, put("redefinition", "max_pole", "1e-300"))]


# ======================================================= 9. other tracebacks
@case("other: schema-1 session with result = []")
def _(tmp):
    (tmp / "old").mkdir()
    doc = {
        "schema": 1,
        "name": "old",
        "model_toml": MODEL_TEXT,
        "runs": [{"kind": "solve", "result": []}],
    }
    (tmp / "old" / "manifest.json").write_text(json.dumps(doc))
    return ["replay", "old"]


@case("other: export-forces with a 0-d modified_period_t")
def _(tmp):
    path = copy_shipped(tmp)

    def edit(a):
        a["modified_period_t"] = np.array(0.5)

    rewrite_arrays(path, edit)
    return ["export-forces", str(path), "--out", "d.csv"]


@case("other: record with original_z of shape (1552, 14, 1)")
def _(tmp):
    path = copy_shipped(tmp)

    def edit(a):
        a["original_z"] = a["original_z"][:, :, None]

    rewrite_arrays(path, edit)
    return ["record", str(path)]


@case("other: view with original_z of shape (1552, 14, 1)", expect="accepted")
def _(tmp):
    path = copy_shipped(tmp)

    def edit(a):
        a["original_z"] = a["original_z"][:, :, None]
        a["modified_z"] = a["modified_z"][:, :, None]

    rewrite_arrays(path, edit)
    return ["view", str(path), "--port", "0"]


@case("other: an unknown command")
def _(tmp):
    return ["no-such-command"]


# ================================================================ 10. leftovers
@case("leftovers: a killed append's temporaries removed at the next open", expect="accepted")
def _(tmp):
    path = small_session(tmp)
    stale = [path / ".manifest.json.abc123xy.tmp", path / "runs" / ".run-0002.npz.k1l2m3n4.tmp"]
    for f in stale:
        f.write_bytes(b"\0" * 1024)  # fresh: a kill a moment ago

    def check(t):
        left = [f.name for f in stale if f.exists()]
        return f"left {left}" if left else None

    return ["sessions", "show", "s1", "--sessions-root", "sessions"], check


@case("leftovers: dask scratch of a local cluster removed", expect="accepted")
def _(tmp):
    scratch = tmp / "scratch"
    scratch.mkdir()
    os.environ["PROBE_TMPDIR"] = str(scratch)

    def check(t):
        left = [p.name for p in scratch.iterdir()]
        return f"left {left} in TMPDIR" if left else None

    model(tmp)
    return [*ROB, "--samples", "2", "--workers", "1", "--designs", "original"], check


# =================================================================== runner
def run_case(name, fn, timeout):
    tmp = Path(tempfile.mkdtemp(prefix="probe-"))
    os.environ.pop("PROBE_TMPDIR", None)
    try:
        got = fn(tmp)
        argv, check = got if isinstance(got, tuple) else (got, None)
        rss_file = tmp / ".rss"
        env = os.environ | {
            "PROBE_RSS_FILE": str(rss_file),
            "OPENBLAS_NUM_THREADS": "1",
            "PYTHONPATH": str(ROOT),
            "WORKBENCH_CACHE_DIR": "",
        }
        if "PROBE_TMPDIR" in os.environ:
            env["TMPDIR"] = os.environ["PROBE_TMPDIR"]
        t0 = time.monotonic()
        proc = subprocess.Popen(
            [sys.executable, "-c", WRAPPER, *map(str, argv)],
            cwd=tmp,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,
            preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_AS, (AS_LIMIT, AS_LIMIT)),
        )
        served = False
        try:
            out, err = proc.communicate(timeout=timeout)
            hung = False
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, err = proc.communicate()
            # a viewer or a server runs until stopped: serving its address is accepted
            served = b"http://127.0.0.1" in out
            hung = not served
        took = time.monotonic() - t0
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # anything it left running
        except ProcessLookupError:
            pass
        err_text = err.decode("utf-8", "replace")
        rss = int(rss_file.read_text()) if rss_file.exists() else 0
        lines = [ln for ln in err_text.splitlines() if ln.strip()]
        escape = None if hung or check is None else check(tmp)
        if hung:
            outcome = "hang"
        elif "Traceback (most recent call last)" in err_text:
            outcome = "traceback"
        elif served and rss <= RUNAWAY_RSS:
            outcome = "accepted"
        elif rss > RUNAWAY_RSS or "out of memory" in err_text or proc.returncode < 0:
            outcome = "runaway"
        elif escape:
            outcome = "escape"
        elif proc.returncode == 2:
            outcome = "refusal" if len(lines) == 1 and ": error: " in lines[0] else "untidy"
        elif proc.returncode in (0, 1):
            outcome = "accepted"
        else:
            outcome = "crash"
        detail = escape or (lines[-1] if lines else out.decode("utf-8", "replace").strip()[-120:])
        return outcome, took, rss, detail
    finally:
        for p in PEERS:
            p.close()
        PEERS.clear()
        shutil.rmtree(tmp, ignore_errors=True)


SERVER_CASES = ("other: view ",)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="run the cases whose name contains this")
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--list", action="store_true")
    args = ap.parse_args(argv)
    cases = [c for c in CASES if not args.only or args.only in c[0]]
    if args.list:
        for name, expect, _ in cases:
            print(f"{expect:9s} {name}")
        return 0
    counts: dict = {}
    unexpected = 0
    for name, expect, fn in cases:
        limit = 8.0 if name.startswith(SERVER_CASES) else args.timeout
        outcome, took, rss, detail = run_case(name, fn, limit)
        counts[outcome] = counts.get(outcome, 0) + 1
        flag = "" if outcome == expect else "  <-- expected " + expect
        unexpected += bool(flag)
        print(
            f"{outcome:9s} {took:5.1f} s {rss / 2**20:6.0f} MB  {name}{flag}\n"
            f"{'':28s}{detail[:150]}",
            flush=True,
        )
    print()
    print(
        f"{len(cases)} cases under a {AS_LIMIT / 2**30:g} GB address-space cap, "
        f"{args.timeout:g} s each"
    )
    for k in ("refusal", "accepted", "untidy", "traceback", "hang", "runaway", "escape", "crash"):
        print(f"  {k:10s} {counts.get(k, 0):4d}")
    print(f"  not as expected: {unexpected}")
    bad = sum(counts.get(k, 0) for k in ("traceback", "hang", "runaway", "escape", "crash"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
