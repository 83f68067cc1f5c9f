"""The whole causal inverse-dynamics chain (SPEC §3-4) on the paper's feeder and another one."""

from dataclasses import replace

import numpy as np
import pytest

from workbench.solver.pipeline.solving import solve

PAPER_RMS = {"y2": 2.51e-5, "y4": 9.76e-5, "xt": 1.26e-4}


def test_paper_feeder_tracks_no_worse_than_the_paper(paper_solve):
    r = paper_solve
    assert r.success, r.message
    for lab, limit in PAPER_RMS.items():
        assert r.metrics.errors[lab]["rms"] <= limit, (lab, r.metrics.errors[lab])
    assert np.all(np.isfinite(r.inversion.f))


def test_forces_balance_eq_1_along_the_planned_motion(paper_solve):
    """Eq. 10 makes the actuated rows of Eq. 3 hold along the planned motion exactly."""
    r = paper_solve
    s, part = r.system, r.partition
    z = r.inversion.z_planned
    h = r.design.simulation.ts
    zd = np.gradient(z, h, axis=0)
    zdd = np.gradient(zd, h, axis=0)
    res = (zdd @ s.M.T + zd @ s.C.T + z @ s.K.T) @ part.Q[:, :3] - r.inversion.f @ part.B_A.T
    # second differences of the samples: accurate away from the kinks of the reference
    rms = np.sqrt(np.mean(res[1000:-1000] ** 2, axis=0))
    # (measured: at most 0.2 % of the force RMS; a wrong term in Eq. 10 would give ~100 %)
    assert np.all(rms < 5e-3 * np.sqrt(np.mean(r.inversion.f**2, axis=0)))


def test_another_feeder_is_inverted_and_verified(long_solve):
    r = long_solve
    assert r.success, r.message
    assert r.system.n == 21 and r.inversion.f.shape[1] == 2
    amp = 4e-3
    for lab in r.design.outputs:
        assert r.metrics.errors[lab]["rms"] < 0.3 * amp


def test_outputs_with_singular_gamma_a_are_refused_with_a_reason(paper_design):
    d = replace(paper_design, outputs=("y1", "y5", "phi3"))
    r = solve(d)
    assert not r.success and "Gamma_A is singular" in r.message
    assert r.inversion is None


def test_a_solve_result_is_built_once_and_hands_on_its_system_and_reference(paper_solve):
    """The result is frozen (a later step adds to it with ``dataclasses.replace``) and carries
    the one assembly and the one reference the solve built and handed to every step."""
    import dataclasses

    from workbench.solver import Reference, assemble

    r = paper_solve
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.success = False
    assert r.reference.period == pytest.approx(1.0 / r.design.reference.frequency_hz)
    np.testing.assert_array_equal(r.system.K, assemble(r.design).K)
    t = r.simulation.t
    np.testing.assert_array_equal(
        r.desired["y2"], Reference(r.design.reference).desired(("y2",), t)[0][0]
    )
    added = dataclasses.replace(r, timings={**r.timings, "conveying_s": 0.0})
    assert "conveying_s" not in r.timings and added.inversion is r.inversion
