"""Sweeps: settings by name, the grid, and a sweep against the linearity of the drive."""

import pytest

from workbench.solver.analysis.sweeps import SweepProblem, sweep_batch, sweep_grid, with_setting
from workbench.solver.model.schema import DesignError


def test_settings_and_grid(paper_design):
    assert with_setting(paper_design, "frequency", 30.0).reference.frequency_hz == 30.0
    assert with_setting(paper_design, "reference.amplitude", 4e-3).reference.amplitude == 4e-3
    assert with_setting(paper_design, "kx", 2e5).supports[2].stiffness == 2e5
    assert with_setting(paper_design, "dsm.homotopy_steps", 4.0).dsm.homotopy_steps == 4
    with pytest.raises(DesignError, match="dsm.homotopy_steps: takes integers"):
        with_setting(paper_design, "dsm.homotopy_steps", 4.5)
    with pytest.raises(DesignError, match="reference.freq: no such setting"):
        with_setting(paper_design, "reference.freq", 30.0)
    with pytest.raises(DesignError, match="reference.amplitude: must not be negative"):
        with_setting(paper_design, "amplitude", -1.0)
    g = sweep_grid([("frequency", 30.0, 40.0, 3), ("kx", 1e5, 2e5, 2)])
    assert [tuple(p.values()) for p in g] == [
        (30.0, 1e5),
        (30.0, 2e5),
        (35.0, 1e5),
        (35.0, 2e5),
        (40.0, 1e5),
        (40.0, 2e5),
    ]


def test_sweep_of_the_amplitude_scales_a_linear_drive(paper_design):
    """Eq. 1 is linear: the periodic inverse's forces and errors scale with the amplitude."""
    problem = SweepProblem(
        design=paper_design,
        points=tuple(sweep_grid([("amplitude", 2.5e-3, 5e-3, 2)])),
        method="periodic",
    )
    a, b = sweep_batch(problem, [0, 1])
    assert a["success"] and b["success"]
    for key in ("max_e_yt", "max_e_phi", "rms_y2", "avg_rms_f", "max_f2"):
        assert b["summary"][key] == pytest.approx(2 * a["summary"][key], rel=1e-9), key
    bad = SweepProblem(design=paper_design, points=({"simulation.ts": 0.5},), method="periodic")
    with pytest.raises(DesignError, match="simulation.ts"):
        bad.design_at(0)
