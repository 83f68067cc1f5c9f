"""The whole causal inverse-dynamics chain (SPEC §3-4) on the paper's feeder and another one."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import min_phase_design

from workbench.solver.pipeline import solve
from workbench.solver.simulation import simulate

PAPER_RMS = {"y2": 2.51e-5, "y4": 9.76e-5, "xt": 1.26e-4}


def test_paper_feeder_tracks_no_worse_than_the_paper(paper_solve):
    r = paper_solve
    assert r.success, r.message
    for lab, limit in PAPER_RMS.items():
        assert r.metrics.errors[lab]["rms"] <= limit, (lab, r.metrics.errors[lab])
    assert np.all(np.isfinite(r.inversion.f))


def test_last_period_matches_the_frequency_domain_prediction(paper_solve, long_solve):
    for r in (paper_solve, long_solve):
        assert r.success, r.message
        for lab, v in r.last_period.items():
            tol = max(0.1 * v["predicted_rms"], 1e-6)
            assert abs(v["simulated_rms"] - v["predicted_rms"]) <= tol, (r.design.name, lab, v)


def test_stabilized_poles_meet_the_settings(paper_solve):
    rd = paper_solve.redefinition
    st = paper_solve.design.redefinition
    p = rd.stabilized_poles
    assert rd.success and rd.internal.regular
    assert p.real.max() <= -st.sigma
    assert np.abs(p).max() <= st.max_pole
    # exactly one exact pole was unstable; every stable exact pole has a spillover entry
    assert np.sum(rd.exact_poles.real > 0) == 1
    assert len(rd.spillover) == np.sum(rd.exact_poles.real < 0)


def test_rk4_and_exact_discretization_agree_on_every_output(paper_solve):
    r = paper_solve
    ex = simulate(r.system, r.inversion.f, r.design.simulation.ts, "exact", "foh").z
    rk = r.simulation.z
    for j, lab in enumerate(r.system.labels):
        peak = np.abs(ex[:, j]).max()
        assert np.abs(rk[:, j] - ex[:, j]).max() <= 1e-6 * peak, lab


def test_minimum_phase_exact_inverse_tracks_to_discretization_precision(paper_design):
    errs = []
    for ts in (1e-5, 5e-6):
        r = solve(min_phase_design(paper_design, ts=ts))
        assert r.success and r.redefinition.mode == "none", r.message
        assert np.allclose(r.redefinition.S_tilde, r.output_map.S)
        errs.append(max(r.metrics.errors[o]["max"] for o in r.design.outputs))
    amplitude = 5e-3
    assert errs[0] < 1e-5 * amplitude
    # the only error left is the discretization's: it falls at least as h^2
    assert errs[1] < errs[0] / 3.5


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


def test_a_redefinition_that_misses_the_margin_is_reported(paper_design):
    S = np.zeros((3, 14))
    for i, j in enumerate((2, 6, 10)):
        S[i, j] = 1.0
        S[i, 11 + i] = 0.03  # regular, but leaves a pole in the right half plane
    d = replace(
        paper_design,
        redefinition=replace(paper_design.redefinition, mode="manual", matrix=tuple(map(tuple, S))),
    )
    r = solve(d)
    assert not r.success and "does not reach the margin" in r.message
    assert r.inversion is None and r.redefinition.internal.max_real > 0


def test_a_step_too_long_for_rk4_is_refused(paper_design):
    r = solve(min_phase_design(paper_design, ts=2e-4))
    assert not r.success and "simulation.ts" in r.message and "too long" in r.message
    assert r.inversion is None


def test_exact_inversion_is_refused_when_the_internal_dynamics_is_singular(paper_design):
    r = solve(replace(paper_design, redefinition=replace(paper_design.redefinition, mode="none")))
    assert not r.success and "singular" in r.message


@pytest.mark.parametrize("which", ["paper", "long"])
def test_metrics_histories_are_consistent(which, paper_solve, long_solve):
    r = paper_solve if which == "paper" else long_solve
    m = r.metrics
    for k in ("e_eta", "e_yni", "e_phi", "e_yt"):
        assert m.histories[k].shape == r.simulation.t.shape
        assert m.summary[f"max_{k}"] == pytest.approx(m.histories[k].max())
    e = {lab: m.error_series[:, i] for i, lab in enumerate(m.labels)}
    eta = np.sqrt(np.mean([e[o] ** 2 for o in r.design.outputs], axis=0))
    np.testing.assert_allclose(m.histories["e_eta"], eta)
    f = r.inversion.f
    for i, name in enumerate(r.system.forces):
        assert m.forces[name]["rms"] == pytest.approx(np.sqrt(np.mean(f[:, i] ** 2)))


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
