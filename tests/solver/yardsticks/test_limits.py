"""The non-minimum-phase floor: analytic transform, a finite-horizon least-squares inverse, the
feeder."""

import numpy as np
import pytest
import scipy.linalg as sla
from numpy.testing import assert_allclose

from workbench.solver import assemble
from workbench.solver.inverse.internal import rosenbrock_zeros
from workbench.solver.yardsticks.limits import design_floor, laplace_of_periodic


def test_laplace_of_a_periodic_shape_matches_the_closed_form():
    w = 2 * np.pi * 35.0
    s = np.array([3.0, 76.9, 120.0 + 40.0j])
    H = laplace_of_periodic(lambda t: 0.5 * (1 - np.cos(w * t)), 2 * np.pi / w, s)
    exact = 0.5 / s - 0.5 * s / (s * s + w * w)
    assert_allclose(H, exact, rtol=1e-9)


def _siso():
    """G(s) = (2 - s) / ((s + 1)(s + 3)): one right-half-plane zero at s = 2."""
    A = np.array([[0.0, 1.0], [-3.0, -4.0]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[2.0, -1.0]])
    return A, B, C


def test_zero_and_direction_of_an_analytic_system():
    z, W = rosenbrock_zeros(*_siso(), directions=True)
    assert_allclose(z, [2.0], rtol=1e-10)
    assert_allclose(np.abs(W), [[1.0]])


def _best_bounded_causal_error_energy(A, B, C, w, dt, t1):
    """Brute force, independent of the interpolation argument: the least error energy over
    piecewise-constant inputs that are free on [0, t1] and then continue as the exact periodic
    inverse (so they stay bounded; a finite window alone would let an exponentially growing
    input track exactly).  The error after t1 is the decay of the state mismatch, counted
    with the observability Gramian.  Exact ZOH discretization, error sampled every dt."""
    n = A.shape[0]
    Ad = sla.expm(A * dt)
    Bd = np.linalg.solve(A, (Ad - np.eye(n)) @ B)
    N = int(round(t1 / dt))
    k = np.arange(1, N + 1)
    y_des = 0.5 * (1 - np.cos(w * k * dt))
    # periodic steady state of the discrete model for y_des = 1/2 - Re(e^{jwt})/2
    x_ss = np.zeros(n, complex)
    for amp, om in ((0.5, 0.0), (-0.5, w)):
        zk = np.exp(1j * om * dt)
        X = np.linalg.solve(zk * np.eye(n) - Ad, Bd[:, 0])  # state per unit input phasor
        U = amp / (C @ X)[0]
        x_ss = x_ss + U * X * np.exp(1j * om * N * dt)
    x_ss = x_ss.real
    # x_k = sum_j Ad^(k-1-j) Bd u_j
    P = np.empty((N, n))  # Ad^m Bd
    x = Bd[:, 0].copy()
    for m in range(N):
        P[m] = x
        x = Ad @ x
    h = P @ C[0]
    T = sla.toeplitz(h, np.zeros(N))  # y_k = sum_{j<k} h[k-1-j] u_j
    Phi = P[::-1].T  # x_N = Phi u
    Wd = sla.solve_discrete_lyapunov(Ad.T, C.T @ C)
    L = np.linalg.cholesky(Wd - C.T @ C + 1e-300 * np.eye(n)).T
    Mx = np.vstack([T, L @ Phi])
    rhs = np.concatenate([y_des, L @ x_ss])
    u, *_ = np.linalg.lstsq(Mx, rhs, rcond=None)
    r = rhs - Mx @ u
    return float(r @ r * dt)


def test_floor_equals_the_best_bounded_causal_inverse_found_by_least_squares():
    """For y_des = (1 - cos wt)/2 on G = (2 - s)/((s+1)(s+3)) the floor is 2 z0 |H(z0)|^2;
    a brute-force least-squares inverse approaches it from above as the step shrinks."""
    A, B, C = _siso()
    w = 2 * np.pi * 0.5
    z0 = 2.0
    H = laplace_of_periodic(lambda t: 0.5 * (1 - np.cos(w * t)), 2 * np.pi / w, np.array([z0]))[0]
    floor = 2 * z0 * abs(H) ** 2
    got = [_best_bounded_causal_error_energy(A, B, C, w, dt, 6.0) for dt in (0.01, 0.005)]
    assert floor < got[1] < got[0] < floor * 1.03, (got, floor)
    # the excess is first order in the step: Richardson's extrapolation lands on the floor
    assert 2 * got[1] - got[0] == pytest.approx(floor, rel=1e-3)


def test_feeder_zero_is_the_unstable_internal_pole_and_its_direction_is_a_left_null_vector(
    paper_solve,
):
    r = paper_solve
    fl = r.floor
    rhp = r.redefinition.exact_poles[r.redefinition.exact_poles.real > 0]
    assert_allclose(np.sort(fl.zeros.real), np.sort(rhp.real), rtol=1e-6)
    A, B = r.system.state_space()
    S = r.system.selection(r.design.outputs)
    C = np.hstack([S, np.zeros_like(S)])
    G = C @ np.linalg.solve(fl.zeros[0] * np.eye(A.shape[0]) - A, B)
    assert np.linalg.norm(fl.directions[:, 0].conj() @ G) <= 1e-8 * np.linalg.norm(G)


@pytest.mark.parametrize("which", ["original", "modified"])
def test_no_causal_run_beats_the_floor(paper_study, which):
    """The floor is a lower bound: the simulated run of either design stays above it."""
    r = getattr(paper_study, which)
    assert r.success
    assert r.floor.rms > 0
    assert r.metrics.summary["rms_e_eta"] >= r.floor.rms
    # and recomputed from the design alone it is the same figure
    assert design_floor(assemble(r.design), r.design).rms == pytest.approx(r.floor.rms, rel=1e-12)


def test_stiffer_horizontal_support_turns_the_zero_towards_the_desired_motion(paper_imposed):
    """With the static part imposed, the paper's modification (k_x up 4x) raises the floor: the
    zero's output direction aligns with the desired motion, so the imposed outputs of the
    modified design cannot be tracked from rest as well as the original's."""
    paper_design = paper_imposed
    p = [v.paper or 0.0 for v in paper_design.dsm.variables]
    mod = paper_design.with_modification(p)
    f0 = design_floor(assemble(paper_design), paper_design)
    f1 = design_floor(assemble(mod), mod)
    assert f1.alignment[0] > 5 * f0.alignment[0]
    assert f1.rms > 5 * f0.rms


def test_laplace_of_a_soft_started_reference_matches_direct_quadrature():
    """The window-plus-periodic-tail transform of h_cmd = w (h - 1/2) against a fine
    trapezoid over 1 s (e^{-sT} is below 1e-30 there for these s)."""
    from workbench.solver import Reference, ReferenceSettings
    from workbench.solver.yardsticks.limits import laplace_of_reference

    ref = Reference(ReferenceSettings(static="free", soft_start_periods=2.5))
    s = np.array([76.9, 150.0 + 30.0j])
    t = np.linspace(0.0, 1.0, 2_000_001)
    direct = np.array([np.trapezoid(ref.shape(t)[0] * np.exp(-sk * t), t) for sk in s])
    assert_allclose(laplace_of_reference(ref, s), direct, rtol=1e-6)
    # the samples are kept on the reference (the DSM's floor constraint asks at every step):
    # asked again, at other points, and on a fresh reference, the same numbers
    assert_allclose(laplace_of_reference(ref, s[::-1]), direct[::-1], rtol=1e-6)
    fresh = Reference(ReferenceSettings(static="free", soft_start_periods=2.5))
    assert np.array_equal(laplace_of_reference(fresh, s), laplace_of_reference(ref, s))
    other = Reference(ReferenceSettings(static="free", soft_start_periods=1.0))
    assert not np.allclose(laplace_of_reference(other, s), direct, rtol=1e-3)


@pytest.mark.parametrize("k", [4001, 17, 2])
def test_the_split_exponential_sum_is_the_direct_one(k):
    """``_exp_sum`` (exp(-s t) as coarse x fine factors) against the direct sum of every
    exponential, at points as the zeros lie (slow and fast, real and complex), to a few ulps
    of the sum of the terms' sizes."""
    from workbench.solver.yardsticks.limits import _exp_sum

    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1 / 35, k)
    wh = rng.standard_normal(k)
    s = np.array([1e-3, 76.9, 150.0 + 30.0j, 3e3 - 2e4j, 4.9e4 + 1e3j, 2.0 + 5e4j])
    terms = wh * np.exp(-np.multiply.outer(s, t))
    got = _exp_sum(t, wh, s)
    assert np.all(np.abs(got - terms.sum(axis=1)) <= 1e-13 * np.abs(terms).sum(axis=1))


@pytest.mark.parametrize("which", ["paper-imposed", "generated-4", "generated-6"])
def test_the_floors_gradient_is_its_finite_differences(which, paper_imposed):
    """``floor_gradient`` (the zeros' and directions' sensitivities) against central
    differences of ``design_floor`` itself, at an interior point of the DSM's bounds, at a
    step where the differences have converged (the floor is smooth there)."""
    from workbench.solver.dsm.problem import modification_basis
    from workbench.solver.model.family import random_feeder
    from workbench.solver.model.reference import Reference
    from workbench.solver.yardsticks.limits import floor_gradient

    if which == "paper-imposed":
        d = paper_imposed
    else:
        d = random_feeder(int(which[-1]), elements=(4, 6), actuators=(2, 3))
    ref = Reference(d.reference)
    basis = modification_basis(d, assemble(d))
    lo = np.array([v.lower for v in d.dsm.variables])
    hi = np.array([v.upper for v in d.dsm.variables])
    p = lo + (hi - lo) * np.random.default_rng(1).uniform(0.2, 0.8, len(lo))
    at = d.with_modification(p)
    fl, grad = floor_gradient(
        assemble(at),
        basis.dM,
        basis.dK,
        d.damping.alpha,
        d.damping.beta,
        d.outputs,
        ref.gains(d.outputs),
        ref,
        d.simulation.duration,
    )
    assert fl.zeros.size >= 1 and fl.rms == design_floor(assemble(at), at, ref).rms

    def floor(q):
        m = d.with_modification(q)
        return design_floor(assemble(m), m, ref).rms

    # directional derivatives in the bounds' scaled coordinates (p = lo + y span): along the
    # gradient itself and along two random directions, by Richardson's extrapolation of two
    # central differences (steps of 1e-3: the floor bends within 1e-2 on some feeders, and
    # carries about 1e-10 of relative noise, its zeros' and quadrature's)
    span = hi - lo
    gy = grad * span

    def along(u, t=2e-3):
        def central(h):
            return (floor(p + h * u * span) - floor(p - h * u * span)) / (2 * h)

        return (4 * central(t / 2) - central(t)) / 3

    rng = np.random.default_rng(7)
    directions = [gy / np.linalg.norm(gy), *(rng.standard_normal((2, len(p))))]
    for u in directions:
        u = u / np.linalg.norm(u)
        assert along(u) == pytest.approx(gy @ u, abs=1e-4 * np.linalg.norm(gy))


def test_the_floor_from_given_zeros_and_gains_and_the_soft_start_samples_are_the_direct(
    paper_design,
):
    from dataclasses import replace

    from workbench.solver import Reference
    from workbench.solver.inverse.internal import transmission_zeros
    from workbench.solver.yardsticks.limits import _reference_samples, _simpson_samples

    d = replace(paper_design, reference=replace(paper_design.reference, soft_start_periods=3.0))
    s = assemble(d)
    ref = Reference(d.reference)
    # the one evaluation of the shape equals the window and the periodic rest apart
    window, rest = _reference_samples(ref, 4000)
    t0 = ref.soft_start
    n = len(window[0])
    want_w = _simpson_samples(lambda t: Reference(d.reference).shape(t)[0], t0, n)
    want_r = _simpson_samples(
        lambda tt: Reference(d.reference).periodic_shape(tt + t0)[0], ref.period, 4001
    )
    for got, want in ((window, want_w), (rest, want_r)):
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    zeros = transmission_zeros(s, s.selection(d.outputs), directions=True)
    given = design_floor(s, d, ref, gains=ref.gains(d.outputs), zeros=zeros)
    direct = design_floor(s, d)
    assert given.rms == direct.rms and given.energy == direct.energy and direct.rms > 0
