"""Reference motion (SPEC §2): analytic derivatives, harmonics, alternatives."""

import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from workbench.solver import DesignError, Reference, ReferenceSettings

T = 1 / 35


def test_rise_drop_shape_goes_0_1_0_from_rest():
    ref = Reference(ReferenceSettings())
    h, dh, ddh = ref.shape(np.array([0.0, 0.4 * T, T, -1e-3, 2 * T + 0.4 * T]))
    assert_allclose(h, [0, 1, 0, 0, 1], atol=1e-12)
    assert_allclose(dh, 0, atol=1e-9)
    assert_allclose(ddh, 0, atol=1e-6)


def _assert_derivatives_match_differences(ref, t, eps=1e-7):
    """h' and h'' of ``ref.shape`` against central differences of h and h'."""
    h, dh, ddh = ref.shape(t)
    hp, dhp, _ = ref.shape(t + eps)
    hm, dhm, _ = ref.shape(t - eps)
    assert_allclose(dh, (hp - hm) / (2 * eps), atol=1e-6 * np.abs(dh).max())
    assert_allclose(ddh, (dhp - dhm) / (2 * eps), atol=1e-5 * np.abs(ddh).max())


@pytest.mark.parametrize("kind", ["rise-drop", "sine"])
def test_derivatives_match_finite_differences(kind):
    ref = Reference(ReferenceSettings(kind=kind))
    t = np.linspace(0.001, 3 * T, 977)
    # central differences are only second-order accurate away from the jerk jumps at the
    # phase switches (every 0.4 T and T): keep 1e-6 s from them
    tau = np.mod(t, T)
    t = t[(np.abs(tau - 0.4 * T) > 1e-6) & (tau > 1e-6) & (T - tau > 1e-6)]
    _assert_derivatives_match_differences(ref, t)


def test_velocity_and_acceleration_are_continuous_across_the_phase_switch():
    ref = Reference(ReferenceSettings())
    for ts in (0.4 * T, T):
        a = ref.shape(np.array([ts - 1e-9, ts + 1e-9]))
        assert abs(a[1][0] - a[1][1]) < 1e-4 and abs(a[2][0] - a[2][1]) < 1e-1


def test_desired_motion_follows_the_throw_direction():
    ref = Reference(ReferenceSettings())
    a = math.radians(20.0)
    assert ref.gains(["y1", "xt", "phi3"]) == pytest.approx(
        [5e-3 * math.sin(math.pi - a), 5e-3 * math.cos(math.pi - a), 0.0]
    )


def test_harmonics_reconstruct_the_signal():
    ref = Reference(ReferenceSettings())
    t = np.linspace(0, T, 1001)
    h, _, _ = ref.shape(t)
    # the jerk jumps make the coefficients decay as k^-4, so the error falls as K^-3
    for K, tol in ((10, 1e-3), (30, 3e-5), (60, 4e-6)):
        c = ref.shape_coefficients(K)
        k = np.arange(K + 1)
        rec = np.real(
            np.exp(1j * 2 * math.pi * 35 * np.multiply.outer(t, k)) @ (np.where(k == 0, 1, 2) * c)
        )
        assert np.abs(rec - h).max() < tol


def test_dominant_harmonics_of_the_paper_reference_are_35_70_105_hz():
    ref = Reference(ReferenceSettings())
    orders = ref.dominant_orders(count=3)
    assert list(orders) == [1, 2, 3]
    H = ref.harmonics(["y2", "xt"], orders)
    assert_allclose(H.hz, [35, 70, 105])
    # amplitudes scale with the gains, the phase flips with the sign of x
    assert_allclose(
        H.amplitude[1] / H.amplitude[0],
        abs(math.cos(math.radians(160)) / math.sin(math.radians(160))),
    )
    # by energy: the first harmonic alone carries most of the AC energy, 99.9 % needs more
    assert list(ref.dominant_orders(energy=0.5)) == [1]
    assert len(ref.dominant_orders(energy=0.99999)) > 3


def test_harmonic_amplitudes_match_a_direct_fourier_integral():
    ref = Reference(ReferenceSettings())
    t = np.linspace(0, T, 20001)[:-1]
    h, _, _ = ref.shape(t)
    for k in (1, 2, 3):
        ck = np.mean(h * np.exp(-1j * 2 * math.pi * 35 * k * t))
        assert_allclose(ref.shape_coefficients(3)[k], ck, rtol=1e-6)


def test_sampled_reference_is_differentiated_spectrally():
    n = 64
    t = np.arange(n) / n * T
    h = 0.5 * (1 - np.cos(2 * math.pi * 35 * t)) + 0.1 * np.sin(4 * math.pi * 35 * t)
    ref = Reference(ReferenceSettings(kind="samples", samples_t=tuple(t), samples_h=tuple(h)))
    tt = np.linspace(0, 2 * T, 333)
    w = 2 * math.pi * 35
    hh, dh, ddh = ref.shape(tt)
    assert_allclose(hh, 0.5 * (1 - np.cos(w * tt)) + 0.1 * np.sin(2 * w * tt), atol=1e-12)
    assert_allclose(dh, 0.5 * w * np.sin(w * tt) + 0.2 * w * np.cos(2 * w * tt), atol=1e-9 * w)
    assert_allclose(
        ddh, 0.5 * w * w * np.cos(w * tt) - 0.4 * w * w * np.sin(2 * w * tt), atol=1e-9 * w * w
    )
    assert ref.available_harmonics() == 31


def test_more_harmonics_than_the_reference_has_is_refused():
    ref = Reference(ReferenceSettings(kind="sine", harmonics_count=1))
    with pytest.raises(DesignError, match="harmonics.count"):
        ref.dominant_orders(count=3)


def test_reference_settings_validate():
    with pytest.raises(DesignError, match="rise_fraction"):
        ReferenceSettings(rise_fraction=1.2)
    with pytest.raises(DesignError, match="reference.kind"):
        ReferenceSettings(kind="square")
    with pytest.raises(DesignError, match="exactly one"):
        replace(ReferenceSettings(), harmonics_energy=0.9)


# ------------------------------------------------------------- soft start and static part
SOFT = ReferenceSettings(static="free", soft_start_periods=3.0)


def test_soft_start_derivatives_match_finite_differences():
    """h_cmd = w (h - 1/2) and its analytic derivatives (product rule) against central
    differences, through the envelope and after it."""
    ref = Reference(SOFT)
    t = np.linspace(0.0005, 6 * T, 1733)
    tau = np.mod(t, T)
    keep = (
        (np.abs(tau - 0.4 * T) > 1e-6)
        & (tau > 1e-6)
        & (T - tau > 1e-6)
        & (np.abs(t - 3 * T) > 1e-6)
    )
    t = t[keep]
    _assert_derivatives_match_differences(ref, t)


def test_soft_start_starts_from_rest_and_settles_on_the_zero_mean_motion():
    ref = Reference(SOFT)
    imposed = Reference(ReferenceSettings())
    # from rest: value, velocity and acceleration continuous at t = 0 (all zero)
    a = ref.shape(np.array([-1e-9, 0.0, 1e-9]))
    assert_allclose(np.concatenate(a[:2]), 0.0, atol=1e-9)
    assert_allclose(a[2], 0.0, atol=1e-8 * np.abs(ref.shape(np.linspace(0, 5 * T, 2001))[2]).max())
    # w, w', w'' continuous where the envelope ends
    e = ref.envelope(np.array([3 * T - 1e-9, 3 * T + 1e-9]))
    assert abs(e[0][0] - 1) < 1e-12 and abs(e[1][0]) < 1e-3 and abs(e[2][0]) < 1e-1
    # after it: exactly the rise-drop motion minus its mean (1/2, by the quintic's symmetry)
    t = np.linspace(3 * T, 5 * T, 801)
    assert_allclose(ref.shape(t)[0], imposed.shape(t)[0] - 0.5, atol=1e-12)
    assert_allclose(ref.shape(t)[1], imposed.shape(t)[1], atol=1e-9)
    # the mean of one steady period by quadrature is 0, and the order-0 coefficient too
    tt = np.linspace(3 * T, 4 * T, 20001)
    assert abs(np.trapezoid(ref.shape(tt)[0], tt) / T) < 1e-9
    assert ref.shape_coefficients(5)[0] == 0.0
    assert_allclose(imposed.shape_coefficients(5)[0].real, 0.5, atol=1e-12)
    # the harmonics of orders >= 1 do not depend on the static choice
    assert_allclose(ref.shape_coefficients(40)[1:], imposed.shape_coefficients(40)[1:], atol=1e-15)


def test_imposed_static_without_soft_start_is_the_motion_of_spec_2():
    """The default settings command h(t) itself: checked against the quintic written out."""
    ref = Reference(ReferenceSettings())
    t = np.linspace(-0.01, 4 * T, 3001)
    tau = np.mod(t, T) / T
    u = np.where(tau < 0.4, tau / 0.4, (tau - 0.4) / 0.6)
    q = 10 * u**3 - 15 * u**4 + 6 * u**5
    h = np.where(t < 0, 0.0, np.where(tau < 0.4, q, 1 - q))
    assert_allclose(ref.shape(t)[0], h, atol=1e-12)


def test_static_and_soft_start_settings_are_checked():
    with pytest.raises(DesignError, match="reference.static"):
        ReferenceSettings(static="none")
    with pytest.raises(DesignError, match="reference.soft_start_periods"):
        ReferenceSettings(soft_start_periods=-1.0)


def test_the_sampled_reference_is_what_the_reference_gives_call_by_call(paper_design):
    from workbench.solver.yardsticks.periodic import harmonics_for_tolerance

    d = replace(paper_design, reference=replace(paper_design.reference, soft_start_periods=2.0))
    ref = Reference(d.reference)
    t = np.arange(401) * 2e-4
    labels = ("y2", "xt", "phi3", "y1")
    smp = ref.sample(labels, t, 12, 1e-3)
    k_tol = harmonics_for_tolerance(ref, 1e-3)
    K = max(12, min(k_tol, 400))
    assert smp.tolerance_harmonics == k_tol and smp.phasors.shape == (K + 1, len(labels))
    # every slice bit for bit what the direct call gives
    z, _, _ = Reference(d.reference).desired(labels, t)
    assert np.array_equal(smp.z, z)
    fresh = Reference(d.reference)
    assert np.array_equal(smp.coefficients[:13], fresh.shape_coefficients(12))
    for orders in (np.arange(13), np.arange(K + 1)):
        assert np.array_equal(smp.phasors[orders][:, :2], fresh.phasors(["y2", "xt"], orders))
    assert np.array_equal(smp.gains, fresh.gains(labels))
    assert smp.rows["phi3"] == 2 and smp.labels == labels
    assert all(np.array_equal(a, b) for a, b in zip(smp.h, fresh.shape(t), strict=True))
    assert smp.shape_samples is None
    # further times read with the grid: the shape there, nothing else changed
    tq = np.linspace(0.0, 3 * ref.period, 97)
    more = ref.sample(labels, t, 12, 1e-3, shape_times=tq)
    assert np.array_equal(more.shape_samples, fresh.shape(tq)[0])
    assert np.array_equal(more.z, smp.z) and np.array_equal(more.phasors, smp.phasors)
