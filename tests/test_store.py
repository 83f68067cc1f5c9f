"""The redefinition store (``workbench.store``): cold results kept on disk and read by the next
process, the same numbers as a search; warm ones never kept; bad entries are misses."""

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from workbench.store import ENV, RedefinitionStore, code_version

ROOT = Path(__file__).resolve().parents[1]


def _cli_solve(tmp_path, store, name):
    out = tmp_path / f"{name}.json"
    env = {**os.environ, ENV: str(store)}
    subprocess.run(
        [sys.executable, "-m", "workbench", "solve", "models/paper-feeder.toml", "--json", out],
        cwd=ROOT,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.read_text())


def _without_timings(doc):
    if isinstance(doc, dict):
        return {
            k: _without_timings(v)
            for k, v in doc.items()
            if k not in ("timings", "seconds", "cached")
        }
    if isinstance(doc, list):
        return [_without_timings(v) for v in doc]
    return doc


def test_a_cold_solve_is_kept_and_the_next_process_reads_the_same_numbers(tmp_path):
    store = tmp_path / "store"
    first = _cli_solve(tmp_path, store, "first")
    files = list(store.glob("*.redef"))
    assert len(files) == 1 and oct(files[0].stat().st_mode & 0o777) == "0o600"
    second = _cli_solve(tmp_path, store, "second")
    assert first["internal_dynamics"]["redefinition"]["cached"] is False
    assert second["internal_dynamics"]["redefinition"]["cached"] is True
    # every figure of the run, exactly (forces' RMS and MAX, errors, poles, floor, ...)
    assert _without_timings(second) == _without_timings(first)


def test_an_edited_designs_result_is_kept_too(tmp_path, paper_design):
    """Every result is a function of its design (no warm start): an edit's result goes to
    disk like the first one, and a new process reads both."""
    from workbench.solver.pipeline.solving import solve

    store = RedefinitionStore(tmp_path)
    solve(paper_design, cache=store)
    k = paper_design.actuators[1]
    edited = replace(
        paper_design,
        actuators=tuple(
            replace(a, stiffness=a.stiffness * 1.01) if a is k else a
            for a in paper_design.actuators
        ),
    )
    first = solve(edited, cache=store)
    assert store.disk_writes == 2 and len(list(tmp_path.glob("*.redef"))) == 2
    fresh = RedefinitionStore(tmp_path)
    again = solve(edited, cache=fresh)
    assert again.redefinition.cached and fresh.disk_hits == 1
    np.testing.assert_array_equal(again.inversion.f, first.inversion.f)


def test_bad_or_foreign_entries_are_misses_and_the_folder_is_bounded(tmp_path, paper_solve):
    red = paper_solve.redefinition
    for key in ("a", "b", "c"):
        store = RedefinitionStore(tmp_path, max_files=2)
        store.put(key, red)
        assert store.disk_writes == 1
    assert len(list(tmp_path.glob("*.redef"))) == 2
    size = RedefinitionStore(tmp_path)._file("c").stat().st_size
    small = RedefinitionStore(tmp_path / "small", max_bytes=int(2.5 * size))  # room for two
    for key in ("a", "b", "c"):
        RedefinitionStore(small.directory, max_bytes=small.max_bytes).put(key, red)
    assert len(list(small.directory.glob("*.redef"))) == 2
    assert small.get("a") is None and small.get("c") is not None  # the oldest went
    two = RedefinitionStore(tmp_path / "two")  # one process's results: all kept
    two.put("a", red)
    two.put("b", red)
    assert two.disk_writes == 2
    reader = RedefinitionStore(tmp_path)
    assert reader.get("c") is not None and reader.disk_hits == 1
    np.testing.assert_array_equal(reader.get("c").S_tilde, red.S_tilde)
    path = reader._file("c")
    path.write_bytes(b"not a pickle")  # a crafted or truncated entry
    assert RedefinitionStore(tmp_path).get("c") is None
    import pickle

    path.write_bytes(pickle.dumps({"S_tilde": [1, 2]}))  # not a redefinition
    assert RedefinitionStore(tmp_path).get("c") is None
    path.write_bytes(pickle.dumps((f"{code_version()} c", red)))  # what the store writes
    os.chmod(path, 0o666)  # somebody else may have written it
    assert RedefinitionStore(tmp_path).get("c") is None
    os.chmod(path, 0o600)
    assert RedefinitionStore(tmp_path).get("c") is not None


def test_another_code_version_reads_nothing_of_this_one(tmp_path, paper_solve, monkeypatch):
    import workbench.store as store_mod

    store = RedefinitionStore(tmp_path)
    store.put("k", paper_solve.redefinition)
    assert RedefinitionStore(tmp_path).get("k") is not None
    monkeypatch.setattr(store_mod, "_VERSION", code_version() + " edited")
    assert RedefinitionStore(tmp_path).get("k") is None


def test_an_unwritable_folder_keeps_the_result_in_memory(tmp_path, paper_solve):
    blocker = tmp_path / "file"
    blocker.write_text("")
    store = RedefinitionStore(blocker / "store")  # its parent is a file: nothing can be made
    store.put("k", paper_solve.redefinition)
    assert store.disk_writes == 0 and store.get("k") is not None


@pytest.mark.parametrize("value", ["", "   "])
def test_no_folder_no_store(monkeypatch, value):
    from workbench.store import default_store

    monkeypatch.setenv(ENV, value)
    assert default_store() is None


def test_a_shared_folder_a_renamed_file_and_a_killed_writer(tmp_path, paper_solve):
    """Nothing read from or written into a folder others may write; a file renamed onto
    another key's name is a miss; a writer's left-over temporary file goes after ten minutes;
    a result that cannot be pickled stays in memory."""
    import time

    red = paper_solve.redefinition
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o777)
    s = RedefinitionStore(shared)
    s.put("k", red)
    assert s.disk_writes == 0 and not list(shared.iterdir()) and s.get("k") is not None
    own = tmp_path / "own"
    RedefinitionStore(own).put("a", red)
    reader = RedefinitionStore(own)
    os.rename(reader._file("a"), reader._file("b"))
    assert reader.get("b") is None and reader.get("a") is None
    stale = own / ".x.redef.abc.tmp"
    stale.write_bytes(b"half")
    os.utime(stale, (time.time() - 3600, time.time() - 3600))
    RedefinitionStore(own).put("c", red)
    assert not stale.exists() and RedefinitionStore(own).get("c") is not None
    broken = replace(red, zeros=(lambda: None,))  # a lambda does not pickle
    w = RedefinitionStore(own)
    w.put("d", broken)  # no error: kept in memory only
    assert w.disk_writes == 0 and w.get("d") is broken


def test_a_helpers_disk_hits_are_not_sent_back_as_its_results(tmp_path, paper_solve):
    """A forked helper's store reads an entry from disk: ``entries`` (what the parent absorbs,
    and so takes as its ``last``) leaves it out, as a hit in the parent never sets ``last``."""
    red = paper_solve.redefinition
    RedefinitionStore(tmp_path).put("k", red)
    helper = RedefinitionStore(tmp_path)
    held = helper.keys()
    assert helper.get("k") is not None and helper.disk_hits == 1
    assert helper.entries(exclude=held) == []
    helper.put("new", red)
    assert [k for k, _ in helper.entries(exclude=held)] == ["new"]


def test_the_dashboard_server_keeps_its_workers_results_in_the_users_cache(tmp_path, monkeypatch):
    """``workbench serve`` without WORKBENCH_CACHE_DIR gives its workers the user's cache
    folder; an empty value (as the benchmarks set) keeps the store off."""
    import workbench.app.server as server
    from workbench.cli import main
    from workbench.store import default_store, user_cache_dir

    monkeypatch.setattr(server, "serve", lambda *a, **k: None)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv(ENV, raising=False)
    assert main(["serve"]) == 0
    assert os.environ[ENV] == str(tmp_path / "xdg" / "feeder-workbench" / "redefinitions")
    assert os.environ[ENV] == str(user_cache_dir())
    assert default_store().directory == user_cache_dir()
    monkeypatch.setenv(ENV, "")
    assert main(["serve"]) == 0
    assert os.environ[ENV] == "" and default_store() is None


_READ_SELECTION = """
import json, sys
import workbench.solver.dsm.study as study
from workbench.modelfile import load_model
from workbench.store import RedefinitionStore

def refuse(*a, **k):
    raise AssertionError("the DSM ran: the stored selection was not read")

study.select_modification = refuse
store = RedefinitionStore(sys.argv[1])
dsm, record = study.cached_selection(load_model("models/paper-feeder.toml"), store)
print(json.dumps({"p": dsm.p.tolist(), "winner": record["winner"]}))
"""


def test_a_studys_dsm_selection_is_kept_and_the_next_process_reads_it(tmp_path, paper_study):
    """The study's DSM selection (the DSM has no warm start: every one is a cold one) goes to
    the store by the design's content; another process reads it instead of running the DSM,
    the same modification exactly; a file holding another key or another object is a miss."""
    from workbench.modelfile import load_model
    from workbench.solver.dsm.selection import cached_selection
    from workbench.solver.model.content import content_hash

    design = load_model(ROOT / "models" / "paper-feeder.toml")
    store = RedefinitionStore(tmp_path)
    dsm, record = cached_selection(design, store)
    (path,) = tmp_path.glob("*.dsm")
    assert oct(path.stat().st_mode & 0o777) == "0o600" and store.disk_writes == 1
    # the study's own modification, computed without the store (``paper_study``)
    np.testing.assert_array_equal(dsm.p, paper_study.dsm.p)
    out = subprocess.run(
        [sys.executable, "-c", _READ_SELECTION, str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    read = json.loads(out)
    assert read["p"] == dsm.p.tolist() and read["winner"] == record["winner"]
    key = content_hash(design)
    assert RedefinitionStore(tmp_path).has_selection(key)
    # renamed onto another design's key, or a redefinition in its place: a miss
    other = replace(design, beam=replace(design.beam, EI=design.beam.EI * 1.01))
    os.rename(path, store._file(f"dsm {content_hash(other)}", "dsm"))
    assert RedefinitionStore(tmp_path).get_selection(content_hash(other)) is None
    assert RedefinitionStore(tmp_path).get_selection(key) is None
    import pickle

    wrong = store._file(f"dsm {key}", "dsm")
    wrong.write_bytes(pickle.dumps((f"{code_version()} dsm {key}", paper_study.original)))
    os.chmod(wrong, 0o600)
    assert RedefinitionStore(tmp_path).get_selection(key) is None
    wrong.write_bytes(pickle.dumps((f"{code_version()} dsm {key}", (dsm, record))))
    assert RedefinitionStore(tmp_path).get_selection(key)[0].p.tolist() == dsm.p.tolist()
    wrong.write_bytes(pickle.dumps((np.arange(3), (dsm, record))))  # a key that is no string
    assert RedefinitionStore(tmp_path).get_selection(key) is None
    # ``has_selection`` (whether the trade-off computes a bound's DSM beside another): only a
    # file ``get_selection`` would open counts, and it never raises
    wrong.unlink()
    elsewhere = tmp_path.parent / f"{tmp_path.name}-target"
    elsewhere.write_bytes(pickle.dumps((f"{code_version()} dsm {key}", (dsm, record))))
    os.symlink(elsewhere, wrong)  # a link is never followed
    assert not RedefinitionStore(tmp_path).has_selection(key)
    assert RedefinitionStore(tmp_path).get_selection(key) is None
    wrong.unlink()
    os.mkdir(wrong)  # a folder so named: no entry, and trimming goes past it
    assert not RedefinitionStore(tmp_path).has_selection(key)
    RedefinitionStore(tmp_path, max_files=0).put_selection("x", (dsm, record))
    assert wrong.is_dir() and [p for p in tmp_path.glob("*.dsm") if p.is_file()] == []
    assert not RedefinitionStore(tmp_path / "missing").has_selection(key)
    os.rmdir(wrong)
    RedefinitionStore(tmp_path).put_selection(key, (dsm, record))
    assert RedefinitionStore(tmp_path).has_selection(key)
    os.chmod(tmp_path, 0o777)  # a folder others may write into: nothing in it counts
    try:
        assert not RedefinitionStore(tmp_path).has_selection(key)
        assert RedefinitionStore(tmp_path).get_selection(key) is None
    finally:
        os.chmod(tmp_path, 0o700)
