"""Original against modified: Table 1 and Table 2 (the study) and the dsm/study documents."""

import json

import numpy as np
import pytest

from workbench.cli import dsm_report, main, solve_report
from workbench.solver.study import PAPER_TABLE2, run_study


@pytest.fixture(scope="module")
def study(paper_study):
    return paper_study


def test_study_runs_both_designs_and_tabulates(study):
    assert study.success, (study.original.message, study.modified.message)
    keys = [r["key"] for r in study.table2]
    for k in ("max_e_yt", "max_e_eta", "max_e_yni", "max_e_phi", "rms_y2", "rms_y4", "rms_xt", "max_y1", "rms_y3", "rms_f1", "avg_rms_f"):
        assert k in keys
    for r in study.table2:
        assert (r["paper_original"] is not None) == (r["key"] in PAPER_TABLE2)
        assert r["variation_pct"] == pytest.approx(100 * (r["modified"] - r["original"]) / abs(r["original"]))
    t1 = {r["name"]: r for r in study.table1}
    assert t1["ma1"]["original"] == 23.0 and t1["ma1"]["lower"] == 18.0 and t1["kx"]["upper"] == 7.2e5
    for r in study.table1:
        assert r["lower"] - 1e-9 <= r["modified"] <= r["upper"] + 1e-9


def test_modification_makes_the_tray_more_uniform(study):
    """The rows our modified design improves, as measured (see the issue note for the rest)."""
    rows = {r["key"]: r for r in study.table2}
    for k in ("max_e_yt", "max_e_yni", "max_e_phi", "rms_y1", "rms_y5", "max_y1", "max_y5"):
        assert rows[k]["modified"] < rows[k]["original"], k
    assert rows["max_e_yni"]["variation_pct"] < -30 and rows["max_e_yt"]["variation_pct"] < -30


def test_study_document_follows_spec(study, paper_design):
    doc = dsm_report(paper_design, study.dsm)
    doc["original"], doc["modified"] = solve_report(study.original), solve_report(study.modified)
    doc = json.loads(json.dumps(doc, allow_nan=False))
    assert set(doc["parameters"]["ma1"]) >= {"original", "modified", "lower", "upper"}
    assert doc["dsm"]["cost_final"] < doc["dsm"]["cost_initial"]
    assert [s["lambda"] for s in doc["dsm"]["steps"]] == pytest.approx(np.linspace(0, 1, 11))
    assert "errors" in doc["modified"] and "summary" in doc["original"]


def test_cli_dsm(tmp_path, capsys):
    from pathlib import Path

    out = tmp_path / "d.json"
    model = Path(__file__).resolve().parents[2] / "models" / "paper-feeder.toml"
    assert main(["dsm", str(model), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Table 1" in text and "homotopy step 10" in text
    doc = json.loads(out.read_text())
    assert doc["dsm"]["cost_final"] <= doc["dsm"]["cost_at_paper_values"]
