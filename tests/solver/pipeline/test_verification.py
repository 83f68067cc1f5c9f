"""The verification shared by every method (solver/verification.py): the simulation of Eq. 1,
the frequency-domain prediction of the last period and the metrics' histories."""

import numpy as np
import pytest

from workbench.solver.inverse.simulation import simulate

PAPER_RMS = {"y2": 2.51e-5, "y4": 9.76e-5, "xt": 1.26e-4}


def test_last_period_matches_the_frequency_domain_prediction(paper_solve, long_solve):
    for r in (paper_solve, long_solve):
        assert r.success, r.message
        for lab, v in r.last_period.items():
            tol = max(0.1 * v["predicted_rms"], 1e-6)
            assert abs(v["simulated_rms"] - v["predicted_rms"]) <= tol, (r.design.name, lab, v)


def test_rk4_and_exact_discretization_agree_on_every_output(paper_solve):
    r = paper_solve
    ex = simulate(r.system, r.inversion.f, r.design.simulation.ts, "exact", "foh").z
    rk = r.simulation.z
    scale = np.abs(ex).max()
    for j, lab in enumerate(r.system.labels):
        peak = np.abs(ex[:, j]).max()
        # 1e-6 of each output's peak; a coordinate the symmetry keeps at rest (phi3) to round-off
        assert np.abs(rk[:, j] - ex[:, j]).max() <= 1e-6 * peak + 1e-12 * scale, lab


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
