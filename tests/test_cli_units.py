"""One number format (engineering units, round-off as 0, figures in words) in the CLI, the
glossary behind it, the actuators' ratings and the CLI's small defaults."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from workbench.cli import main
from workbench.format import NOISE, SPAN_NOISE, dsm_value, eng, eng_all, scaled
from workbench.glossary import FIGURES, axis_label, axis_unit, describe, label

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "paper-feeder.toml"
RAW = re.compile(r"\d\.?\d*e[+-]\d\d")  # Python's raw SI exponents: 2.985e+04, 3.06e-07


def short_model(tmp_path, ratings=True) -> Path:
    text = MODEL.read_text().replace("duration = 0.3 ", "duration = 0.15 ")
    if ratings:  # a2 rated below its peak force, every stroke within 20 mm
        text = text.replace('force_on = "frame"', 'force_on = "frame"\nmax_stroke = 20e-3')
        text = text.replace('name = "a2"\n', 'name = "a2"\nmax_force = 2e5\n')
    p = tmp_path / "m.toml"
    p.write_text(text)
    return p


def test_the_format_functions():
    assert eng(2.986e4, "N") == "29.9 kN" and eng(3.06e-7, "m") == "306 nm"
    assert eng(0.05742, "deg") == "0.0574 deg" and eng(None, "m") == "-"
    # below NOISE of the largest of its kind: 0
    assert eng_all([6e-4, 1.7e-19, 3e-7], "m") == ["600 µm", "0 m", "300 nm"]
    assert (
        eng_all([1.0, 0.5 * NOISE], "m")[1] == "0 m" and eng_all([1.0, 2 * NOISE], "m")[1] != "0 m"
    )
    assert scaled([7e-4, 2e-4], "m") == (1e6, "µm") and scaled([2.46e5], "N") == (1e-3, "kN")
    assert scaled([0.05], "deg") == (1.0, "deg") and scaled([], "m") == (1.0, "m")
    # a DSM optimum within SPAN_NOISE of its span from a bound is the bound
    row = {"original": 0.0, "lower": 0.0, "upper": 3.0, "modified": 0.5 * SPAN_NOISE * 3.0}
    assert dsm_value(row) == 0.0
    assert dsm_value(row | {"modified": 2 * SPAN_NOISE * 3.0}) == pytest.approx(6e-6)


def test_the_glossary_covers_every_figure_the_tables_and_histograms_use(tmp_path):
    """Every key of a robustness run's metrics and of a sweep's points (solve and study) has
    words and a unit; the words never repeat the key's underscores of a compound name."""
    from workbench.app.distributions import KEYS
    from workbench.commands.robustness import ROBUSTNESS_PRINT
    from workbench.modelfile import load_model
    from workbench.runs import execute

    design = load_model(short_model(tmp_path, ratings=False))
    rb = execute(
        design,
        "robustness",
        {"samples": 2, "tolerances": {"kx": 0.02}, "seed": 1, "designs": ["original"]},
    )
    sw = execute(design, "sweep", {"vary": [["kx", 1.6e5, 2e5, 2]], "run": "solve"})
    keys = set(rb.summary["original"]["metrics"]) | set(ROBUSTNESS_PRINT) | set(KEYS)
    for p in sw.summary["points"]:
        keys |= set(p["summary"])
    keys |= {"rms_f1", "max_f3", "rms_phi2", "conveying_speed_node3", "conveying_max_flight"}
    missing = sorted(k for k in keys if describe(k) is None)
    assert not missing, f"figure keys without words and unit: {missing}"
    for k in keys:
        words, unit = describe(k)
        assert unit in ("m", "deg", "N", "m/s", "%"), (k, unit)
        assert k not in words or k in ("e_eta",), (k, words)
    assert label("last_max_e_yt", [7.05e-4]) == "max e_yt, last period [µm]"
    assert label("rms_phi3") == "e_phi3 RMS [deg]" and label("max_f2", [2.4e5]) == (
        "force f2 MAX [kN]"
    )
    assert set(FIGURES) >= {"max_e_yt", "last_max_e_yt", "avg_rms_f", "rms_e_eta"}
    # the sweep axis: a physical parameter's unit from the design, a setting's from its
    # definition, the short names of the reference's
    assert axis_unit("kx", design) == "N/m" and axis_unit("ma1", design) == "kg"
    assert axis_unit("frequency") == "Hz" and axis_unit("amplitude") == "m"
    assert axis_unit("simulation.duration") == "s" and axis_unit("EI") == "N m²"
    assert axis_label("amplitude", values=[2e-3, 5e-3]) == "amplitude [mm]"
    assert sw.summary["vary"][0]["unit"] == "N/m"  # stored with the run, read by the page


def test_cli_solve_prints_engineering_units_and_the_ratings(tmp_path, capsys):
    model = short_model(tmp_path)
    js = tmp_path / "s.json"
    assert main(["solve", str(model), "--json", str(js)]) == 0
    out = capsys.readouterr().out
    doc = json.loads(js.read_text())
    # the JSON stays raw SI (SPEC §7)
    assert isinstance(doc["forces"]["f1"]["rms"], float) and doc["forces"]["f1"]["rms"] > 1e4
    tables = out[out.index("forces:") : out.index("timings:")]
    assert not RAW.findall(tables), RAW.findall(tables)[:5]
    f1 = doc["forces"]["f1"]
    assert re.search(
        rf"f1\s+{re.escape(eng(f1['rms'], 'N'))}\s+{re.escape(eng(f1['max'], 'N'))}", out
    )
    y2 = doc["errors"]["y2"]
    assert re.search(
        rf"y2\s+{re.escape(eng(y2['rms'], 'm'))}\s+{re.escape(eng(y2['max'], 'm'))}", out
    )
    # the symmetric tray's middle rotation is round-off beside the others: 0
    phi = {k: v["rms"] for k, v in doc["errors"].items() if k.startswith("phi")}
    assert phi["phi3"] < NOISE * max(phi.values())
    assert re.search(r"phi3\s+0 deg\s+0 deg", out)
    # the actuators against their ratings (an independent share from the JSON's raw figures)
    acts = doc["actuators"]
    assert set(acts) == {"f1", "f2", "f3"}
    for f, a in acts.items():
        assert a["stroke_share"] == pytest.approx(a["stroke"] / 20e-3, rel=1e-12)
        assert a["peak_force"] == pytest.approx(doc["forces"][f]["max"], rel=1e-12)
    # f1 has no rating of its own: the model's force bound (the paper's 430 kN) rates it
    assert acts["f2"]["max_force"] == 2e5 and acts["f2"]["force_rated_by"] == "actuator"
    assert acts["f1"]["max_force"] == 4.3e5 and acts["f1"]["force_rated_by"] == "force bound"
    assert acts["f1"]["force_share"] == pytest.approx(acts["f1"]["peak_force"] / 4.3e5, rel=1e-12)
    assert acts["f2"]["force_share"] == pytest.approx(acts["f2"]["peak_force"] / 2e5, rel=1e-12)
    line2 = next(x for x in out.splitlines() if x.strip().startswith("f2") and "rating" in x)
    assert "OVER the force rating" in line2 and eng(acts["f2"]["mean_power"], "W") in line2
    line1 = next(x for x in out.splitlines() if x.strip().startswith("f1 ") and "kW" in x)
    assert f"{100 * acts['f1']['stroke_share']:.1f} %" in line1 and "OVER" not in line1
    assert "430 kN" in line1 and "force bound" in out
    # the throw number per node, stored and printed
    g = doc["conveying"]["nodes"]["node2"]["throw_number"]
    assert g > 1 and f"{g:.2f}" in out


def test_the_ratings_are_model_settings_with_one_line_errors(tmp_path, capsys):
    from workbench.modelfile import dumps_model, load_model, loads_model

    d = load_model(short_model(tmp_path))
    assert d.actuators[1].max_force == 2e5 and d.actuators[0].max_force is None
    assert all(a.max_stroke == 20e-3 for a in d.actuators)
    assert loads_model(dumps_model(d)) == d  # written back and read again
    paper = load_model(MODEL).actuators[0]  # the paper gives no ratings: not rated
    assert (paper.max_force, paper.max_stroke) == (None, None)
    bad = short_model(tmp_path).read_text().replace("max_force = 2e5", "max_force = -1.0")
    (tmp_path / "bad.toml").write_text(bad)
    assert main(["solve", str(tmp_path / "bad.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "max_force" in err


def test_cli_study_tables_in_units(tmp_path, capsys):
    from workbench.commands.study import print_table1, print_table2
    from workbench.modelfile import load_model
    from workbench.runs import execute

    design = load_model(MODEL)
    rec = execute(design, "dsm")
    print_table1(rec.summary, design)
    out = capsys.readouterr().out
    ma1 = rec.summary["parameters"]["ma1"]
    assert eng(ma1["original"], "kg", 4) in out and "kN/m" in out
    assert not RAW.findall(out[: out.index("DSM cost")])
    rows = [
        {
            "key": "max_e_yt",
            "label": "max e_yt RMS",
            "unit": "m",
            "original": 1.6e-3,
            "modified": 8e-4,
            "variation_pct": -50.0,
            "paper_original": None,
            "paper_modified": None,
            "paper_variation_pct": None,
        },
    ]
    print_table2(rows)
    out = capsys.readouterr().out
    assert "1.60 mm" in out and "800 µm" in out and "-50.0 %" in out


def test_the_session_default_root_is_where_the_dashboard_saves(tmp_path, monkeypatch, capsys):
    model = short_model(tmp_path, ratings=False)
    monkeypatch.chdir(tmp_path)
    assert main(["solve", str(model), "--method", "periodic", "--session", "mine"]) == 0
    assert (tmp_path / "user-sessions" / "mine" / "manifest.json").is_file()
    assert not (tmp_path / "sessions").exists()
    assert "saved as run-0001 in session mine" in capsys.readouterr().out


def test_a_busy_8787_does_not_leak_dask_warnings(tmp_path, capsys):
    import socket

    with socket.socket() as busy:
        try:
            busy.bind(("127.0.0.1", 8787))
        except OSError:
            pytest.skip("port 8787 is taken by another process")
        busy.listen()
        code = main(
            [
                "robustness",
                str(short_model(tmp_path, ratings=False)),
                "--samples",
                "2",
                "--tolerance",
                "kx=2",
                "--designs",
                "original",
                "--workers",
                "1",
                "--quiet",
            ]
        )
    out, err = capsys.readouterr()
    assert code == 0 and "8787" not in err + out and "in use" not in err + out
    assert err == ""


def test_a_robustness_summary_counts_failures_against_its_sample_runs():
    from workbench.runs import failed_runs

    doc = {"samples": 200, "original": {}, "modified": {}, "failed": [{}] * 398}
    assert failed_runs(doc) == "398 of 400 sample runs failed (200 samples x 2 designs)"
    assert failed_runs({"samples": 5, "original": {}, "failed": [{}]}) == (
        "1 of 5 sample runs failed (5 samples x 1 design)"
    )
    assert np.isfinite(len(doc["failed"]))
