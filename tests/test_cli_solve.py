"""`workbench solve`: the SPEC §7 document, the series file and exit codes."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from workbench.cli import main
from workbench.reports import solve_report

ROOT = Path(__file__).resolve().parents[1]
TEXT = (ROOT / "models" / "paper-feeder.toml").read_text()

MIN_PHASE = (
    TEXT.replace('coordinates = ["y2", "y4", "xt"]', 'coordinates = ["s1", "s2", "s3"]')
    .replace('xt = "horizontal"', 'xt = "horizontal"\ns1 = "throw"\ns2 = "throw"\ns3 = "throw"')
    .replace('mode = "auto"', 'mode = "none"')
    .replace("sigma = 30.0 ", "sigma = 0.0 ")
)


def test_solve_document_has_the_spec_keys(paper_solve):
    doc = json.loads(json.dumps(solve_report(paper_solve), allow_nan=False))
    assert doc["dofs"][0] == "y1" and doc["outputs"] == ["y2", "y4", "xt"]
    idyn = doc["internal_dynamics"]
    assert all(len(p) == 2 for p in idyn["exact_poles"]) and len(idyn["stabilized_poles"]) == 22
    assert sum(1 for re, im in idyn["exact_poles"] if re > 0) == 1
    assert set(doc["errors"]) >= {"y1", "y2", "y3", "y4", "y5", "xt", "phi1", "phi5"}
    assert set(doc["errors"]["y2"]) == {"rms", "max"}
    main4 = {"max_e_eta", "max_e_yni", "max_e_phi", "max_e_yt"}
    assert set(doc["summary"]) == main4 | {"rms_e_eta"} | {"last_" + k for k in main4}
    fl = doc["nmp_floor"]
    assert fl["zeros"][0][0] > 0 and fl["rms"] <= fl["achieved_rms"] == doc["summary"]["rms_e_eta"]
    assert set(doc["forces"]) == {"f1", "f2", "f3"}
    assert {"inversion_s", "simulation_s"} <= set(doc["timings"])
    # rotations are reported in degrees
    m = paper_solve.metrics
    i = m.labels.index("phi1")
    assert doc["errors"]["phi1"]["max"] == np.abs(m.error_series[:, i]).max()
    assert doc["errors"]["phi1"]["max"] > 1e-3


def test_cli_solve_writes_json_and_series(tmp_path, capsys):
    model = tmp_path / "mp.toml"
    model.write_text(MIN_PHASE)
    js, npz = tmp_path / "out" / "s.json", tmp_path / "out" / "s.npz"
    assert main(["solve", str(model), "--json", str(js), "--series", str(npz)]) == 0
    out = capsys.readouterr().out
    assert "exact inversion" in out and "f1" in out
    doc = json.loads(js.read_text(encoding="utf-8"))
    assert doc["success"] and doc["outputs"] == ["s1", "s2", "s3"]
    with np.load(npz, allow_pickle=False) as z:
        assert z["f"].shape == (30001, 3) and z["z"].shape == (30001, 14)
        assert list(z["dofs"])[:2] == ["y1", "phi1"]
        assert np.allclose(z["t"][-1], 0.3)
    assert not list((tmp_path / "out").glob(".*tmp*"))


def test_cli_solve_refuses_unimposable_outputs_with_exit_2(tmp_path):
    model = tmp_path / "bad.toml"
    model.write_text(
        TEXT.replace('coordinates = ["y2", "y4", "xt"]', 'coordinates = ["y1", "y5", "phi3"]')
    )
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "workbench",
            "solve",
            str(model),
            "--json",
            str(tmp_path / "b.json"),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert "Gamma_A is singular" in r.stderr and "Traceback" not in r.stderr
    assert r.stderr.strip().count("\n") == 0
    assert json.loads((tmp_path / "b.json").read_text())["success"] is False


def test_cli_solve_refuses_a_step_too_long(tmp_path):
    model = tmp_path / "coarse.toml"
    model.write_text(MIN_PHASE.replace("ts = 1.0e-5", "ts = 2.0e-4"))
    r = subprocess.run(
        [sys.executable, "-m", "workbench", "solve", str(model)], capture_output=True, text=True
    )
    assert r.returncode == 2 and "too long" in r.stderr and "Traceback" not in r.stderr


def test_cli_solve_yardstick_methods(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert (
        main(
            [
                "solve",
                str(ROOT / "models" / "paper-feeder.toml"),
                "--method",
                "uniform",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    assert "steady state (uniform)" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["method"] == "uniform" and doc["harmonic_forces"]["harmonics"] > 100
    assert "internal_dynamics" not in doc and doc["steady_state"]["nonuniformity_rms"] > 0


def test_cli_optimal_forces_solve_and_study(tmp_path, capsys):
    model = str(ROOT / "models" / "paper-feeder.toml")
    out = tmp_path / "o.json"
    assert main(["solve", model, "--method", "optimal", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert (
        "method: optimal: least-squares forces from rest" in text
        and "forces within 430000 N" in text
    )
    doc = json.loads(out.read_text())
    assert doc["method"] == "optimal" and "internal_dynamics" not in doc
    assert doc["nmp_floor"]["rms"] <= doc["summary"]["rms_e_eta"]
    for o, paper_rms in zip(("y2", "y4", "xt"), (2.51e-5, 9.76e-5, 1.26e-4), strict=True):
        assert doc["errors"][o]["rms"] < paper_rms
    st = tmp_path / "s.json"
    assert main(["study", model, "--methods", "causal,optimal", "--json", str(st)]) == 0
    assert "Table 2 with the optimal forces" in capsys.readouterr().out
    sdoc = json.loads(st.read_text())
    assert [r["key"] for r in sdoc["optimal_table2"]] == [r["key"] for r in sdoc["table2"]]
    assert sdoc["optimal_modified"]["method"] == "optimal"
    assert main(["study", model, "--methods", "causal,best"]) == 2
    assert "unknown method(s) best" in capsys.readouterr().err


def test_cli_dsm_floor_ratio_is_checked_and_recorded(tmp_path, capsys):
    # the floor bound binds with the static part imposed (SPEC §2)
    model = tmp_path / "imposed.toml"
    model.write_text(
        (ROOT / "models" / "paper-feeder.toml")
        .read_text()
        .replace('static = "free"', 'static = "imposed"')
    )
    model = str(model)
    assert main(["dsm", model, "--max-floor-ratio", "0.5"]) == 2
    assert "dsm.max_floor_ratio: must be at least 1" in capsys.readouterr().err
    js = tmp_path / "dsm.json"
    assert (
        main(
            [
                "dsm",
                model,
                "--max-floor-ratio",
                "3",
                "--json",
                str(js),
                "--sessions-root",
                str(tmp_path),
                "--session",
                "f3",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "non-minimum-phase floor" in out and "bound x3" in out
    f = json.loads(js.read_text())["dsm"]["comparison"]["floor"]
    assert f["ratio"] <= 3 * (1 + 1e-6) < f["unconstrained_ratio"]
    # the session keeps the setting, so a recomputation redoes the constrained DSM
    from workbench.sessions import load_session, replay

    sess = load_session(tmp_path / "f3")
    assert sess.runs[-1].settings == {"max_floor_ratio": 3.0}
    assert replay(sess, recompute=True)[-1]["differences"] == []


def test_cli_tradeoff_refuses_bad_ratios(capsys):
    model = str(ROOT / "models" / "paper-feeder.toml")
    assert main(["tradeoff", model, "--ratios", "2,abc"]) == 2
    assert "--ratios: 'abc' is not a number" in capsys.readouterr().err
    assert main(["tradeoff", model, "--ratios", "0.5"]) == 2
    assert "dsm.max_floor_ratio: must be at least 1" in capsys.readouterr().err
