"""Issue 16, resources and bad numbers: unbounded work, extreme values and meaningless runs
are refused from the outside (exit 2, one stderr line naming the setting, no traceback)
before anything heavy runs; the dashboard's validation applies the same bounds."""

import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from workbench.cli import main
from workbench.modelfile import loads_model
from workbench.solver.model import budget

ROOT = Path(__file__).resolve().parents[1]
TEXT = (ROOT / "models" / "paper-feeder.toml").read_text()
ENV = {
    **os.environ,
    "PYTHONPATH": str(ROOT),
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


def edit(text=TEXT, **subs):
    """Replace ``key = value`` (first occurrence after an optional table header) in the model."""
    for spec, value in subs.items():
        table, key = spec.split("__") if "__" in spec else ("", spec)
        start = text.index(f"[{table}]") if table else 0
        m = re.compile(rf"^{re.escape(key)}\s*=.*$", re.M).search(text, start)
        assert m, spec
        text = text[: m.start()] + f"{key} = {value}" + text[m.end() :]
    return text


NO_NODAL = re.sub(r"\[nodal_masses\]\nvalues = .*\n", "", TEXT)
NO_NODAL = re.sub(
    r"\[\[dsm\.variables\]\]\nname = \"m\d\"\nkind = \"nodal_mass\"(\n[^\[\n].*)*\n", "", NO_NODAL
)
NO_NODAL = NO_NODAL.replace("\n\n\n", "\n\n")

NO_DSM = TEXT[: TEXT.index("[[dsm.variables]]")] + TEXT[TEXT.index("[yardsticks]") :]

CASES = [
    # (id, model text, field named, words in the reason)
    ("elements", edit(NO_NODAL, elements=10000), "beam.elements", "more than the 200"),
    ("duration", edit(duration=500), "simulation.duration", "GB of time series"),
    (
        "red-harmonics",
        edit(redefinition__harmonics=100000),
        "redefinition.harmonics",
        "more than the 500",
    ),
    ("homotopy-int", edit(homotopy_steps=100000000), "dsm.homotopy_steps", "more than the 1000"),
    ("homotopy-float", edit(homotopy_steps="1e8"), "dsm.homotopy_steps", "expected an integer"),
    ("ref-harmonics", edit(count=5000), "reference.harmonics.count", "more than the 100"),
    ("knots", edit(knot_spacing="1e-7"), "yardsticks.knot_spacing", "knots"),
    ("EI-huge", edit(EI="1e300"), "beam.EI", "outside the range"),
    ("EI-tiny", edit(EI="1e-300"), "beam.EI", "outside the range"),
    ("rhoA-huge", edit(rhoA="1e300"), "beam.rhoA", "outside the range"),
    ("alpha-huge", edit(alpha="1e300"), "damping.alpha", "outside the range"),
    ("beta-huge", edit(beta="1e300"), "damping.beta", "outside the range"),
    ("mass-tiny", edit(mass="1e-300", lower="0.0"), "actuators.a1.mass", "outside the range"),
    (
        "support-zero",
        NO_DSM.replace(
            'direction = "x"       # on x_t\nstiffness = 1.8e5', 'direction = "x"\nstiffness = 0.0'
        ),
        "supports.kx.stiffness",
        "singular",
    ),
    ("leaf-zero", edit(NO_DSM, actuators__stiffness="0.0"), "actuators.a1.stiffness", "singular"),
    ("dsm-bound-huge", edit(upper="1e300"), "dsm.variables.ma1.upper", "outside the range"),
    ("frequency-huge", edit(frequency_hz="1e6"), "reference.frequency_hz", "outside the range"),
    ("steps-per-period", edit(frequency_hz="5000.0"), "simulation.ts", "steps per period"),
    (
        "shorter-than-period",
        edit(frequency_hz="1.0", duration="0.3"),
        "simulation.duration",
        "shorter than one period",
    ),
    ("sine-3", edit(kind='"sine"'), "reference.harmonics.count", "has only 1"),
    ("amplitude-zero", edit(amplitude="0.0"), "reference.amplitude", "nothing to track"),
    ("typo-table", TEXT.replace("[simulation]", "[simulaton]"), "simulaton", "tables: "),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_the_model_file_refuses_with_the_setting_and_the_figure(case, tmp_path, capsys):
    _, text, field, words = case
    model = tmp_path / "m.toml"
    model.write_text(text)
    assert main(["model", str(model)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f": {field}: " in err and words in err, err
    if case[0] == "typo-table":
        assert "beam" in err and "simulation" in err and "reference" in err


@pytest.mark.parametrize("command", ["solve", "dsm", "study"])
def test_every_command_refuses_before_heavy_work(command, tmp_path, capsys):
    """``solve`` refuses a sine reference with 3 harmonics like ``model`` and ``dsm`` do;
    a run that would take hours (1e5 harmonics in the prediction) is refused at once."""
    for text, words in (
        (edit(kind='"sine"'), "has only 1"),
        (edit(redefinition__harmonics=100000), "redefinition.harmonics"),
    ):
        model = tmp_path / "m.toml"
        model.write_text(text)
        assert main([command, str(model)]) == 2
        out = capsys.readouterr()
        assert (
            words in out.err
            and "homotopy step" not in out.out
            and len(out.err.strip().splitlines()) == 1
        )


def test_the_shipped_models_are_within_the_budget(paper_design, long_design):
    for d in (paper_design, long_design):
        est = budget.check_budget(d)
        assert (
            est["series_bytes"] < budget.MAX_SERIES_BYTES
            and est["steps_per_period"] >= budget.MIN_STEPS_PER_PERIOD
        )
    est = budget.estimate(paper_design)
    # the figure is steps x (states + forces) x 8 bytes x copies, computed independently here
    assert (
        est["steps"] == 30001 and est["series_bytes"] == 30001 * (14 + 3) * 8 * budget.SERIES_COPIES
    )
    assert est["steps_per_period"] == pytest.approx(1 / (12 * 35.0 * 1e-5))


def _run(args, timeout=60):
    t0 = time.monotonic()
    r = subprocess.run(
        [sys.executable, "-m", "workbench", *args],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=timeout,
    )
    return r, time.monotonic() - t0


def test_a_device_as_model_file_is_refused_from_outside():
    r, _ = _run(["model", "/dev/zero"])
    assert r.returncode == 2 and "not a regular file" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_a_huge_model_file_is_refused_by_its_size(tmp_path, capsys):
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(64 * 2**20)  # a sparse 64 MB file
    assert main(["model", str(big)]) == 2
    assert "more than the 4 MB" in capsys.readouterr().err


def _samples_model(tmp_path, rows, name="shape.csv"):
    csv = tmp_path / name
    csv.write_text("t,h\n" + "\n".join(f"{t!r},{h}" for t, h in rows) + "\n")
    text = TEXT.replace('kind = "rise-drop"', f'kind = "samples"\nsamples_file = "{name}"').replace(
        "frequency_hz = 35.0   # T_F = 1/35 s\n", ""
    )
    model = tmp_path / "m.toml"
    model.write_text(text)
    return model


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_nan_or_inf_in_a_samples_csv_is_refused(tmp_path, bad):
    T, n = 1 / 35, 40
    rows = [(k * T / n, 0.5 * (1 - math.cos(2 * math.pi * k / n))) for k in range(n + 1)]
    rows[7] = (rows[7][0], bad)
    model = _samples_model(tmp_path, rows)
    r, _ = _run(["model", str(model)])
    assert (
        r.returncode == 2
        and "reference.samples_file" in r.stderr
        and "line 9: not a finite number" in r.stderr
    )
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_a_device_as_samples_file_is_refused(tmp_path, capsys):
    text = TEXT.replace('kind = "rise-drop"', 'kind = "samples"\nsamples_file = "/dev/zero"')
    model = tmp_path / "m.toml"
    model.write_text(text)
    assert main(["model", str(model)]) == 2
    assert "reference.samples_file" in capsys.readouterr().err


def test_the_dashboard_state_applies_the_same_bounds(paper_design):
    from workbench.app.state import DesignState

    class Runner:
        jobs = []

        def start(self, *a):
            self.jobs.append(a)

    st = DesignState(paper_design)
    assert st.valid
    st.EI = 1e300
    assert not st.valid and "beam.EI" in st.errors and "outside the range" in st.errors["beam.EI"]
    st.EI = paper_design.beam.EI
    st.frequency_hz = 5000.0
    assert not st.valid and "steps per period" in st.errors["simulation.ts"]
    r = Runner()
    assert st.submit(r, "solve") is False and r.jobs == []  # never reaches the worker
    st.frequency_hz = 35.0
    assert st.valid and st.submit(r, "solve") and len(r.jobs) == 1


def test_the_worker_path_refuses_too(paper_design):
    """The worker loads the job's model text with ``loads_model``: the same bounds hold there."""
    from dataclasses import replace

    from workbench.modelfile import ModelFileError, dumps_model

    text = dumps_model(paper_design).replace("\nharmonics = 12", "\nharmonics = 100000")
    assert "harmonics = 100000" in text
    with pytest.raises(ModelFileError, match="redefinition.harmonics"):
        loads_model(text, "dashboard model")
    assert replace(paper_design) == loads_model(dumps_model(paper_design), "x")


def test_a_tradeoff_with_too_many_bounds_is_refused(tmp_path, capsys):
    model = tmp_path / "m.toml"
    model.write_text(TEXT)
    assert main(["tradeoff", str(model), "--ratios", ",".join(["2"] * 500)]) == 2
    assert "tradeoff.ratios: 500 is more than the 12" in capsys.readouterr().err


def test_a_deeply_nested_model_file_is_a_syntax_error(tmp_path, capsys):
    model = tmp_path / "deep.toml"
    model.write_text('name = "x"\ndescription = ' + "[" * 50000 + "]" * 50000 + "\n")
    assert main(["model", str(model)]) == 2
    assert "syntax: nested too deeply" in capsys.readouterr().err
