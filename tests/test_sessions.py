"""Sessions: round trip, migration, bad input, save conflicts, atomic saves, replay."""

import copy
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from workbench import sessions as S
from workbench.cli import main
from workbench.runs import execute
from workbench.sessions import Session, SessionConflict, SessionError, load_session, replay

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "tests" / "data" / "sessions"
TEXT = (ROOT / "models" / "paper-feeder.toml").read_text()
QUICK = (
    TEXT.replace('coordinates = ["y2", "y4", "xt"]', 'coordinates = ["s1", "s2", "s3"]')
    .replace('xt = "horizontal"', 'xt = "horizontal"\ns1 = "throw"\ns2 = "throw"\ns3 = "throw"')
    .replace('mode = "auto"', 'mode = "none"')
    .replace("sigma = 30.0 ", "sigma = 0.0 ")
    .replace("duration = 0.3 ", "duration = 0.05")
    .replace("soft_start_periods = 3.0", "soft_start_periods = 0.5")
)


@pytest.fixture(scope="module")
def quick_runs():
    """The quick model's solve and DSM, computed once for the module's sessions."""
    design = Session(name="q", model_text=QUICK, model_source="quick.toml").design()
    return execute(design, "solve"), execute(design, "dsm")


@pytest.fixture
def saved(tmp_path, quick_runs):
    s = Session(name="what-if_1", model_text=QUICK, model_source="quick.toml")
    for record in copy.deepcopy(quick_runs):  # each test its own records to change
        s.add_run(record)
    s.save(tmp_path)
    return tmp_path, s


def test_round_trip(saved):
    root, s = saved
    t = load_session(root / "what-if_1")
    assert (
        t.revision == 1 and t.model_text == QUICK and [r.kind for r in t.runs] == ["solve", "dsm"]
    )
    for a, b in zip(s.runs, t.runs, strict=True):
        assert a.summary == json.loads(json.dumps(b.summary))
        assert set(a.arrays) == set(b.arrays)
        for k in a.arrays:
            np.testing.assert_array_equal(a.arrays[k], b.arrays[k])
    doc = json.loads((root / "what-if_1" / "manifest.json").read_text())
    assert (
        doc["schema"] == S.SCHEMA and doc["model"]["text"] == QUICK and "workbench_version" in doc
    )
    # a second save bumps the revision and keeps the run files
    t.add_run(execute(t.design(), "solve", {"integrator": "exact"}))
    t.save(root)
    u = load_session(root / "what-if_1")
    assert (
        u.revision == 2
        and len(u.runs) == 3
        and len(list((root / "what-if_1" / "runs").glob("*.npz"))) == 3
    )


def test_replay_without_and_with_recompute(saved):
    root, _ = saved
    s = load_session(root / "what-if_1")
    assert all(e["differences"] is None for e in replay(s))
    assert all(e["differences"] == [] for e in replay(s, recompute=True))
    # a changed saved number is reported as a difference
    s.runs[0].summary["errors"]["s1"]["rms"] *= 1.01
    diffs = replay(s, recompute=True)[0]["differences"]
    assert any("errors.s1.rms" in d for d in diffs)


def test_older_schema_is_migrated(tmp_path):
    shutil.copytree(FIXTURES / "v1-dsm", tmp_path / "v1-dsm")
    s = load_session(tmp_path / "v1-dsm")
    assert s.revision == 0 and s.runs[0].kind == "dsm" and s.runs[0].status == "ok"
    assert s.runs[0].arrays["p"].shape == (14,)
    assert replay(s, recompute=True)[0]["differences"] == []
    s.save(tmp_path)  # saving writes the current schema
    assert json.loads((tmp_path / "v1-dsm" / "manifest.json").read_text())["schema"] == S.SCHEMA


def test_dsm_parameters_are_compared_within_their_bound_span_and_costs_strictly():
    """Replay across machines: a DSM parameter moved within SPAN_TOL of its variable's bound
    span (a nearly flat direction of Eq. 21, another CPU's rounding) is no difference; beyond
    it, or a cost moved by 1e-5 relative, is one."""
    s = load_session(FIXTURES / "v1-dsm")
    design = s.design()
    spans = S._spans(design)
    assert spans["ma1"] == 10.0 and spans["m2"] == 3.0 and spans["kx"] == 630000.0
    saved = s.runs[0].summary
    order = [v.name for v in design.dsm.variables]

    def moved(path, by):
        doc = json.loads(json.dumps(saved))
        node = doc
        *head, last = path
        for k in head:
            node = node[k]
        node[last] += by
        return doc

    assert S.compare_summaries(saved, json.loads(json.dumps(saved)), spans=spans) == []
    for path, name in (
        (("parameters", "ma1", "modified"), "ma1"),
        (("parameters", "m2", "change"), "m2"),
        (("dsm", "steps", 0, "p", "kx"), "kx"),
    ):
        within = moved(path, 0.5 * S.SPAN_TOL * spans[name])
        assert S.compare_summaries(saved, within, spans=spans) == [], path
        beyond = moved(path, 2 * S.SPAN_TOL * spans[name])
        (d,) = S.compare_summaries(saved, beyond, spans=spans)
        assert name in d and "bound span" in d
        # without the spans the same change of a parameter is a difference (rtol 1e-6)
        assert S.compare_summaries(saved, within) != []
    cost = saved["dsm"]["cost_final"]
    (d,) = S.compare_summaries(saved, moved(("dsm", "cost_final"), 1e-5 * cost), spans=spans)
    assert d.startswith("dsm.cost_final:")
    (d,) = S.compare_summaries(saved, moved(("dsm", "steps", 3, "cost"), 1e-5 * cost), spans=spans)
    assert d.startswith("dsm.steps[3].cost:")
    # the p array: per variable within its span
    p = s.runs[0].arrays["p"]
    q = p.copy()
    q[order.index("ma1")] += 0.5 * S.SPAN_TOL * spans["ma1"]
    assert S.compare_arrays({"p": p}, {"p": q}, order=order, spans=spans) == []
    q[order.index("m2")] += 2 * S.SPAN_TOL * spans["m2"]
    (d,) = S.compare_arrays({"p": p}, {"p": q}, order=order, spans=spans)
    assert "m2" in d and "ma1" not in d


def test_the_v1_fixture_replays_within_tolerance_with_another_blas_kernel():
    """Another CPU's rounding on this one: OpenBLAS's Sandybridge kernels move the DSM's
    parameters along the flat directions (beyond rtol 1e-6, within the span tolerance) and
    keep its costs; the replay says so without a difference."""
    env = {
        **os.environ,
        "OPENBLAS_CORETYPE": "Sandybridge",
        "OPENBLAS_NUM_THREADS": "1",
    }
    r = subprocess.run(
        [sys.executable, "-m", "workbench", "replay", str(FIXTURES / "v1-dsm"), "--recompute"],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr
    assert "identical within tolerance" in r.stdout and "bound span" in r.stdout
    assert "Sandybridge" in r.stdout  # the path differs from the fixture's (not recorded)


def test_series_decimated_on_different_grids_are_compared_at_their_common_samples():
    t = np.arange(30001) * 1e-5
    f = np.sin(2 * np.pi * 35 * t)[:, None] * np.array([1.0, 2.0])
    from workbench.runs import decimate

    a = decimate({"t": t, "f": f}, ["t", "f"])
    g = f.copy()
    g[12345] = 3.0  # another peak: another sample kept on the recomputed grid
    b = decimate({"t": t, "f": g}, ["t", "f"])
    assert len(a["t"]) != len(b["t"]) and len(a["t"]) < 1600
    assert S.compare_arrays(a, b) == []  # the samples both hold agree
    assert S.compare_arrays(a, decimate({"t": t, "f": f}, ["t", "f"])) == []
    c = decimate({"t": t, "f": f * (1 + 1e-4)}, ["t", "f"])
    (d,) = S.compare_arrays(a, c)
    assert d.startswith("array f: differs")


def corrupt(root, how):
    p = root / "what-if_1"
    man = p / "manifest.json"
    doc = json.loads(man.read_text())
    if how == "truncated":
        man.write_text(man.read_text()[: len(man.read_text()) // 2])
    elif how == "not-json":
        man.write_text("{'schema': 2,")
    elif how == "future":
        doc["schema"] = S.SCHEMA + 1
        man.write_text(json.dumps(doc))
    elif how == "no-schema":
        del doc["schema"]
        man.write_text(json.dumps(doc))
    elif how == "missing-array":
        (p / doc["runs"][0]["arrays"]).unlink()
    elif how == "mismatched-array":
        doc["runs"][0]["array_shapes"]["f"] = [7, 3]
        man.write_text(json.dumps(doc))
    elif how == "foreign-array-path":
        doc["runs"][0]["arrays"] = "../../etc/passwd"
        man.write_text(json.dumps(doc))
    elif how == "pickled-array":
        np.savez(p / doc["runs"][0]["arrays"], f=np.array([{"a": 1}], dtype=object))
    elif how == "bad-run":
        doc["runs"][0]["kind"] = "rm -rf"
        man.write_text(json.dumps(doc))
    return p


@pytest.mark.parametrize(
    "how,match",
    [
        ("truncated", "corrupt or truncated"),
        ("not-json", "corrupt or truncated"),
        ("future", "newer workbench"),
        ("no-schema", "no integer schema"),
        ("missing-array", "missing"),
        ("mismatched-array", "has shape"),
        ("foreign-array-path", "not a run file"),
        ("pickled-array", "pickle"),
        ("bad-run", "not a run record"),
    ],
)
def test_bad_sessions_are_refused_with_a_reason(saved, how, match):
    root, _ = saved
    p = corrupt(root, how)
    before = {f: f.read_bytes() for f in p.rglob("*") if f.is_file()}
    with pytest.raises(SessionError, match=match):
        load_session(p)
    assert before == {f: f.read_bytes() for f in p.rglob("*") if f.is_file()}  # nothing overwritten


@pytest.mark.parametrize(
    "name", ["../evil", "/abs", "a/b", "..", "spaces here", "x" * 65, "", "naïve", "-lead"]
)
def test_bad_names_are_refused(tmp_path, name):
    with pytest.raises(SessionError):
        S.session_path(tmp_path, name)


def test_links_are_never_followed(saved, tmp_path_factory):
    root, _ = saved
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    shutil.copytree(root / "what-if_1", elsewhere / "real")
    os.symlink(elsewhere / "real", root / "linked")
    with pytest.raises(SessionError, match="link"):
        load_session(root / "linked")
    with pytest.raises(SessionError, match="link"):
        S.session_path(root, "linked")
    assert [r["name"] for r in S.list_sessions(root)] == ["what-if_1"]


def test_a_save_refuses_to_overwrite_a_session_changed_since_loading(saved):
    root, _ = saved
    a = load_session(root / "what-if_1")
    b = load_session(root / "what-if_1")
    a.settings["note"] = "first"
    a.save(root)
    b.settings["note"] = "second"
    with pytest.raises(SessionConflict, match="changed on disk"):
        b.save(root)
    assert load_session(root / "what-if_1").settings["note"] == "first"
    fresh = Session(name="what-if_1", model_text=QUICK)
    with pytest.raises(SessionConflict, match="already exists"):
        fresh.save(root)


def test_a_failed_save_keeps_the_previous_version(saved, monkeypatch):
    root, _ = saved
    before = (root / "what-if_1" / "manifest.json").read_bytes()
    s = load_session(root / "what-if_1")
    s.add_run(execute(s.design(), "dsm"))

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(json, "dump", boom)
    with pytest.raises(OSError):
        s.save(root)
    monkeypatch.undo()
    assert (root / "what-if_1" / "manifest.json").read_bytes() == before
    assert not [
        f for f in (root / "what-if_1").rglob(".*") if f.is_file()
    ]  # no half-written file left
    assert len(load_session(root / "what-if_1").runs) == 2


def test_cli_sessions_commands(saved, tmp_path, capsys):
    root, _ = saved
    r = str(root)
    assert main(["sessions", "list", "--sessions-root", r]) == 0
    assert "what-if_1" in capsys.readouterr().out
    assert main(["sessions", "show", "what-if_1", "--sessions-root", r]) == 0
    assert "run-0002  dsm" in capsys.readouterr().out
    dest = tmp_path / "out" / "exp.zip"
    assert main(["sessions", "export", "what-if_1", str(dest), "--sessions-root", r]) == 0
    with zipfile.ZipFile(dest) as z:
        assert "what-if_1/manifest.json" in z.namelist()
    assert main(["replay", str(root / "what-if_1")]) == 0
    assert main(["sessions", "show", "../x", "--sessions-root", r]) == 2
    corrupt(root, "truncated")
    assert main(["replay", str(root / "what-if_1")]) == 2
    assert "corrupt or truncated" in capsys.readouterr().err
    assert main(["sessions", "delete", "what-if_1", "--sessions-root", r]) == 0
    assert not (root / "what-if_1").exists()


@pytest.mark.slow  # real processes, repeated
def test_cli_records_runs_into_a_session(tmp_path):
    model = tmp_path / "quick.toml"
    model.write_text(QUICK)
    args = [
        sys.executable,
        "-m",
        "workbench",
        "solve",
        str(model),
        "--session",
        "cli-made",
        "--sessions-root",
        str(tmp_path / "s"),
    ]
    for _ in range(2):
        assert subprocess.run(args, capture_output=True, text=True).returncode == 0
    s = load_session(tmp_path / "s" / "cli-made")
    assert s.revision == 2 and len(s.runs) == 2 and s.runs[1].arrays["f"].shape[1] == 3


@pytest.mark.parametrize("kernel", [None, "Sandybridge"])
def test_shipped_paper_study_replays_identically(kernel):
    """On this machine's kernels and on OpenBLAS's Sandybridge ones: the same figures within
    the stated tolerance (the closed-form redefinition moves with round-off only)."""
    env = dict(os.environ)
    if kernel:
        env.update(OPENBLAS_CORETYPE=kernel, OPENBLAS_NUM_THREADS="1")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "workbench",
            "replay",
            str(ROOT / "sessions" / "paper-study"),
            "--recompute",
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr
    assert "identical within tolerance" in r.stdout
    s = load_session(ROOT / "sessions" / "paper-study")
    assert s.runs[0].kind == "study" and s.runs[0].summary["table2"]


def test_a_tradeoff_run_is_saved_and_recomputes_identically(tmp_path, shared_store):
    from workbench.modelfile import load_model
    from workbench.runs import execute
    from workbench.sessions import Session, load_session, replay

    model = Path(__file__).resolve().parents[1] / "models" / "paper-feeder.toml"
    s = Session(name="tr", model_text=model.read_text(), model_source=str(model))
    # the run from the suite's store (its searches' cold results); the replay recomputes cold
    s.add_run(execute(load_model(model), "tradeoff", {"ratios": [3.0]}, cache=shared_store))
    s.save(tmp_path)
    back = load_session(tmp_path / "tr")
    run = back.runs[0]
    assert (
        run.kind == "tradeoff"
        and run.status == "ok"
        and run.summary["tradeoff"][0]["floor_ratio"] <= 3.0 * (1 + 1e-6)
    )
    assert replay(back, recompute=True)[0]["differences"] == []


def test_the_scene_shows_a_sessions_latest_run_with_motion():
    """`workbench view` and the dashboard take a run's motion the same way: a study gives the
    original and the modified design (its Table-1 changes applied), a solve its design."""
    from workbench.app.scene import run_entries
    from workbench.commands.serve import scene_entries

    s = load_session(ROOT / "sessions" / "paper-study")
    (n0, d0, t0, z0), (n1, d1, t1, z1) = scene_entries(s)
    run = s.runs[0]
    assert (n0, n1) == ("original", "modified") and d0 == s.design()
    assert d1 == s.design().with_modification(run.arrays["p"]) and d1 != d0
    assert z1 is run.arrays["modified_z"] and len(t0) == len(z0)
    assert run_entries("solve", {"t": t0, "z": z0}, d0, name="r") == [("r", d0, t0, z0)]
    assert run_entries("dsm", run.arrays, d0) == []


def test_appending_compares_the_designs_not_the_texts(saved):
    """A session written by another version of the writer (keys in another order, defaults
    left out or written) takes new runs of the same design; another design is refused."""
    from workbench.modelfile import dumps_model, loads_model

    root, s = saved
    design = loads_model(QUICK)
    from workbench.runs import RunRecord

    record = s.runs[1]  # the dsm run, appended again

    again = RunRecord(
        kind=record.kind,
        settings=record.settings,
        status=record.status,
        message=record.message,
        timings=record.timings,
        summary=record.summary,
        arrays=record.arrays,
    )
    other_text = dumps_model(design, defaults=False)
    assert other_text != QUICK
    added, sess = S.append_runs(root, "what-if_1", other_text, "quick.toml", [again])
    assert len(sess.runs) == 3 and added[0].kind == "dsm"
    changed = dumps_model(design.with_changes(name="another"))
    with pytest.raises(SessionError, match="holds another model"):
        S.append_runs(root, "what-if_1", changed, "other.toml", [again])


def test_every_run_keeps_its_own_design_in_order_and_replays_with_it(tmp_path):
    """Issue 31: a notebook's runs each carry the design they were computed with; the
    session's model is the one being edited; replay recomputes each run with its own design
    (with the session's model, the first run would differ) and a run is deleted on purpose."""
    other = QUICK.replace("frequency_hz = 35.0", "frequency_hz = 36.0")
    edited = QUICK.replace("EI = 1.93e5 ", "EI = 2.0e5 ")
    assert other != QUICK and edited != QUICK
    solve_a = execute(Session(name="a", model_text=QUICK).design(), "solve")
    solve_b = execute(Session(name="b", model_text=other).design(), "solve")
    S.append_runs(
        tmp_path, "nb", edited, "page", [solve_a, solve_b], models=[QUICK, other]
    )  # two runs of one kind: both kept, in order
    s = load_session(tmp_path / "nb")
    assert s.model_text == edited
    assert [(r.id, r.kind, r.model_text) for r in s.runs] == [
        ("run-0001", "solve", QUICK),
        ("run-0002", "solve", other),
    ]
    manifest = json.loads((tmp_path / "nb" / "manifest.json").read_text())
    assert manifest["schema"] == S.SCHEMA == 3
    assert manifest["runs"][1]["model"]["text"] == other
    r = subprocess.run(
        [sys.executable, "-m", "workbench", "replay", str(tmp_path / "nb"), "--recompute"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr
    assert r.stdout.count("identical within tolerance") == 2
    # a session holding another model is refused unless the page that opened it saves
    with pytest.raises(SessionError, match="another model"):
        S.append_runs(tmp_path, "nb", QUICK, "cli", [solve_a])
    S.delete_run(tmp_path, "nb", "run-0001")
    s = load_session(tmp_path / "nb")
    assert [r.id for r in s.runs] == ["run-0002"] and s.runs[0].model_text == other
    assert [p.name for p in (tmp_path / "nb" / "runs").iterdir()] == ["run-0002.npz"]
    with pytest.raises(SessionError, match="no run 'run-0001'"):
        S.delete_run(tmp_path, "nb", "run-0001")


def test_a_schema_2_session_is_migrated_each_run_taking_the_sessions_model(tmp_path):
    """The v2-dsm fixture was written by the schema-2 workbench: its run gets the session's
    model as its own design, replays identically, and a save writes schema 3."""
    shutil.copytree(FIXTURES / "v2-dsm", tmp_path / "v2-dsm")
    raw = json.loads((tmp_path / "v2-dsm" / "manifest.json").read_text())
    assert raw["schema"] == 2 and "model" not in raw["runs"][0]
    s = load_session(tmp_path / "v2-dsm")
    assert s.runs[0].model_text == raw["model"]["text"] == s.model_text
    assert replay(s, recompute=True)[0]["differences"] == []
    s.save(tmp_path)
    doc = json.loads((tmp_path / "v2-dsm" / "manifest.json").read_text())
    assert doc["schema"] == 3 and doc["runs"][0]["model"]["text"] == s.model_text


def test_cli_sessions_look_where_the_dashboard_saves_and_delete_a_run(
    saved, tmp_path, monkeypatch, capsys
):
    """Issue 31, item 8: `workbench sessions list` reads user-sessions/ by default (serve's
    --sessions-root default) and shows the shipped sessions apart; delete-run removes one run."""
    root, _ = saved
    work = tmp_path / "work"
    work.mkdir()
    shutil.copytree(root / "what-if_1", work / "user-sessions" / "what-if_1")
    monkeypatch.chdir(work)
    assert main(["sessions", "list"]) == 0
    out = capsys.readouterr().out
    mine, shipped = out.index("what-if_1"), out.index("paper-study")
    assert mine < out.index("(shipped") < shipped
    assert main(["sessions", "delete-run", "what-if_1", "run-0001"]) == 0
    assert "deleted run-0001 from session what-if_1 (1 run(s) left)" in capsys.readouterr().out
    assert [r.id for r in load_session(work / "user-sessions" / "what-if_1").runs] == ["run-0002"]
    assert main(["sessions", "delete-run", "what-if_1"]) == 2
    assert "a run id" in capsys.readouterr().err
