"""Issue 16, sessions: concurrent saves from real processes, crafted manifests, links, zip
bombs, names, stale temporary files.  Nothing lost, nothing written or read outside."""

import json
import os
import re
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from workbench import sessions as S
from workbench.runs import RunRecord
from workbench.sessions import Session, SessionError, append_run, list_sessions, load_session

ROOT = Path(__file__).resolve().parents[1]
TEXT = (ROOT / "models" / "paper-feeder.toml").read_text()
ENV = {
    **os.environ,
    "PYTHONPATH": str(ROOT),
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


def record(i=0, n=4, kind="solve", settings=None):
    """A small stored run record (no solving)."""
    return RunRecord(
        kind=kind,
        settings=settings or {},
        status="ok",
        message="stored",
        timings={"total_s": 0.0},
        summary={"i": i},
        arrays={"f": np.arange(n, dtype=float) + i, "t": np.linspace(0, 1, n)},
    )


@pytest.fixture
def sess(tmp_path):
    s = Session(name="s1", model_text=TEXT, model_source="paper-feeder.toml")
    s.add_run(record(0, kind="solve"))
    s.save(tmp_path)
    return tmp_path, tmp_path / "s1"


# --------------------------------------------------------------- concurrent saves
WORKER = r"""
import json, sys, time
import numpy as np
from pathlib import Path
from workbench.runs import RunRecord
from workbench.sessions import append_run, load_session, SessionConflict
root, name, tag, mode = sys.argv[1:5]
n, go = int(sys.argv[5]), Path(sys.argv[6])
text = (Path(root) / "model.toml").read_text()
while not go.exists():
    time.sleep(0.001)
saved, conflicts = [], 0
for i in range(n):
    doc = {"tag": tag, "i": i}
    rec = RunRecord("solve", doc, "ok", "", {}, doc, {"f": np.full(3, float(i))})
    if mode == "append":
        run, s = append_run(root, name, text, "m", rec)
        saved.append([tag, i, run.id])
    else:  # load, add, save: the revision check must refuse a save that would drop the other's run
        s = load_session(Path(root) / name)
        run = s.add_run(rec)
        time.sleep(0.002)
        try:
            s.save(root)
            saved.append([tag, i, run.id])
        except SessionConflict:
            conflicts += 1
print(json.dumps({"saved": saved, "conflicts": conflicts}))
"""


@pytest.mark.slow  # real processes, repeated
@pytest.mark.parametrize("mode", ["append", "load-save"])
def test_two_processes_saving_into_one_session_50_times_lose_nothing(sess, mode):
    root, path = sess
    (root / "model.toml").write_text(TEXT)
    go = root / "go"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", WORKER, str(root), "s1", tag, mode, "50", str(go)],
            env=ENV,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for tag in ("a", "b")
    ]
    time.sleep(0.3)
    go.touch()
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err[-2000:]
        outs.append(json.loads(out.strip().splitlines()[-1]))
    final = load_session(path)  # opens: every referenced file is there
    kept = {(r.settings.get("tag"), r.settings.get("i")): r for r in final.runs[1:]}
    claimed = [tuple(x) for o in outs for x in o["saved"]]
    # every save that reported success is in the session, with its arrays, under the id it printed
    for tag, i, rid in claimed:
        assert (tag, i) in kept, f"run {tag}{i} reported saved as {rid} but lost"
        assert kept[(tag, i)].id == rid
        np.testing.assert_array_equal(kept[(tag, i)].arrays["f"], np.full(3, float(i)))
    assert len(final.runs) == 1 + len(claimed) and final.revision == 1 + len(claimed)
    if mode == "append":
        assert len(claimed) == 100  # appends never conflict: both processes' 50 runs all land
    else:
        assert len(claimed) + sum(o["conflicts"] for o in outs) == 100 and len(claimed) >= 50
    # no orphan: the runs folder holds exactly the referenced files, and no temporary file
    files = {f"runs/{f.name}" for f in (path / "runs").iterdir()}
    assert files == {r.arrays_file for r in final.runs}


def test_the_cli_appends_under_the_lock(tmp_path):
    """Two `workbench ... --session X` at once on an existing X both keep their run."""
    model = tmp_path / "m.toml"
    model.write_text(TEXT)
    rec = record(1)
    append_run(tmp_path, "x", TEXT, str(model), rec)
    with S.session_lock(tmp_path, "x"):  # a save in progress elsewhere: the appender waits for it
        p = subprocess.Popen(
            [
                sys.executable,
                "-c",
                "from workbench.sessions import append_run; import numpy as np; "
                "from workbench.runs import RunRecord; "
                f"append_run({str(tmp_path)!r}, 'x', open({str(model)!r}).read(), 'm', "
                "RunRecord('dsm', arrays={'p': np.zeros(2)}))",
            ],
            env=ENV,
        )
        time.sleep(1.0)
        assert p.poll() is None and len(load_session(tmp_path / "x").runs) == 1
    assert p.wait(timeout=60) == 0
    assert [r.kind for r in load_session(tmp_path / "x").runs] == ["solve", "dsm"]


def test_an_append_leaves_the_saved_runs_files_and_entries_as_they_were(sess, monkeypatch):
    """An append checks every run as a load does but decompresses none of the saved arrays:
    their files and manifest entries (shapes included) stay as they were, and a load reads
    them back."""
    root, path = sess
    before = json.loads((path / "manifest.json").read_text())["runs"][0]
    data = (path / before["arrays"]).read_bytes()
    loads = []
    real = np.load
    monkeypatch.setattr(np, "load", lambda *a, **k: loads.append(a[0]) or real(*a, **k))
    run, saved = append_run(root, "s1", TEXT, "m", record(1, n=7, kind="dsm"))
    assert loads == []  # nothing decompressed
    assert saved.runs[0].arrays == {} and saved.runs[0].array_shapes == {"f": [4], "t": [4]}
    monkeypatch.undo()
    after = json.loads((path / "manifest.json").read_text())["runs"]
    assert after[0] == before and (path / before["arrays"]).read_bytes() == data
    assert after[1]["array_shapes"] == {"f": [7], "t": [7]}
    back = load_session(path)
    np.testing.assert_array_equal(back.runs[0].arrays["f"], np.arange(4.0))
    np.testing.assert_array_equal(back.runs[1].arrays["f"], np.arange(7.0) + 1)
    # a damaged saved run is still refused by the append, before anything is written: a file
    # that is no zip, and one whose compressed data is damaged past the array headers (which a
    # load refuses: the append must not report saved what cannot be opened again)
    noise = np.random.default_rng(0).normal(size=20000)  # 160 kB that do not compress away
    append_run(root, "s1", TEXT, "m", RunRecord("dsm", arrays={"p": noise}))
    f = path / load_session(path).runs[2].arrays_file
    good = f.read_bytes()
    bad = bytearray(good)
    i = len(good) // 2  # deep in the member's compressed data, far past its array header
    bad[i : i + 40] = bytes(b ^ 0xFF for b in bad[i : i + 40])
    for damaged in (b"not a zip", bytes(bad)):
        f.write_bytes(damaged)
        with pytest.raises(SessionError, match="corrupt"):
            load_session(path)
        with pytest.raises(SessionError, match="corrupt"):
            append_run(root, "s1", TEXT, "m", record(2))
        assert len(json.loads((path / "manifest.json").read_text())["runs"]) == 3


def test_a_clean_up_never_deletes_a_referenced_file(sess):
    root, path = sess
    a, b = load_session(path), load_session(path)
    a.add_run(record(1, kind="dsm"))
    a.save(root)
    b.add_run(record(2, kind="dsm"))
    with pytest.raises(S.SessionConflict):
        b.save(root)
    s = load_session(path)  # a's files are all there
    assert [r.summary["i"] for r in s.runs] == [0, 1]


def test_stale_temporary_files_of_a_killed_save_are_removed_by_the_next_save(sess):
    root, path = sess
    # every save holds the lock: a manifest or run temporary found under it is a dead save's,
    # whatever its age
    stale = [path / ".manifest.json.abc123xy.tmp", path / "runs" / ".run-0002.npz.k1l2m3n4.tmp"]
    (path / "recordings").mkdir()
    fresh = (
        path / "recordings" / ".run-0003.rrd.zzzzzzzz.tmp"
    )  # a recording is written without the lock: young, it may be live
    foreign = path / "runs" / "notes.tmp"  # not one of our names: never touched
    for f in [*stale, fresh, foreign]:
        f.write_bytes(b"half")
    with S.session_lock(root, path.name):  # a live holder: the load leaves them alone
        load_session(path)
    assert all(f.exists() for f in stale)
    s = load_session(path)  # unlocked: the next open removes them
    assert not any(f.exists() for f in stale) and fresh.exists() and foreign.exists()
    s.add_run(record(1, kind="dsm"))
    s.save(root)
    assert fresh.exists() and foreign.exists()


def test_a_killed_save_leaves_the_previous_version_and_the_next_save_recovers(sess):
    root, path = sess
    script = (
        "import os, numpy as np\nfrom workbench import sessions as S, atomic\n"
        "from workbench.runs import RunRecord\n"
        "real = os.replace\n"
        "def die(a, b):\n    if str(b).endswith('manifest.json'): os._exit(9)\n    return real(a, "
        "b)\n"
        "atomic.os.replace = die\n"
        f"s = S.load_session({str(path)!r}); s.add_run(RunRecord('dsm', arrays={{'p': "
        f"np.ones(2)}})); s.save({str(root)!r})\n"
    )
    assert subprocess.run([sys.executable, "-c", script], env=ENV).returncode == 9
    leftovers = [f for f in path.rglob(".*.tmp")]
    assert leftovers  # the kill left its temporary manifest
    assert len(load_session(path).runs) == 1  # the previous version, whole
    assert not list(path.rglob(".*.tmp"))  # and that open removed the dead save's temporaries
    s = load_session(path)
    s.add_run(record(3, kind="dsm"))
    s.save(root)
    assert not list(path.rglob(".*.tmp"))
    assert {f"runs/{f.name}" for f in (path / "runs").iterdir()} == {
        r.arrays_file for r in load_session(path).runs
    }


# -------------------------------------------------------------------- run ids
@pytest.mark.parametrize(
    "rid", ["../../../x", "/tmp/abs", "run-0001/../../y", "run-1", "", 7, "run-0001\n"]
)
def test_a_bad_run_id_is_refused_on_load(sess, rid):
    root, path = sess
    doc = json.loads((path / "manifest.json").read_text())
    doc["runs"][0]["id"] = rid
    (path / "manifest.json").write_text(json.dumps(doc))
    with pytest.raises(SessionError, match="run id"):
        load_session(path)


def test_record_cannot_write_outside_the_session(sess, tmp_path_factory):
    from workbench.cli import main

    root, path = sess
    doc = json.loads((path / "manifest.json").read_text())
    doc["runs"][0]["id"] = "../../../escaped"
    (path / "manifest.json").write_text(json.dumps(doc))
    assert main(["record", str(path)]) == 2
    assert not list(root.parent.rglob("escaped*"))
    # a recordings/ folder that is a link is refused, nothing written through it
    doc["runs"][0]["id"] = "run-0001"
    (path / "manifest.json").write_text(json.dumps(doc))
    target = tmp_path_factory.mktemp("target")
    os.symlink(target, path / "recordings")
    with pytest.raises(SessionError, match="link"):
        S.session_file(path, "recordings", "run-0001.rrd")
    assert not list(target.iterdir())


# ---------------------------------------------------------------------- links
def test_a_linked_runs_folder_is_never_followed(sess, tmp_path_factory):
    root, path = sess
    target = tmp_path_factory.mktemp("victim")
    (target / "precious.npz").write_bytes(b"keep me")
    (target / "run-0001.npz").write_bytes((path / "runs" / "run-0001.npz").read_bytes())
    (path / "runs" / "run-0001.npz").unlink()
    (path / "runs").rmdir()
    os.symlink(target, path / "runs")
    with pytest.raises(SessionError, match="link"):  # no read through it
        load_session(path)
    s = Session(name="s1", model_text=TEXT)
    s._loaded_revision = 1
    s.add_run(record(1, kind="dsm"))
    with pytest.raises(SessionError, match="link"):  # no write through it, no clean-up in it
        s.save(root)
    assert sorted(f.name for f in target.iterdir()) == ["precious.npz", "run-0001.npz"]
    assert (target / "precious.npz").read_bytes() == b"keep me"
    assert (
        list_sessions(root)[0]["ok"] is True
    )  # the manifest itself is fine: listed, opening refused


def test_a_linked_array_file_is_refused(sess, tmp_path_factory):
    root, path = sess
    target = tmp_path_factory.mktemp("t") / "x.npz"
    os.replace(path / "runs" / "run-0001.npz", target)
    os.symlink(target, path / "runs" / "run-0001.npz")
    with pytest.raises(SessionError, match="link"):
        load_session(path)


def test_export_never_zips_what_a_link_points_to(sess, tmp_path_factory, tmp_path):
    root, path = sess
    secret = tmp_path_factory.mktemp("secret")
    (secret / "id_rsa").write_text("PRIVATE")
    os.symlink(secret / "id_rsa", path / "stolen.txt")
    os.symlink(secret, path / "recordings")
    dest = S.export_session(root, "s1", tmp_path / "out.zip")
    with zipfile.ZipFile(dest) as z:
        names = z.namelist()
        assert sorted(names) == ["s1/manifest.json", "s1/runs/run-0001.npz"]
        assert all(b"PRIVATE" not in z.read(n) for n in names)


# ---------------------------------------------------------------- zip bombs
def _bomb(path, shape, dtype="<f8"):
    """An .npz member whose header declares ``shape`` but whose body is a few bytes (or a
    highly compressible run of zeros): tiny on disk, huge if decompressed blindly."""
    import io

    from numpy.lib import format as npf

    hdr = io.BytesIO()
    npf.write_array_header_1_0(hdr, {"descr": dtype, "fortran_order": False, "shape": shape})
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        with zf.open("f.npy", "w", force_zip64=True) as fh:
            fh.write(hdr.getvalue())
            fh.write(b"\0" * (1 << 20))  # 1 MB of zeros: compresses to about 1 kB
    return path


def test_a_zip_bomb_is_refused_from_its_header(sess):
    root, path = sess
    f = path / "runs" / "run-0001.npz"
    _bomb(f, (1_000_000_000,))  # declares 8 GB of float64
    assert f.stat().st_size < 100_000
    doc = json.loads((path / "manifest.json").read_text())
    doc["runs"][0]["array_shapes"] = {}
    (path / "manifest.json").write_text(json.dumps(doc))
    with pytest.raises(SessionError, match="GB of arrays.*before decompressing"):
        load_session(path)


def test_a_member_declaring_more_bytes_than_its_array_is_refused(sess):
    root, path = sess
    _bomb(path / "runs" / "run-0001.npz", (4,))  # a 32-byte array in a 1 MB member
    with pytest.raises(SessionError, match="declares"):
        load_session(path)


def test_a_header_shape_against_the_manifest_is_checked_before_reading(sess):
    root, path = sess
    _bomb(
        path / "runs" / "run-0001.npz", (131072,)
    )  # exactly the body's size: a valid member, wrong shape
    with pytest.raises(SessionError, match="has shape"):
        load_session(path)


# ------------------------------------------------------------- crafted manifests
def test_a_deeply_nested_manifest_is_listed_as_bad_alone(sess):
    root, path = sess
    Session(name="good", model_text=TEXT).save(root)
    (root / "deep").mkdir()
    (root / "deep" / "manifest.json").write_text(
        '{"schema": 2, "x": ' + "[" * 100000 + "]" * 100000 + "}"
    )
    (root / "mid").mkdir()
    (root / "mid" / "manifest.json").write_text('{"schema": 2, "x": ' + "[" * 200 + "]" * 200 + "}")
    rows = {r["name"]: r for r in list_sessions(root)}
    assert rows["good"]["ok"] and rows["s1"]["ok"]
    assert not rows["deep"]["ok"] and "nested" in rows["deep"]["error"]
    assert not rows["mid"]["ok"] and "nested" in rows["mid"]["error"]
    r = subprocess.run(
        [sys.executable, "-m", "workbench", "sessions", "list", "--sessions-root", str(root)],
        capture_output=True,
        text=True,
        env=ENV,
    )
    assert (
        r.returncode == 0
        and "UNREADABLE" in r.stdout
        and "good" in r.stdout
        and "Traceback" not in r.stderr
    )


@pytest.mark.parametrize(
    "patch,match",
    [
        (lambda d: d["runs"][0].update(settings=[1]), "settings"),
        (lambda d: d["runs"][0].update(summary="x"), "summary"),
        (lambda d: d["runs"].append(dict(d["runs"][0])), "twice"),
        (lambda d: d["runs"][0].update(arrays="runs/../../x.npz"), "not a run file"),
    ],
)
def test_crafted_run_records_are_refused(sess, patch, match):
    root, path = sess
    doc = json.loads((path / "manifest.json").read_text())
    patch(doc)
    (path / "manifest.json").write_text(json.dumps(doc))
    with pytest.raises(SessionError, match=match):
        load_session(path)


def test_a_huge_manifest_is_refused_by_size(sess, monkeypatch):
    root, path = sess
    monkeypatch.setattr(S.files, "MAX_MANIFEST_BYTES", 1000)
    with pytest.raises(SessionError, match="larger than"):
        load_session(path)


# ---------------------------------------------------------------------- names
@pytest.mark.parametrize("name", ["what-if\n", "x ", " x", "x\t", "", "a\nb"])
def test_names_with_whitespace_or_empty_are_refused(tmp_path, name):
    with pytest.raises(SessionError):
        S.session_path(tmp_path, name)


@pytest.mark.parametrize("name", ["", "bad\n", "../x"])
def test_cli_refuses_a_bad_session_name_before_any_work(tmp_path, name):
    model = tmp_path / "m.toml"
    model.write_text(TEXT)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "workbench",
            "dsm",
            str(model),
            "--session",
            name,
            "--sessions-root",
            str(tmp_path / "s"),
        ],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=120,
    )
    assert (
        r.returncode == 2 and "session name" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    )
    assert "homotopy step" not in r.stdout  # refused before the DSM started
    assert not (tmp_path / "s").exists() or not any((tmp_path / "s").iterdir())


def test_the_dashboard_appends_under_the_lock_and_keeps_unsaved_runs(tmp_path):
    """A save from the page re-reads the session under its lock (a CLI run saved meanwhile is
    kept), and a refused save keeps the page's runs for another try."""
    from workbench.app.dashboard import DashboardSession

    ds = DashboardSession(ROOT / "models" / "paper-feeder.toml", tmp_path)
    try:
        text = ds.state.model_text()
        append_run(
            tmp_path,
            "page",
            text,
            "cli",
            RunRecord("dsm", summary={"i": 1}, arrays={"p": np.zeros(14)}),
        )
        ds.session_panel.pending = [
            (RunRecord("dsm", summary={"i": 2}, arrays={"p": np.ones(14)}), text)
        ]
        ds.session_panel.session_name.value = "page"
        ds.save()
        assert "Saved session page" in ds.run_panel.status.object and ds.session_panel.pending == []
        assert [r.summary["i"] for r in load_session(tmp_path / "page").runs] == [1, 2]
        Session(name="other", model_text="name = 'another model'").save(tmp_path)
        ds.session_panel.pending = [
            (RunRecord("dsm", summary={"i": 3}, arrays={"p": np.ones(14)}), text)
        ]
        ds.session_panel.session_name.value = "other"
        ds.save()
        assert (
            "Not saved" in ds.run_panel.status.object
            and "another model" in ds.run_panel.status.object
        )
        assert len(ds.session_panel.pending) == 1  # not lost: a save under another name can follow
        ds.session_panel.session_name.value = "page"
        ds.save()
        assert [r.summary["i"] for r in load_session(tmp_path / "page").runs] == [1, 2, 3]
    finally:
        ds.close()


QUICK = (
    TEXT.replace('coordinates = ["y2", "y4", "xt"]', 'coordinates = ["s1", "s2", "s3"]')
    .replace('xt = "horizontal"', 'xt = "horizontal"\ns1 = "throw"\ns2 = "throw"\ns3 = "throw"')
    .replace('mode = "auto"', 'mode = "none"')
    .replace("sigma = 30.0 ", "sigma = 0.0 ")
    .replace("duration = 0.3 ", "duration = 0.05")
    .replace("soft_start_periods = 3.0", "soft_start_periods = 0.5")
)


@pytest.mark.slow  # real processes, repeated
def test_two_cli_solves_into_one_existing_session_at_once_both_land(tmp_path):
    """The issue's own case: two `workbench solve MODEL --session X` at once on an existing X."""
    model = tmp_path / "quick.toml"
    model.write_text(QUICK)
    args = [
        sys.executable,
        "-m",
        "workbench",
        "solve",
        str(model),
        "--session",
        "x",
        "--sessions-root",
        str(tmp_path / "s"),
    ]
    assert subprocess.run(args, capture_output=True, env=ENV).returncode == 0
    procs = [
        subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    ids = sorted(re.search(r"saved as (run-\d+)", o).group(1) for o, _ in outs)
    s = load_session(tmp_path / "s" / "x")
    assert ids == ["run-0002", "run-0003"] and [r.id for r in s.runs] == [
        "run-0001",
        "run-0002",
        "run-0003",
    ]
    assert s.revision == 3 and all(r.arrays["f"].shape[1] == 3 for r in s.runs)


def test_stale_recording_temporaries_are_removed_too(sess):
    root, path = sess
    (path / "recordings").mkdir()
    stale = path / "recordings" / ".run-0001.rrd.abcd1234.tmp"
    stale.write_bytes(b"x")
    old = time.time() - 2 * S.STALE_TMP_SECONDS
    os.utime(stale, (old, old))
    s = load_session(path)
    s.add_run(record(1, kind="dsm"))
    s.save(root)
    assert not stale.exists()


@pytest.mark.parametrize("how", ["huge-int", "bad-summary"])
def test_replay_of_a_crafted_manifest_never_gives_a_traceback(sess, how):
    root, path = sess
    text = (path / "manifest.json").read_text()
    if how == "huge-int":
        text = text.replace('"revision": 1', '"revision": 1' + "0" * 5000)
    else:
        doc = json.loads(text)
        doc["runs"][0]["summary"] = {"errors": {"y2": 3}, "outputs": ["y2"]}
        doc["runs"].append(
            dict(
                doc["runs"][0],
                id="run-0002",
                kind="study",
                summary={"dsm": []},
                arrays=None,
                array_shapes={},
            )
        )
        text = json.dumps(doc)
    (path / "manifest.json").write_text(text)
    r = subprocess.run(
        [sys.executable, "-m", "workbench", "replay", str(path)],
        capture_output=True,
        text=True,
        env=ENV,
    )
    assert "Traceback" not in r.stderr
    if how == "huge-int":
        assert (
            r.returncode == 2 and "corrupt" in r.stderr and len(r.stderr.strip().splitlines()) == 1
        )
    else:
        assert r.returncode == 0 and r.stdout.count("saved summary incomplete") == 2


def test_an_export_into_the_session_itself_is_refused(sess):
    root, path = sess
    with pytest.raises(SessionError, match="inside the session"):
        S.export_session(root, "s1", path / "self.zip")
    with pytest.raises(SessionError, match="inside the session"):
        S.export_session(root, "s1", path / "runs" / "deeper" / "self.zip")
    assert sorted(p.name for p in path.rglob("*")) == ["manifest.json", "run-0001.npz", "runs"]
