"""Yardsticks (issue 5, first part): exact periodic inverse and best-uniformity forces."""

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from workbench.solver import Reference, assemble
from workbench.solver.simulation import simulate
from workbench.solver.yardsticks import (
    best_uniformity_forces,
    harmonics_for_tolerance,
    periodic_inverse_forces,
    ramp,
    synthesize,
    tradeoff_curve,
    uniformity_cost,
)


@pytest.fixture(scope="module")
def setup(paper_design):
    return assemble(paper_design), paper_design, Reference(paper_design.reference)


def test_harmonic_count_meets_the_tolerance(setup):
    _, _, ref = setup
    K = harmonics_for_tolerance(ref, 1e-7)
    t = np.linspace(0, ref.period, 4001)
    h, _, _ = ref.shape(t)
    c = ref.shape_coefficients(K)
    k = np.arange(K + 1)
    rec = np.real(np.exp(1j * ref.omega * np.multiply.outer(t, k)) @ (np.where(k == 0, 1, 2) * c))
    assert np.abs(rec - h).max() <= 1e-7
    assert harmonics_for_tolerance(ref, 1e-6) < K < harmonics_for_tolerance(ref, 1e-8)


def test_synthesis_matches_the_direct_sum(setup):
    s, d, ref = setup
    hf = periodic_inverse_forces(s, d, 150)
    t = np.linspace(0, 0.05, 777)
    direct = np.real(np.exp(1j * ref.omega * np.multiply.outer(t, hf.orders)) @ hf.f)
    assert_allclose(synthesize(hf, ref.omega, t), direct, rtol=0, atol=1e-9 * np.abs(direct).max())


def test_exact_periodic_forces_track_the_imposed_outputs_once_settled(setup):
    """After the ramp-in and the support's slow mode (-13 1/s) settle: 1e-6 of the peak."""
    s, d, ref = setup
    K = harmonics_for_tolerance(ref, 1e-8)
    hf = periodic_inverse_forces(s, d, K)
    t = np.arange(150001) * 1e-5
    f = ramp(t, 3 * ref.period)[:, None] * synthesize(hf, ref.omega, t)
    z = simulate(s, f, 1e-5, "rk4").z
    des, _, _ = ref.desired(d.outputs, t)
    sel = t >= t[-1] - ref.period
    e = des.T[sel] - z[sel][:, [s.index(o) for o in d.outputs]]
    assert np.all(np.abs(e).max(axis=0) <= 1e-6 * np.abs(des).max(axis=1))


def test_least_squares_forces_beat_the_exact_inverse_on_uniformity(setup):
    s, d, _ = setup
    K = 40
    exact = periodic_inverse_forces(s, d, K)
    best = best_uniformity_forces(s, d, K)
    assert uniformity_cost(s, d, best) < uniformity_cost(s, d, exact)
    # and no other forces do better: a random perturbation of the optimum costs more
    rng = np.random.default_rng(0)
    for _ in range(5):
        pert = replace(best, f=best.f * (1 + 1e-3 * rng.normal(size=best.f.shape)), z=None)
        from workbench.solver.frequency import receptance_B

        z = np.einsum("hij,hj->hi", receptance_B(s, best.s), pert.f)
        assert uniformity_cost(s, d, replace(pert, z=z)) > uniformity_cost(s, d, best)


def test_tradeoff_curve_trades_uniformity_for_force(setup):
    s, d, _ = setup
    curve = tradeoff_curve(s, d, 20, [0.0, 1e-16, 1e-14, 1e-12])
    nonu = [c["nonuniformity_rms"] for c in curve]
    force = [np.mean(c["force_rms"]) for c in curve]
    assert all(a <= b * (1 + 1e-12) for a, b in zip(nonu, nonu[1:], strict=False))
    assert all(a >= b * (1 - 1e-12) for a, b in zip(force, force[1:], strict=False))
    assert force[-1] < force[0]
