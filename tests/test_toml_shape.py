"""A model's TOML is bounded in nesting and key count before it is parsed (issue 32): a
100 kB dotted key 50,000 levels deep is refused at once, as a file and as a session's model
text; strings and comments do not count."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from workbench.modelfile import MAX_TOML_DEPTH, ModelFileError, loads_model, toml_shape
from workbench.sessions import Session

ROOT = Path(__file__).resolve().parents[1]
TEXT = (ROOT / "models" / "paper-feeder.toml").read_text()
DEEP = "a" + ".a" * 50_000 + " = 1\n"  # 100 kB


def test_the_shipped_models_are_shallow():
    for f in (ROOT / "models").glob("*.toml"):
        depth, keys = toml_shape(f.read_text())
        assert 2 <= depth <= 4 and keys < 1000, f


@pytest.mark.parametrize(
    "text, depth",
    [
        ("[a.b.c]\nd.e = 'x.y.z'\nf = {g.h = 1.5, i = [1.0, 2.0]}\n", 5),
        ('k = "a.b.c.d.e.f.g" # x.y.z.w\n', 1),
        ('k = """\nq.r.s.t = 1\n"""\n', 1),
        ("k = [[[[1]]]]\n", 4),
        ("[[x.y]]\nz = 1\n", 3),
    ],
)
def test_nesting_counts_tables_dotted_keys_and_arrays_not_strings(text, depth):
    assert toml_shape(text)[0] == depth


@pytest.mark.parametrize(
    "text",
    [DEEP, "x = " + "[" * 40 + "]" * 40 + "\n", "[" + "t." * 40 + "u]\n", "k = 1\n" * 30_000],
)
def test_deep_or_huge_toml_is_refused_before_parsing(text):
    t0 = time.perf_counter()
    with pytest.raises(ModelFileError, match="refused before parsing"):
        loads_model(text)
    assert time.perf_counter() - t0 < 0.5


def test_the_limit_is_above_what_a_model_needs():
    assert MAX_TOML_DEPTH >= 8
    loads_model(TEXT)  # the paper's model still loads


def test_a_deep_model_file_and_session_model_text_are_refused_by_the_cli(tmp_path):
    model = tmp_path / "deep.toml"
    model.write_text(DEEP)
    env = os.environ | {"OPENBLAS_NUM_THREADS": "1"}
    r = subprocess.run(
        [sys.executable, "-m", "workbench", "model", str(model)],
        capture_output=True,
        text=True,
        timeout=30,
        cwd=ROOT,
        env=env,
    )
    assert r.returncode == 2 and "nested too deeply" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    s = Session(name="deep", model_text=TEXT, model_source="x")
    s.save(tmp_path)
    man = tmp_path / "deep" / "manifest.json"
    doc = json.loads(man.read_text())
    doc["model"]["text"] = DEEP
    man.write_text(json.dumps(doc))
    r = subprocess.run(
        [sys.executable, "-m", "workbench", "replay", str(tmp_path / "deep"), "--recompute"],
        capture_output=True,
        text=True,
        timeout=30,
        cwd=ROOT,
        env=env,
    )
    assert r.returncode == 2 and "nested too deeply" in r.stderr


def test_a_text_seen_before_gets_the_shape_of_its_own_content():
    """The digest cache answers a repeated text as the scan does, and an edited text anew."""
    from workbench.modelfile.limits import _toml_shape, toml_shape

    flat = 'name = "x"\n' + "".join(f"k{i} = {i}\n" for i in range(50))
    deep = "a = " + "[" * 30 + "1" + "]" * 30 + "\n"
    for text in (flat, deep, flat, deep, flat + "extra = 1\n"):
        assert toml_shape(text) == _toml_shape(text)
    assert toml_shape(flat + "extra = 1\n")[1] == toml_shape(flat)[1] + 1
