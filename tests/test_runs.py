"""workbench.runs: the record, the registry of run kinds and methods, the stored series."""

import dataclasses

import numpy as np
import pytest

from workbench import runs
from workbench.runs import RUN_KINDS, RunRecord, decimate


def test_the_methods_are_the_pipelines_and_every_kind_is_registered_once():
    from workbench.solver.pipeline import METHODS
    from workbench.solver.pipeline import methods as yardsticks
    from workbench.solver.pipeline.solving import YARDSTICKS

    assert runs.METHODS is METHODS  # one registry
    assert set(yardsticks.METHODS) == set(YARDSTICKS) == set(METHODS) - {"causal"}
    assert tuple(RUN_KINDS) == ("solve", "dsm", "study", "tradeoff", "robustness", "sweep")
    assert [k for k, v in RUN_KINDS.items() if v.button] == ["solve", "dsm", "study", "tradeoff"]
    assert RUN_KINDS["solve"].design_names() == {"design": ""}
    assert RUN_KINDS["study"].design_names() == {"original": "original_", "modified": "modified_"}
    assert RUN_KINDS["dsm"].design_names() == {}


def test_settings_are_checked_before_any_work():
    assert runs.check_settings("solve", {"method": "optimal"}) == {"method": "optimal"}
    with pytest.raises(ValueError, match="run kind 'bogus'"):
        runs.check_settings("bogus", {})
    with pytest.raises(ValueError, match="dsm settings: unknown method"):
        runs.check_settings("dsm", {"method": "causal"})
    with pytest.raises(ValueError, match="settings.method: one of causal"):
        runs.check_settings("solve", {"method": "magic"})


def test_the_integrator_override_and_the_floor_bound_are_applied_once(paper_design):
    d = runs.prepare(paper_design, {"integrator": "exact", "max_floor_ratio": 2.0})
    assert d.simulation.integrator == "exact" and d.dsm.max_floor_ratio == 2.0
    assert runs.prepare(paper_design, {}) is paper_design


def test_a_record_is_frozen_and_crosses_a_queue_as_plain_values():
    rec = RunRecord("dsm", {"max_floor_ratio": 2.0}, "ok", "m", {"dsm_s": 1.0}, {"a": 1}, {})
    with pytest.raises(dataclasses.FrozenInstanceError):
        rec.status = "failed"
    doc = rec.as_dict()
    assert set(doc) == {"kind", "settings", "status", "message", "timings", "summary", "arrays"}
    assert RunRecord.from_dict(doc) == rec and rec.ok


def test_decimation_keeps_a_round_stride_the_last_sample_and_every_columns_peak():
    n = 30001
    t = np.arange(n) * 1e-5
    f = np.column_stack([np.sin(2 * np.pi * 35 * t), np.cos(2 * np.pi * 70 * t)])
    f[12347, 1] = -5.0  # a peak off the stride grid
    out = decimate({"t": t, "f": f, "p": np.ones(14)}, ["t", "f"])
    kept = np.searchsorted(t, out["t"])
    assert set(range(0, n, 20)) <= set(kept) and kept[-1] == n - 1 and 12347 in kept
    assert len(out["t"]) <= runs.SERIES_POINTS and out["p"].shape == (14,)
    np.testing.assert_array_equal(np.abs(out["f"]).max(0), np.abs(f).max(0))
    assert decimate({"t": t[:100]}, ["t"])["t"].shape == (100,)  # short series stay whole
