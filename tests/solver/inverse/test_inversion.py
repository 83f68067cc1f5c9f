"""The causal inversion (Eqs. 9, 6, 10): the planned motion meets the map it inverts at every
step, and once the stable internal dynamics has settled the forces are the frequency domain's."""

import numpy as np

from workbench.solver.inverse.frequency import causal_chain, harmonic_s
from workbench.solver.inverse.inversion import causal_inversion

W = 2 * np.pi * 35.0
AMP = np.array([1e-3, -5e-4, 2e-4])


def _eta(t):
    s, c = np.sin(W * t), np.cos(W * t)
    return AMP[:, None] * s, AMP[:, None] * W * c, -AMP[:, None] * W**2 * s


def _invert(res, h, duration=0.4):
    red = res.redefinition
    t = np.arange(int(round(duration / h)) + 1) * h
    inv = causal_inversion(
        res.partition, red.fictitious_map, red.internal, _eta, t, integrator="exact"
    )
    return t, inv


def test_the_planned_motion_meets_the_inverted_map_at_every_step(paper_solve):
    t, inv = _invert(paper_solve, 2e-5, 0.1)
    S = paper_solve.redefinition.fictitious_map.S
    np.testing.assert_allclose(inv.z_planned @ S.T, _eta(t)[0].T, atol=1e-12 * AMP.max())
    assert inv.f.shape == (t.size, AMP.size) and np.all(np.isfinite(inv.f))


def test_the_settled_forces_converge_to_the_chains_steady_state_at_second_order(paper_solve):
    """Once the stable internal dynamics has settled (0.4 s against poles of real part -56 1/s
    and less), the forces are the frequency domain's, to the sampled forcing's O(h^2)."""
    res = paper_solve
    red = res.redefinition
    assert red.internal.poles.real.max() < -40.0
    fmap = red.fictitious_map
    E = (AMP / 1j)[None, :]  # a sin(wt) = Re(-j a e^{jwt})
    f1 = causal_chain(res.system, res.partition, fmap, red.internal, fmap, harmonic_s(W, [1]), E).f
    errors = []
    for h in (2e-5, 1e-5):
        t, inv = _invert(res, h)
        last = t >= t[-1] - 1 / 35.0
        want = np.real(f1[0][None, :] * np.exp(1j * W * t[last])[:, None])
        errors.append(np.abs(inv.f[last] - want).max() / np.abs(want).max())
    assert errors[1] < 3e-3
    assert 3.5 < errors[0] / errors[1] < 4.5  # second order in the step
