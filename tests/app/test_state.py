"""The dashboard's state: round trip, validation at the field, nothing invalid reaches a worker."""

from pathlib import Path

import pytest

from workbench.app.state import DesignState
from workbench.modelfile import loads_model

TEXT = (Path(__file__).resolve().parents[2] / "models" / "paper-feeder.toml").read_text()


class FakeRunner:
    def __init__(self):
        self.jobs = []

    def start(self, text, kind, settings=None):
        self.jobs.append((text, kind, settings))


@pytest.fixture
def state(paper_design):
    return DesignState(paper_design)


def test_state_round_trips_the_design(state, paper_design):
    assert state.valid and state.errors == {}
    assert state.to_design() == paper_design
    assert loads_model(state.model_text(), "state.toml") == paper_design


def test_an_edit_changes_the_design(state):
    state.EI = 2.5e5
    rows = [dict(r) for r in state.dsm_table]
    rows[0]["upper"] = 4.0
    state.dsm_table = rows
    d = state.to_design()
    assert d.beam.EI == 2.5e5 and d.dsm.variables[0].upper == 4.0 and state.valid


@pytest.mark.parametrize(
    "edit,field",
    [
        (
            lambda s: setattr(s, "dsm_table", [{**s.dsm_table[0], "lower": 6.0}, *s.dsm_table[1:]]),
            "dsm.variables.ma1.lower",
        ),
        (
            lambda s: setattr(s, "actuators", [{**s.actuators[0], "mass": -3.0}, *s.actuators[1:]]),
            "actuators.a1.mass",
        ),
        (lambda s: setattr(s, "ts", 1.0), "simulation.ts"),
        (lambda s: setattr(s, "outputs", ["y2", "y9", "xt"]), "outputs"),
        (lambda s: setattr(s, "omega", [1.0, 2.0]), "dsm.omega"),
    ],
)
def test_an_invalid_edit_shows_at_its_field_and_blocks_the_run(state, edit, field):
    edit(state)
    assert not state.valid and field in state.errors, state.errors
    runner = FakeRunner()
    assert state.submit(runner, "study") is False and runner.jobs == []


def test_a_fixed_edit_clears_the_error_and_submits(state):
    state.ts = 1.0
    assert not state.valid
    state.ts = 1e-5
    assert state.valid and state.errors == {}
    runner = FakeRunner()
    assert state.submit(runner, "dsm") is True
    assert (
        runner.jobs[0][1] == "dsm"
        and loads_model(runner.jobs[0][0], "job.toml").name == "paper-feeder"
    )


def test_two_states_are_independent(paper_design):
    a, b = DesignState(paper_design), DesignState(paper_design)
    a.EI = 1.0e5
    assert b.EI == paper_design.beam.EI


@pytest.mark.parametrize(
    "attr, section, bad, reason, good, loaded",
    [
        ("max_floor_ratio", "dsm", 0.5, "must be at least 1", 2.0, None),
        ("force_bound", "yardsticks", -1.0, "must be positive", 2.0e5, 4.3e5),
    ],
)
def test_an_optional_bound_is_edited_validated_and_carried_to_the_job(
    state, attr, section, bad, reason, good, loaded
):
    """The floor bound and the actuators' force limit: loaded from the file, a bad value named
    by its field, a good one and an empty one (no bound) carried to the job's model text."""
    assert getattr(state, attr) == loaded
    setattr(state, attr, bad)
    assert not state.valid and reason in state.errors[f"{section}.{attr}"]
    for value in (good, None):
        setattr(state, attr, value)
        assert state.valid
        assert (
            getattr(getattr(loads_model(state.model_text(), "state.toml"), section), attr) == value
        )


def test_static_part_and_soft_start_are_edited_validated_and_sent(state):
    """The reference's static choice and soft start (SPEC §2) are sidebar fields: loaded from
    the model, written to the model text the worker gets, and a soft start too long for the
    run is refused at its field."""
    assert state.ref_static == "free" and state.soft_start_periods == 3.0
    state.ref_static = "imposed"
    state.soft_start_periods = 1.5
    assert state.valid
    d = loads_model(state.model_text(), "state.toml")
    assert d.reference.static == "imposed" and d.reference.soft_start_periods == 1.5
    state.soft_start_periods = 20.0  # 0.57 s of soft start in a 0.3 s run
    assert not state.valid and "reference.soft_start_periods" in state.errors


def test_every_bad_scalar_is_listed_at_once(paper_design):
    s = DesignState(paper_design)
    s.param.update(ts=1.0, EI=-5.0)
    assert set(s.errors) == {"beam.EI", "simulation.ts"} and not s.valid
    assert (
        "positive" in s.errors["beam.EI"]
        and "shorter than the duration" in s.errors["simulation.ts"]
    )
    s.param.update(ts=1e-5, EI=1.93e5)
    assert s.errors == {} and s.valid


def test_outputs_the_actuators_cannot_impose_are_refused_before_the_worker(paper_design):
    import numpy as np

    from workbench.solver import assemble

    s = DesignState(paper_design)
    s.outputs = ["y2", "y4", "y1"]
    assert "Gamma_A is singular" in s.errors["outputs"] and not s.valid
    # independently: Gamma_A = S Q_A with Q_A an orthonormal basis of range(B) has rank < N_A
    system = assemble(s.to_design())
    Q, _ = np.linalg.qr(system.B)
    assert (
        np.linalg.matrix_rank(system.selection(["y2", "y4", "y1"]) @ Q, tol=1e-8)
        < system.B.shape[1]
    )
    assert (
        np.linalg.matrix_rank(system.selection(["y2", "y4", "xt"]) @ Q, tol=1e-8)
        == system.B.shape[1]
    )
    s.outputs = ["y2", "y4", "xt"]
    assert s.valid
