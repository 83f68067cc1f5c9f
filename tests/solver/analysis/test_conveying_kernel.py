"""The compiled part's run (solver/conveying_kernel.py) against the vectorised Python
reference (tests/solver/conveying_reference.py): the same event logic and sums, so the same
motion to round-off, over several regimes, and the paper run's figures to 1e-9."""

import numpy as np
import pytest
from test_conveying import T, W, rigid_throw, speed

from workbench.solver.analysis.conveying import PHASES, conveying_of_run, part_motion, surface_loads

REGIMES = [
    # amplitude, mu_s, mu_k, restitution, impact friction, inclination [deg]
    (0.3e-3, 0.4, 0.3, 0.0, True, 0.0),  # sliding only
    (1e-3, 0.3, 0.3, 0.0, True, 0.0),  # hops
    (3e-3, 0.3, 0.25, 0.5, True, 4.0),  # bouncing on an incline
    (2e-3, 0.5, 0.4, 0.2, False, -3.0),  # landings without the Coulomb impulse
]


@pytest.mark.parametrize("A,mu_s,mu_k,e,fric,incl", REGIMES)
def test_the_compiled_part_is_the_reference_part(A, mu_s, mu_k, e, fric, incl):
    """Same event logic, same grouping of the sums: the same motion to round-off and the
    same phase segments, over several regimes and chunk sizes."""
    from conveying_reference import reference_part_motion

    t = np.arange(0, 7 * T, 1e-5)
    ax, ay = rigid_throw(A, t)
    phi = 2e-3 * np.sin(W * t + 0.3)
    P, Q = surface_loads(ax, ay, phi, direction=-1, inclination_deg=incl)
    kw = dict(mu_s=mu_s, mu_k=mu_k, restitution=e, impact_friction=fric)
    for chunk in (256, 7):
        got = part_motion(t, P, Q, chunk=chunk, **kw)
        want = reference_part_motion(t, P, Q, chunk=chunk, **kw)
        scale = max(np.abs(want.u).max(), 1e-12)
        assert np.abs(got.u - want.u).max() <= 1e-12 * scale
        assert np.abs(got.v - want.v).max() <= 1e-12 * max(np.abs(want.v).max(), 1e-12)
        assert np.abs(got.w - want.w).max() <= 1e-12 * max(np.abs(want.w).max(), 1e-12)
        assert np.array_equal(got.segment_phase, want.segment_phase)
        np.testing.assert_allclose(got.segment_start, want.segment_start, rtol=0, atol=1e-12)
        v_got, sh_got = speed(got, t)
        v_want, sh_want = speed(want, t)
        assert v_got == pytest.approx(v_want, rel=1e-9, abs=1e-15)
        np.testing.assert_allclose(sh_got, sh_want, rtol=0, atol=1e-9)
    assert len(want.segment_phase) > 3  # every regime changes phase (the comparison can fail)


def test_the_runs_conveying_figures_are_the_reference_paths(paper_solve):
    """The paper run's figures (compiled parts, every node's loads at once, the chosen
    accelerations only) against the reference path (per-node loads, the full solve of
    Eq. 1's accelerations, the Python parts): the same to 1e-9."""
    from conveying_reference import reference_part_motion

    import workbench.solver.analysis.conveying as conv

    res = paper_solve
    got = conveying_of_run(res)
    sim, system = res.simulation, res.system
    nodes = tuple(range(1, res.design.beam.nodes + 1))
    rhs = res.inversion.f @ system.B.T - sim.zdot @ system.C.T - sim.z @ system.K.T
    zdd = np.linalg.solve(system.M, rhs.T).T
    st = res.design.conveying
    want = []
    for n in nodes:
        P, Q = surface_loads(
            zdd[:, system.index("xt")],
            zdd[:, system.index(f"y{n}")],
            sim.z[:, system.index(f"phi{n}")],
            direction=got.direction,
        )
        pm = reference_part_motion(sim.t, P, Q, mu_s=st.mu_s, mu_k=st.mu_k)
        want.append(pm)
    ta, tb = got.window
    i0 = int(np.argmin(np.abs(sim.t - ta)))
    for node, pm in zip(got.nodes, want, strict=True):
        assert node.speed == pytest.approx((pm.u[-1] - pm.u[i0]) / (tb - ta), rel=1e-9)
        np.testing.assert_allclose(
            [node.shares[p] for p in PHASES], pm.shares(ta, tb), rtol=0, atol=1e-9
        )
        assert node.max_flight_height == pytest.approx(pm.w[i0:].max(), rel=1e-9)
        assert node.first_flight == pytest.approx(pm.first_flight, rel=1e-9)
    np.testing.assert_allclose(
        conv.tray_accelerations(system, sim.z, sim.zdot, res.inversion.f),
        zdd,
        rtol=0,
        atol=1e-9 * np.abs(zdd).max(),
    )
