"""Model files: the paper's feeder exactly, a second feeder, and every kind of bad input."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from workbench.cli import main
from workbench.modelfile import (
    ModelFileError,
    dumps_model,
    load_model,
    loads_model,
    read_samples_csv,
)
from workbench.solver import DesignError, Reference, assemble

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "paper-feeder.toml"
TEXT = PAPER.read_text()


def test_paper_feeder_has_the_papers_values(paper_design):
    d = paper_design
    assert (d.beam.elements, d.beam.length, d.beam.EI, d.beam.rhoA) == (4, 3.6, 1.93e5, 22.87)
    assert [(a.node, a.mass, a.stiffness, a.throw_angle_deg) for a in d.actuators] == [
        (2, 23.0, 4.6e5, 20.0),
        (3, 23.0, 4.6e5, 20.0),
        (4, 23.0, 4.6e5, 20.0),
    ]
    assert {s.name: s.stiffness for s in d.supports} == {"kl": 1.8e5, "kr": 1.8e5, "kx": 1.8e5}
    assert (d.damping.alpha, d.damping.beta) == (100.0, 1e-3)
    assert d.outputs == ("y2", "y4", "xt") and len(d.interest) == 11
    assert (d.simulation.duration, d.simulation.ts) == (0.3, 1e-5)
    assert d.dsm.omega == (1e5, 1e3, 1.0)
    v = {x.name: x for x in d.dsm.variables}
    assert (v["ma1"].lower, v["ma1"].upper, v["ma1"].weight) == (-5.0, 5.0, 5e-3)
    assert (v["m2"].lower, v["m2"].upper, v["m2"].weight, v["m2"].paper) == (0.0, 3.0, 1.0, 1.18)
    assert (v["ka1"].lower, v["ka1"].upper, v["ka1"].weight) == (-2.3e5, 4.6e5, 1e3)
    assert (v["kx"].lower, v["kx"].upper, v["kx"].weight, v["kx"].paper) == (
        -9e4,
        5.4e5,
        5e-3,
        5.4e5,
    )
    assert (v["kl"].weight, v["kr"].weight) == (1e-3, 1e-3)
    # the paper's modified design (Table 1): m_a = 18, 28, 18 kg, k_l = k_r = 3.6e5, k_x = 7.2e5
    mod = d.with_modification([x.paper for x in d.dsm.variables])
    assert [a.mass for a in mod.actuators] == [18.0, 28.0, 18.0]
    assert {s.name: s.stiffness for s in mod.supports} == {"kl": 3.6e5, "kr": 3.6e5, "kx": 7.2e5}
    assert mod.nodal_masses == (0.0, 1.18, 0.0, 1.18, 0.0)


def test_modification_is_the_same_assembly(paper_design):
    """Delta M(p), Delta K(p) of Eq. 22 are linear in p: assembling twice gives the same change."""
    p = np.array([x.paper for x in paper_design.dsm.variables])
    s0, s1, s2 = (
        assemble(paper_design),
        assemble(paper_design.with_modification(p)),
        assemble(paper_design.with_modification(2 * p)),
    )
    np.testing.assert_allclose(s2.M - s0.M, 2 * (s1.M - s0.M), atol=1e-12)
    np.testing.assert_allclose(s2.K - s0.K, 2 * (s1.K - s0.K), atol=1e-6)


def test_second_feeder_proves_the_format_general(long_design):
    s = assemble(long_design)
    assert s.n == 2 * 9 + 1 + 2 and s.forces == ("f1", "f2")
    assert long_design.reference.harmonics_energy == 0.999


def test_designs_are_immutable(paper_design):
    with pytest.raises(AttributeError):
        paper_design.beam.EI = 1.0
    s = assemble(paper_design)
    with pytest.raises(ValueError):
        s.M[0, 0] = 1.0


def edit(old, new, count=1):
    assert old in TEXT, old
    return TEXT.replace(old, new, count)


BAD = [
    (edit("EI = 1.93e5           # [N m^2]\n", ""), "beam.EI", "missing required field"),
    (edit("rhoA = 22.87", "rhoA = 22.87\nlenght = 3"), "beam.lenght", "unknown field"),
    (edit("elements = 4 ", 'elements = "four" '), "beam.elements", "expected an integer"),
    (
        edit("mass = 23.0           # m_a1 [kg]", "mass = -23.0"),
        "actuators.a1.mass",
        "must be positive",
    ),
    (
        edit("stiffness = 1.8e5     # [N/m]", "stiffness = -1.0"),
        "supports.kl.stiffness",
        "must not be negative",
    ),
    (edit("node = 2\n", "node = 9\n"), "actuators.a1.node", "does not exist"),
    (
        edit("lower = -5.0\nupper = 5.0", "lower = 6.0\nupper = 5.0"),
        "dsm.variables.ma1.lower",
        "above the upper bound",
    ),
    (
        edit('coordinates = ["y2", "y4", "xt"]', 'coordinates = ["y2", "y7", "xt"]'),
        "outputs.coordinates",
        "names no coordinate",
    ),
    (
        edit('coordinates = ["y2", "y4", "xt"]', 'coordinates = ["y2", "xt"]'),
        "outputs.coordinates",
        "as many outputs as actuators",
    ),
    (edit("beta = 1.0e-3", "beta = 1.0e-3\n[damping]"), "syntax", ""),
    (edit("ts = 1.0e-5", "ts = 0.5"), "simulation.ts", "shorter than the duration"),
    (edit('kind = "rise-drop"', 'kind = "square"'), "reference.kind", "must be one of"),
]


@pytest.mark.parametrize("text,field,reason", BAD, ids=[b[1] + ":" + b[2][:20] for b in BAD])
def test_bad_model_files_name_the_field_and_line(text, field, reason):
    with pytest.raises(ModelFileError) as ei:
        loads_model(text, "m.toml")
    e = ei.value
    assert e.field == field
    assert reason in e.reason
    msg = str(e)
    assert "\n" not in msg and field in msg
    if field != "syntax":
        assert e.line is not None
        line = text.splitlines()[e.line - 1]
        key = field.split(".")[-1].split("[")[0]
        assert key in line or line.strip().startswith("["), (e.line, line)


def test_cli_bad_model_exits_2_with_one_line_and_no_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(BAD[3][0])
    r = subprocess.run(
        [sys.executable, "-m", "workbench", "model", str(bad)], capture_output=True, text=True
    )
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "actuators.a1.mass" in lines[0] and "Traceback" not in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "workbench", "model", str(tmp_path / "missing.toml")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "no such file" in r.stderr


def test_a_bad_model_or_session_name_is_refused_before_the_solver_loads(tmp_path):
    """Refusing bad input is light: the solve's refusal comes before scipy is imported."""
    bad = tmp_path / "bad.toml"
    bad.write_text(BAD[3][0])
    runs = [["solve", str(bad)], ["solve", str(PAPER), "--session", "../x"]]
    code = (
        "import sys; from workbench.cli import main; "
        f"rc = [main(a) for a in {runs!r}]; "
        "print(rc, sorted(m for m in ('scipy', 'scipy.linalg', 'scipy.optimize') "
        "if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.strip() == "[2, 2] []", r.stdout + r.stderr
    assert "actuators.a1.mass" in r.stderr and "session" in r.stderr


def test_cli_model_json_follows_spec(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert main(["model", str(PAPER), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "35.00 Hz" in text and "y1 phi1" in text
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert doc["dofs"][:3] == ["y1", "phi1", "y2"] and doc["dofs"][-1] == "s3"
    assert len(doc["natural_frequencies_hz"]) == 14
    assert [round(h["hz"]) for h in doc["harmonics"]] == [35, 70, 105]
    ref = Reference(load_model(PAPER).reference)
    assert doc["harmonics"][0]["amplitude"]["y2"] == pytest.approx(
        2 * abs(ref.shape_coefficients(1)[1]) * 5e-3 * math.sin(math.radians(160))
    )
    assert set(doc["harmonics"][0]["amplitude"]) >= {"y2", "y4", "xt"}


def write_csv(path, rows):
    path.write_text("t,h\n" + "\n".join(f"{t:.12g},{h:.12g}" for t, h in rows) + "\n")


def test_samples_reference_from_csv(tmp_path):
    T = 1 / 35
    n = 40
    rows = [(k * T / n, 0.5 * (1 - math.cos(2 * math.pi * k / n))) for k in range(n + 1)]
    csv = tmp_path / "shape.csv"
    write_csv(csv, rows)
    text = (
        TEXT.replace('kind = "rise-drop"', 'kind = "samples"\nsamples_file = "shape.csv"')
        .replace("frequency_hz = 35.0   # T_F = 1/35 s\n", "")
        .replace('static = "free"', 'static = "imposed"')
        .replace("soft_start_periods = 3.0", "soft_start_periods = 0.0")
    )
    d = loads_model(text, "m.toml", base=tmp_path)
    assert d.reference.frequency_hz == pytest.approx(35.0)
    h, _, _ = Reference(d.reference).shape(np.array([0.25 * T, 0.5 * T]))
    np.testing.assert_allclose(h, [0.5, 1.0], atol=1e-12)


def test_non_periodic_or_bad_csv_is_refused(tmp_path):
    T = 1 / 35
    csv = tmp_path / "open.csv"
    write_csv(csv, [(k * T / 10, k / 10) for k in range(11)])
    with pytest.raises(DesignError, match="not periodic"):
        read_samples_csv(csv)
    write_csv(csv, [(0, 0), (0.1, 1), (0.3, 0), (0.4, 1), (0.5, 0)])
    with pytest.raises(DesignError, match="uniformly spaced"):
        read_samples_csv(csv)
    csv.write_text("t,h\n0,0\n0.1,x\n")
    with pytest.raises(DesignError, match="line 3"):
        read_samples_csv(csv)


def test_dumps_model_round_trips(paper_design, long_design, tmp_path):
    from dataclasses import replace

    from workbench.modelfile import dumps_model, samples_csv

    for d in (
        paper_design,
        long_design,
        paper_design.with_modification([v.paper for v in paper_design.dsm.variables]),
    ):
        assert loads_model(dumps_model(d), "rt.toml") == d
    n = 16
    T = 1 / 35
    t = tuple(k * T / n for k in range(n))
    h = tuple(0.5 * (1 - math.cos(2 * math.pi * k / n)) for k in range(n))
    sampled = replace(
        paper_design,
        reference=replace(paper_design.reference, kind="samples", samples_t=t, samples_h=h),
    )
    (tmp_path / "shape.csv").write_text(samples_csv(sampled))
    back = loads_model(dumps_model(sampled, samples_file="shape.csv"), "rt.toml", base=tmp_path)
    np.testing.assert_allclose(back.reference.samples_h, h, atol=1e-15)
    assert back.reference.frequency_hz == pytest.approx(35.0)


def test_published_figures_live_in_the_model_file_and_round_trip(tmp_path):
    """The paper's Table 2 is data of the paper's model file, not code keyed on its name: a
    renamed copy keeps them, a feeder without them has none, and they round-trip."""
    d = load_model(PAPER)
    assert d.published_table2["rms_y2"] == (2.51e-5, 1.43e-5) and len(d.published_table2) == 23
    renamed = loads_model(TEXT.replace('name = "paper-feeder"', 'name = "my-feeder"'), "m.toml")
    assert renamed.published_table2 == d.published_table2
    assert loads_model(dumps_model(d), "x.toml") == d
    with pytest.raises(ModelFileError, match=r"published\.table2\.rms_y2"):
        loads_model(TEXT.replace("rms_y2 = [2.51e-5, 1.43e-5]", "rms_y2 = [2.51e-5]"), "m.toml")
