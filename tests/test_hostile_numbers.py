"""One budget for every number (issue 32): model fields that had no upper bound, the omega
list against the harmonics, and the command-line numbers, each refused before any work with
one line naming the field or the option."""

import re
from pathlib import Path

import pytest

from workbench.cli import main
from workbench.modelfile import loads_model
from workbench.solver.model.budget import CLI_LIMITS, check_budget, check_cli_number
from workbench.solver.model.schema import DesignError

ROOT = Path(__file__).resolve().parents[1]
MODEL = str(ROOT / "models" / "paper-feeder.toml")
TEXT = (ROOT / "models" / "paper-feeder.toml").read_text()


def put(table: str, key: str, value: str) -> str:
    """The paper's model with ``key = value`` in ``[table]`` (replaced, or added first)."""
    head = f"[{table}]\n"
    start = TEXT.index(head) + len(head)
    end = TEXT.find("\n[", start)
    body = TEXT[start:end]
    line = re.compile(rf"^{re.escape(key)}\s*=.*$", re.M)
    body = line.sub(f"{key} = {value}", body) if line.search(body) else f"{key} = {value}\n" + body
    return TEXT[:start] + body + TEXT[end:]


@pytest.mark.parametrize(
    "table, key, value, field",
    [
        ("conveying", "gravity", "1e300", "conveying.gravity"),
        ("conveying", "mu_s", "1e300", "conveying.mu_s"),
        ("conveying", "steady_periods", "1000000000000000000", "conveying.steady_periods"),
        ("reference", "throw_angle_deg", "1e300", "reference.throw_angle_deg"),
        ("reference", "amplitude", "1e-300", "reference.amplitude"),
        ("reference", "rise_fraction", "1e-300", "reference.rise_fraction"),
        ("redefinition", "sigma", "1e300", "redefinition.sigma"),
        ("redefinition", "max_pole", "1e300", "redefinition.max_pole"),
        ("redefinition", "max_pole", "1e-300", "redefinition.max_pole"),
        ("redefinition", "zero_spread", "1e300", "redefinition.zero_spread"),
        ("redefinition", "ramp_periods", "1e300", "redefinition.ramp_periods"),
        ("yardsticks", "force_bound", "1e300", "yardsticks.force_bound"),
        ("dsm", "omega", "[1e300, 1e3, 1.0]", "dsm.omega[0]"),
        ("dsm", "omega", "[1e5, 1e3, 1.0, 1.0, 1.0, 1.0, 1.0]", "dsm.omega"),
    ],
)
def test_absurd_model_values_are_refused_naming_the_field(table, key, value, field):
    with pytest.raises((DesignError, ValueError)) as err:
        check_budget(loads_model(put(table, key, value)))
    assert f"{field}:" in str(err.value)


def test_the_shipped_values_stay_accepted():
    check_budget(loads_model(put("reference", "rise_fraction", "0.4")))
    check_budget(loads_model(put("conveying", "steady_periods", "10000")))


def test_an_integer_setting_has_an_upper_bound_too():
    with pytest.raises(ValueError, match=r"conveying.steady_periods: must be at most 10000"):
        loads_model(put("conveying", "steady_periods", "10001"))


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["robustness", MODEL, "--tolerance", "kx=5", "--seed", "-1"],
            "--seed: must be at least 0",
        ),
        (["robustness", MODEL, "--tolerance", "kx=5", "--samples", "1000000"], "--samples: must"),
        (["robustness", MODEL, "--tolerance", "kx=1e308"], "--tolerance kx: must be a percentage"),
        (["robustness", MODEL, "--tolerance", "kx=500"], "--tolerance kx: must be a percentage"),
        (["robustness", MODEL, "--tolerance", "kx=5", "--workers", "64"], "--workers: must be"),
        (["robustness", MODEL, "--tolerance", "kx=5", "--batch-size", "0"], "--batch-size"),
        (["sweep", MODEL, "--vary", "kx=1e5:2e5:1000000"], "--vary kx: N = 1000000"),
        (
            ["sweep", MODEL, "--vary", "kx=1e5:2e5:1000", "--vary", "ka1=1e5:2e5:1000"],
            "the grid has 1000000 points",
        ),
        (["serve", "--port", "70000"], "--port: must be at most 65535"),
        (["view", "sessions/paper-study", "--port", "-1"], "--port: must be at least 0"),
        (["export-forces", MODEL, "--out", "x.csv", "--rate", "1e9"], "--rate: must be at most"),
        (["export-forces", MODEL, "--out", "x.csv", "--rate", "nan"], "--rate: must be a finite"),
        (
            ["dsm", MODEL, "--max-floor-ratio", "1e300"],
            "dsm.max_floor_ratio: must be at most 1e+06",
        ),
    ],
)
def test_cli_numbers_are_refused_before_any_work(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may be written; the relative x.csv would land here
    assert main(argv) == 2
    out = capsys.readouterr()
    err = out.err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert out.out == "" and list(tmp_path.iterdir()) == []


def test_a_drive_longer_than_the_budget_is_refused_before_the_solve(capsys, tmp_path):
    long = tmp_path / "long.toml"
    long.write_text(
        TEXT.replace("duration = 0.3 ", "duration = 15.0 ").replace("ts = 1.0e-5 ", "ts = 1.0e-4 ")
    )
    out = tmp_path / "x.csv"
    assert main(["export-forces", str(long), "--out", str(out), "--rate", "1e6", "--span", "run"])
    err = capsys.readouterr().err
    assert "--rate: 1e+06 Hz over 15 s is 1.5e+07 samples" in err and not out.exists()


def test_the_limits_are_documented_in_one_table():
    assert set(CLI_LIMITS) >= {"--rate", "--samples", "--seed", "--port", "sweep.points"}
    check_cli_number("--port", 0)  # any free port
    with pytest.raises(DesignError, match="expected a number"):
        check_cli_number("--samples", True)


def test_a_numeric_desired_gain_and_a_manual_matrix_are_bounded():
    with pytest.raises(ValueError, match=r"reference.desired.y2: 1e\+300 is outside"):
        check_budget(loads_model(put("reference.desired", "y2", "1e300")))
    row = ", ".join(["1e300"] + ["0.0"] * 13)
    text = put("redefinition", "mode", '"manual"')
    text = put_in(text, "redefinition", "matrix", f"[[{row}], [{row}], [{row}]]")
    with pytest.raises(ValueError, match=r"redefinition.matrix\[0\]\[0\]"):
        check_budget(loads_model(text))


def put_in(text, table, key, value):
    head = f"[{table}]\n"
    i = text.index(head) + len(head)
    return text[:i] + f"{key} = {value}\n" + text[i:]


def test_an_argparse_error_is_one_line_and_exit_2(capsys):
    assert main(["robustness", MODEL, "--samples", "1e9"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "workbench robustness: error: argument --samples: invalid int value: '1e9'"
