"""Sessions against hostile files (issue 32): a FIFO where a manifest or a run file should be
never hangs a listing, a replay or the dashboard's listing; a bad array shape is named as such;
the arrays of all the runs of a session share one budget; a replay that prints summaries
decompresses no array.  Special files are made only inside tmp_path."""

import os
import subprocess
import sys
import threading
import zipfile
from pathlib import Path

import numpy as np
import pytest

from workbench import sessions as S
from workbench.runs import RunRecord
from workbench.sessions import Session, SessionError, list_sessions, load_session

ROOT = Path(__file__).resolve().parents[1]
TEXT = (ROOT / "models" / "paper-feeder.toml").read_text()


def record(i=0, n=4):
    return RunRecord(
        kind="solve",
        settings={},
        status="ok",
        message="stored",
        timings={"total_s": 0.0},
        summary={"i": i},
        arrays={"f": np.arange(n, dtype=float) + i, "t": np.linspace(0, 1, n)},
    )


def make(root, name="s1", runs=1, n=4):
    s = Session(name=name, model_text=TEXT, model_source="paper-feeder.toml")
    for i in range(runs):
        s.add_run(record(i, n))
    s.save(root)
    return root / name


def cli(*argv, timeout=30):
    return subprocess.run(
        [sys.executable, "-m", "workbench", *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        env=os.environ | {"OPENBLAS_NUM_THREADS": "1"},
    )


def within(seconds, fn):
    """fn() in a thread; fails the test (instead of hanging it) when it does not return; its
    exception is raised here."""
    box = {}

    def run():
        try:
            box["v"] = fn()
        except Exception as exc:  # noqa: BLE001 -- handed to the test's thread
            box["e"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"{fn} still blocked after {seconds} s"
    if "e" in box:
        raise box["e"]
    return box["v"]


@pytest.fixture
def fifo_root(tmp_path):
    make(tmp_path, "good")
    bad = tmp_path / "bad"
    bad.mkdir()
    os.mkfifo(bad / "manifest.json")  # no writer: a blocking open never returns
    return tmp_path


def test_a_fifo_manifest_is_listed_as_bad_without_blocking(fifo_root):
    rows = within(10, lambda: list_sessions(fifo_root))
    by = {r["name"]: r for r in rows}
    assert by["good"]["ok"] and not by["bad"]["ok"]
    assert "FIFO" in by["bad"]["error"]


def test_sessions_list_and_replay_of_a_fifo_manifest_return(fifo_root):
    r = cli("sessions", "list", "--sessions-root", fifo_root)
    assert r.returncode == 0 and "good" in r.stdout and "UNREADABLE" in r.stdout
    r = cli("replay", fifo_root / "bad")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "FIFO" in r.stderr


def test_a_fifo_run_file_is_refused_not_read(tmp_path):
    path = make(tmp_path)
    run_file = path / "runs" / "run-0001.npz"
    run_file.unlink()
    os.mkfifo(run_file)
    for arrays in (True, False):
        with pytest.raises(SessionError, match="FIFO"):
            within(10, lambda a=arrays: load_session(path, arrays=a))


def _npy_with_shape(shape_text: str) -> bytes:
    header = "{'descr': '<f8', 'fortran_order': False, 'shape': " + shape_text + ", }"
    header = header.ljust(117) + "\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode() + b"\0" * 8


def test_a_negative_shape_is_a_bad_array_shape_not_pickle(tmp_path):
    path = make(tmp_path)
    with zipfile.ZipFile(path / "runs" / "run-0001.npz", "w") as zf:
        zf.writestr("f.npy", _npy_with_shape("(-1, 3)"))
        zf.writestr("t.npy", _npy_with_shape("(1,)"))
    for arrays in (True, False):
        with pytest.raises(SessionError, match="bad array shape") as err:
            load_session(path, arrays=arrays)
        assert "pickle" not in str(err.value)


def test_the_runs_of_a_session_share_one_array_budget(tmp_path, monkeypatch):
    path = make(tmp_path, runs=3, n=20_000)  # 3 runs of 2 x 160 kB declared
    # two runs fit, not three
    monkeypatch.setattr("workbench.sessions.loading.MAX_SESSION_ARRAY_BYTES", 700_000)
    with pytest.raises(SessionError, match="run 3: .* a session may hold in all"):
        load_session(path)
    s = load_session(path, arrays=False)  # shapes only: nothing decompressed, no budget spent
    assert [r.array_shapes["f"] for r in s.runs] == [[20_000]] * 3
    monkeypatch.setattr("workbench.sessions.loading.MAX_SESSION_ARRAY_BYTES", 2_000_000)
    assert len(load_session(path).runs) == 3


def test_replay_without_recompute_decompresses_no_array(tmp_path):
    path = make(tmp_path)
    # a member whose data is not what its header says: decompressing it would fail
    with zipfile.ZipFile(path / "runs" / "run-0001.npz", "w") as zf:
        zf.writestr("f.npy", _npy_with_shape("(4,)"))  # 8 bytes for a 32-byte array
        zf.writestr("t.npy", _npy_with_shape("(4,)"))
    with pytest.raises(SessionError):
        load_session(path)
    r = cli("replay", path)
    assert r.returncode == 0, r.stderr
    assert "run-0001 solve [ok] stored" in r.stdout


@pytest.mark.parametrize("run", [{"kind": "solve", "result": []}, ["not", "a", "table"]])
def test_a_schema_1_run_that_is_not_a_table_is_a_session_error(tmp_path, run):
    import json

    path = tmp_path / "old"
    path.mkdir()
    doc = {"schema": 1, "name": "old", "model_toml": TEXT, "runs": [run]}
    (path / "manifest.json").write_text(json.dumps(doc))
    with pytest.raises(SessionError, match="schema 1 manifest is incomplete"):
        load_session(path)


def test_a_zero_dimensional_time_array_is_refused_by_the_drive():
    from workbench.drive import resample_forces

    with pytest.raises(ValueError, match="bad array shapes: t \\[\\]"):
        resample_forces(np.array(0.5), np.ones((4, 3)), 1000.0, "run")


def test_a_first_save_on_a_full_disk_leaves_no_half_made_session(tmp_path, monkeypatch):
    """ENOSPC while the run files are written: no empty runs/ folder, no session folder; a
    session saved before keeps all it had."""
    import errno

    make(tmp_path, "kept")
    before = sorted(p.relative_to(tmp_path) for p in (tmp_path / "kept").rglob("*"))
    real = S.objects._write_arrays
    calls = []

    def full(path, run_id, arrays):
        calls.append(run_id)
        if len(calls) > 1:  # the first run's file lands, the second meets the full disk
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, run_id, arrays)

    monkeypatch.setattr(S.objects, "_write_arrays", full)
    with pytest.raises(OSError, match="No space left"):
        make(tmp_path, "new", runs=2)
    assert not (tmp_path / "new").exists()
    with pytest.raises(OSError, match="No space left"):
        s = load_session(tmp_path / "kept")
        s.add_run(record(5))
        s.add_run(record(6))
        s.save(tmp_path)
    assert (
        sorted(
            p.relative_to(tmp_path)
            for p in (tmp_path / "kept").rglob("*")
            if ".lock" not in p.name and not p.name.endswith(".tmp")
        )
        >= before
    )
    assert len(load_session(tmp_path / "kept").runs) == 1
