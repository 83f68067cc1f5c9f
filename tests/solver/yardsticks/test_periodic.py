"""Yardsticks (issue 5, first part): exact periodic inverse and best-uniformity forces."""

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from workbench.solver import Reference, assemble
from workbench.solver.inverse.simulation import simulate
from workbench.solver.yardsticks.periodic import (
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
    h, _, _ = ref.periodic_shape(t)  # the coefficients describe the steady periodic motion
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
        from workbench.solver.inverse.frequency import receptance_B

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


def test_dsm_for_uniformity_beats_eq_21_on_its_own_objective(paper_design):
    from workbench.solver.dsm.damped import damped_model, uniformity_residual
    from workbench.solver.dsm.modification import structural_modification

    d = replace(paper_design, dsm=replace(paper_design.dsm, objective="uniformity"))
    r = structural_modification(d)
    c = r.comparison
    assert (
        c["uniformity_residual"]["uniformity"]
        <= c["uniformity_residual"]["eq21"]
        <= c["uniformity_residual"]["p=0"]
    )
    assert c["eq21_cost"]["eq21"] <= c["eq21_cost"]["uniformity"]
    assert np.all(r.p >= r.problem.lower - 1e-12) and np.all(r.p <= r.problem.upper + 1e-12)
    assert uniformity_residual(damped_model(d, r.problem), r.p) == pytest.approx(
        c["uniformity_residual"]["uniformity"]
    )


def test_study_with_yardsticks_reports_the_distance_to_the_limit(paper_design, shared_store):
    from workbench.solver.dsm.study import run_study

    st = run_study(paper_design, methods=("causal", "uniform"), cache=shared_store)
    rows = {(r["method"], r["design"]): r for r in st.distance}
    assert set(rows) == {(m, w) for m in ("causal", "uniform") for w in ("original", "modified")}
    for w in ("original", "modified"):
        assert rows[("uniform", w)]["ratio_to_limit"] == pytest.approx(1.0, rel=1e-9)
        assert rows[("causal", w)]["ratio_to_limit"] > 1.0
    # the modification brings the limit itself down: the mechanics became more uniform
    assert rows[("uniform", "modified")]["limit"] < rows[("uniform", "original")]["limit"]


@pytest.mark.parametrize("static", ["imposed", "free"])
def test_static_offset_and_vibration_match_the_simulated_last_period(paper_design, static):
    """The steady static offset (order-0 error phasor) and the vibration RMS (orders >= 1) of the
    periodic inverse against the mean and the mean-removed RMS of the simulated errors over
    the last period (time domain against frequency domain)."""
    from workbench.solver.pipeline.solving import solve

    d = replace(
        paper_design,
        reference=replace(
            paper_design.reference,
            static=static,
            soft_start_periods=0.0 if static == "imposed" else 3.0,
        ),
        simulation=replace(paper_design.simulation, duration=0.6, integrator="exact"),
    )
    d = d.with_modification([v.paper or 0.0 for v in d.dsm.variables])
    r = solve(d, method="periodic")
    t = r.simulation.t
    last = t > t[-1] - Reference(d.reference).period + 1e-12
    for lab in ("y1", "y3", "y5"):
        e = r.desired[lab][last] - r.simulation.z[last, r.system.index(lab)]
        scale = r.steady["errors_rms"][lab]
        assert r.steady["static_offset"][lab] == pytest.approx(e.mean(), abs=0.01 * scale)
        assert r.steady["vibration_rms"][lab] == pytest.approx(
            np.sqrt(np.mean((e - e.mean()) ** 2)), rel=0.01
        )
        assert r.steady["errors_rms"][lab] ** 2 == pytest.approx(
            r.steady["static_offset"][lab] ** 2 + r.steady["vibration_rms"][lab] ** 2
        )
    if static == "free":
        assert all(v == 0 for v in r.steady["static_offset"].values())
    else:  # the Table-1 design's static bend of y3 (SPEC §2: 0.45 mm)
        assert r.steady["static_offset"]["y3"] > 3e-4
