"""`workbench robustness` and `workbench sweep` on Dask distributed: a real LocalCluster, a
scheduler and a worker started here as processes on 127.0.0.1, the CLI's documents and exits."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from workbench.cli import main
from workbench.distributed import cluster, nominal_drives, robustness

pytestmark = pytest.mark.slow  # see pyproject: `pytest -m "not slow"`

ROOT = Path(__file__).resolve().parents[1]
MODEL = str(ROOT / "models" / "paper-feeder.toml")
TOL = {"stiffness": 0.05, "ma2": 0.02}


@pytest.fixture(scope="module")
def drives(paper_design, paper_study):
    return nominal_drives(paper_design, study=paper_study)


@pytest.fixture(scope="module")
def serial(drives):
    return robustness(drives, TOL, samples=6, seed=21)


def _same(a, b):
    for which in ("original", "modified"):
        assert a[which]["metrics"] == b[which]["metrics"]
        assert a[which]["sensitivity"] == b[which]["sensitivity"]
    assert a["failed"] == b["failed"]


@pytest.fixture(scope="module")
def client():
    with cluster(workers=2) as c:
        yield c


def test_local_cluster_gives_the_serial_figures(client, drives, serial):
    info = client.scheduler_info()
    assert len(info["workers"]) == 2
    assert all(w.startswith("tcp://127.0.0.1:") for w in info["workers"])
    assert info["address"].startswith("tcp://127.0.0.1:")
    doc, records = robustness(drives, TOL, samples=6, seed=21, client=client, batch_size=2)
    assert (
        doc["workers"] == 2
        and doc["batches"] == 3
        and [r["sample"] for r in records] == list(range(6))
    )
    _same(doc, serial[0])


def test_running_scheduler_and_worker_started_as_processes(tmp_path, serial):
    env = {
        **os.environ,
        "PYTHONPATH": str(ROOT),
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
    }
    sfile = tmp_path / "scheduler.json"
    log = open(tmp_path / "dask.log", "w")
    sched = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "dask",
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(sfile),
        ],
        env=env,
        stdout=log,
        stderr=log,
    )
    procs = [sched]
    try:
        for _ in range(300):
            if sfile.exists() and sfile.stat().st_size:
                break
            assert sched.poll() is None, (tmp_path / "dask.log").read_text()
            time.sleep(0.1)
        address = json.loads(sfile.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(
            subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "dask",
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--nworkers",
                    "1",
                    "--host",
                    "127.0.0.1",
                    "--no-dashboard",
                    # the worker process itself, without a nanny process to supervise it: the
                    # nanny's graceful stop on SIGTERM took 8 s of this test's 15
                    "--no-nanny",
                ],
                env=env,
                stdout=log,
                stderr=log,
            )
        )
        out = tmp_path / "r.json"
        code = main(
            [
                "robustness",
                MODEL,
                "--samples",
                "6",
                "--seed",
                "21",
                "--tolerance",
                "stiffness=5%",
                "--tolerance",
                "ma2=2",
                "--scheduler",
                address,
                "--quiet",
                "--json",
                str(out),
            ]
        )
        assert code == 0
        doc = json.loads(out.read_text(encoding="utf-8"))
        assert doc["workers"] == 1
        _same(doc, serial[0])
    finally:
        # the worker first, and gone before the scheduler stops: a worker whose scheduler went
        # while it closed waited for it (20 s, once in a suite run)
        for p in reversed(procs):
            p.terminate()
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        log.close()


def test_cli_robustness_document_and_session(tmp_path, serial, capsys):
    out = tmp_path / "r.json"
    code = main(
        [
            "robustness",
            MODEL,
            "--samples",
            "6",
            "--seed",
            "21",
            "--tolerance",
            "stiffness=5%",
            "--tolerance",
            "ma2=2%",
            "--workers",
            "0",
            "--json",
            str(out),
            "--session",
            "rb",
            "--sessions-root",
            str(tmp_path / "s"),
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "most sensitive to" in text and "saved as" in text
    doc = json.loads(out.read_text(encoding="utf-8"))
    # the figures in words and engineering units (the JSON keeps the keys and raw SI)
    from workbench.format import eng

    assert "max e_yt, last period" in text and "last_max_e_yt" not in text
    assert eng(doc["original"]["metrics"]["max_e_yt"]["p50"], "m") in text
    # SPEC §7
    assert (
        doc["samples"] == 6 and doc["workers"] == 1 and doc["seconds"] >= doc["sample_seconds"] > 0
    )
    assert set(doc["original"]["metrics"]["max_e_yt"]) == {"min", "p5", "p50", "p95", "max"}
    assert {"rms_y2", "rms_y4", "rms_xt", "max_e_yni", "max_e_phi", "max_e_eta"} <= set(
        doc["modified"]["metrics"]
    )
    assert doc["failed"] == []
    _same(doc, json.loads(json.dumps(serial[0])))
    from workbench.sessions import load_session, replay

    sess = load_session(tmp_path / "s" / "rb")
    run = sess.runs[-1]
    assert run.kind == "robustness" and run.settings["tolerances"] == {
        "stiffness": 0.05,
        "ma2": 0.02,
    }
    fig = run.arrays["original_figures"]
    names = list(run.summary["original"]["nominal"])
    assert fig.shape == (6, len(names)) and run.arrays["deviations"].shape == (6, 8)
    assert fig[:, names.index("max_e_yt")].max() == doc["original"]["metrics"]["max_e_yt"]["max"]
    (entry,) = replay(sess, recompute=True)
    assert entry["differences"] == []


def test_cli_sweep_table_plot_and_json(tmp_path, capsys):
    js, png = tmp_path / "s.json", tmp_path / "s.png"
    code = main(
        [
            "sweep",
            MODEL,
            "--vary",
            "amplitude=2.5e-3:5e-3:2",
            "--method",
            "periodic",
            "--workers",
            "0",
            "--quiet",
            "--metrics",
            "max_e_yt,avg_rms_f",
            "--json",
            str(js),
            "--plot",
            str(png),
            "--session",
            "sw",
            "--sessions-root",
            str(tmp_path / "s"),
        ]
    )
    assert code == 0
    from workbench.sessions import load_session, replay

    sess = load_session(tmp_path / "s" / "sw")
    assert sess.runs[-1].kind == "sweep" and sess.runs[-1].settings == {
        "vary": [["amplitude", 2.5e-3, 5e-3, 2]],
        "run": "solve",
        "method": "periodic",
    }
    assert sess.runs[-1].arrays["values"].tolist() == [[2.5e-3], [5e-3]]
    (entry,) = replay(sess, recompute=True)
    assert entry["differences"] == []
    doc = json.loads(js.read_text(encoding="utf-8"))
    assert [p["values"] for p in doc["points"]] == [{"amplitude": 2.5e-3}, {"amplitude": 5e-3}]
    a, b = (p["summary"]["max_e_yt"] for p in doc["points"])
    assert b == pytest.approx(2 * a, rel=1e-9) and doc["seconds"] > 0
    assert png.stat().st_size > 1000 and png.read_bytes()[:4] == b"\x89PNG"
    text = capsys.readouterr().out
    from workbench.format import eng

    # the axis with its unit, each figure in words and engineering units
    assert "max e_yt" in text and "average force RMS" in text and "max_e_yt" not in text
    assert "2.500 mm" in text and "5.000 mm" in text
    assert eng(a, "m") in text and eng(b, "m") in text


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["robustness", MODEL, "--tolerance", "springs=5%"],
            "tolerance.springs: names no physical parameter or group",
        ),
        (
            ["robustness", MODEL, "--tolerance", "kx=five"],
            "--tolerance kx: 'five' is not a percentage",
        ),
        (
            ["robustness", MODEL, "--tolerance", "kx=5%", "--samples", "0"],
            "--samples: must be at least 1",
        ),
        (["robustness", MODEL, "--tolerance", "kx=5%", "--designs", "best"], "--designs"),
        (["robustness", MODEL], "--tolerance: give at least one"),
        (["sweep", MODEL, "--vary", "kx=1:2"], "--vary: 'kx=1:2' is not NAME=LO:HI:N"),
        (["sweep", MODEL, "--vary", "reference.freq=30:40:3"], "reference.freq: no such setting"),
        (
            ["sweep", MODEL, "--vary", "amplitude=-1e-3:1e-3:3"],
            "reference.amplitude: must not be negative",
        ),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, message, capsys):
    assert main(argv + ["--workers", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_workers_and_scheduler_together_are_refused(capsys):
    assert (
        main(
            [
                "robustness",
                MODEL,
                "--tolerance",
                "kx=5%",
                "--workers",
                "2",
                "--scheduler",
                "tcp://127.0.0.1:1",
            ]
        )
        == 2
    )
    assert "not allowed with argument" in capsys.readouterr().err


def test_batch_lost_is_reported_per_sample(client, drives):
    """A task that raises (here: a problem whose drive cannot be simulated) still gives one
    failed record per sample of its batch, with its parameters."""
    from dataclasses import replace

    from workbench.distributed import map_batches
    from workbench.distributed.robustness_runs import _robustness_failure
    from workbench.solver.analysis.robustness import RobustnessProblem, robustness_batch

    problem = RobustnessProblem(drives=drives, tolerances={"kx": 0.02}, seed=1, samples=3)

    def boom(p, idx):
        raise MemoryError("worker lost")

    recs = map_batches(
        boom, problem, [[0, 1], [2]], client=client, failure=_robustness_failure(problem)
    )
    assert sorted(r["sample"] for r in recs) == [0, 1, 2]
    assert all(
        not e["ok"] and "worker lost" in e["reason"] and "kx" in e["parameters"]
        for r in recs
        for e in r["designs"].values()
    )
    assert robustness_batch(replace(problem), [0])[0]["designs"]["original"]["ok"]
    assert np.isfinite(recs[0]["deviations"]["kx"])
