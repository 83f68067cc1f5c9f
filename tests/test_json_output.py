"""JSON never fails on a number: NaN and infinity are written as null and listed with the
reason; a refused run still writes its JSON with success false and the message (exit 2)."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from workbench.atomic import json_safe, write_json_atomic

ROOT = Path(__file__).resolve().parents[1]
TEXT = (ROOT / "models" / "paper-feeder.toml").read_text()


def cli(*argv):
    return subprocess.run(
        [sys.executable, "-m", "workbench", *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
        env=os.environ | {"OPENBLAS_NUM_THREADS": "1"},
    )


def test_non_finite_numbers_become_null_with_their_path(tmp_path):
    doc = {"a": float("nan"), "b": [1.0, np.float64("inf")], "c": {"d": -math.inf, "e": 2}}
    safe, notes = json_safe(doc)
    assert safe == {"a": None, "b": [1.0, None], "c": {"d": None, "e": 2}}
    assert notes == {"a": "nan", "b[1]": "+inf", "c.d": "-inf"}
    assert math.isnan(doc["a"])  # the caller's document is not changed
    write_json_atomic(tmp_path / "x.json", doc)
    back = json.loads((tmp_path / "x.json").read_text())  # strict JSON: no NaN token
    assert back["a"] is None and back["non_finite"]["values"]["c.d"] == "-inf"
    write_json_atomic(tmp_path / "y.json", {"ok": 1.5})
    assert "non_finite" not in json.loads((tmp_path / "y.json").read_text())


def test_a_refused_solve_writes_its_json_and_exits_2(tmp_path):
    model = tmp_path / "none.toml"
    model.write_text(TEXT.replace('mode = "auto"', 'mode = "none"'))
    out = tmp_path / "r.json"
    r = cli("solve", model, "--json", out)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].startswith("workbench solve: error: ")
    doc = json.loads(out.read_text())
    assert doc["success"] is False and "singular" in doc["message"]
    assert doc["non_finite"]["values"]  # the NaN predictions are null, listed


def test_a_model_refused_on_load_still_writes_json(tmp_path):
    model = tmp_path / "bad.toml"
    model.write_text(TEXT.replace("frequency_hz = 35.0", "frequency_hz = -1.0"))
    assert "frequency_hz = -1.0" in model.read_text()
    out = tmp_path / "r.json"
    r = cli("model", model, "--json", out)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    doc = json.loads(out.read_text())
    assert doc == {"command": "model", "success": False, "message": doc["message"]}
    assert "reference.frequency_hz" in doc["message"]
