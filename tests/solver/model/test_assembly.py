"""Assembly of Eq. 1 against analytic beam results and the structure SPEC §1 fixes."""

import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.linalg import eigh

from workbench.solver import Beam, DSMSettings, assemble, natural_frequencies
from workbench.solver.model.assembly import tray_matrices

EI, RHOA, L = 1.93e5, 22.87, 3.6


def beam_frequencies(n_el, constrained=()):
    M, K = tray_matrices(Beam(elements=n_el, length=L, EI=EI, rhoA=RHOA))
    keep = [i for i in range(M.shape[0]) if i not in constrained]
    w2 = eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)
    return np.sqrt(np.clip(w2, 0, None))


def analytic(beta_l):
    return np.asarray(beta_l) ** 2 * math.sqrt(EI / (RHOA * L**4))


FREE_FREE = [4.730040745, 7.853204624, 10.99560784]


def test_free_free_beam_frequencies_match_analytic_and_converge():
    exact = analytic(FREE_FREE)
    errs = []
    for n in (4, 8, 16):
        w = beam_frequencies(n)
        assert_allclose(w[:2], 0.0, atol=1e-3)  # two rigid-body modes
        errs.append(np.abs(w[2:5] / exact - 1))
    assert errs[0][0] < 2e-3 and errs[-1].max() < 2e-4
    # Hermite elements with a consistent mass converge as h^4: once resolved, halving h cuts
    # the error about 16x (measured 13-15x)
    assert np.all(errs[1] < errs[0]) and np.all(errs[2] < errs[1] / 10)


def test_simply_supported_beam_frequencies_match_analytic_and_converge():
    exact = analytic([math.pi * k for k in (1, 2, 3)])
    errs = []
    for n in (4, 8, 16):
        w = beam_frequencies(n, constrained=(0, 2 * n))  # y at both ends
        errs.append(np.abs(w[:3] / exact - 1))
    assert errs[0][0] < 5e-4 and errs[-1].max() < 1e-4
    assert np.all(errs[1] < errs[0] / 10) and np.all(errs[2] < errs[1] / 10)


def test_static_deflection_of_the_paper_tray_on_springs(paper_design):
    """Point load at mid-span: PL^3/(48EI) bending plus the rigid sink P/(2k) on the springs."""
    sys_ = assemble(paper_design)
    P = 1.0e4
    F = np.zeros(sys_.n)
    F[sys_.index("y3")] = P
    z = np.linalg.solve(sys_.K, F)
    k = 1.8e5
    assert_allclose(z[sys_.index("y3")], P * L**3 / (48 * EI) + P / (2 * k), rtol=1e-12)
    assert_allclose(z[sys_.index("y1")], P / (2 * k), rtol=1e-12)
    assert_allclose(z[sys_.index("phi1")], P * L**2 / (16 * EI), rtol=1e-12)
    assert_allclose(z[[sys_.index(f"s{i}") for i in (1, 2, 3)]], 0.0, atol=1e-15)


def test_mass_and_stiffness_are_symmetric_and_definite(paper_design, long_design):
    for d in (paper_design, long_design):
        s = assemble(d)
        assert_allclose(s.M, s.M.T, atol=0)
        assert_allclose(s.K, s.K.T, atol=0)
        assert np.linalg.eigvalsh(s.M).min() > 0
        assert np.linalg.eigvalsh(s.K).min() > -1e-9 * np.abs(s.K).max()
        assert_allclose(s.C, d.damping.alpha * s.M + d.damping.beta * s.K)


def test_force_matrix_has_the_pattern_of_eq_24(paper_design):
    s = assemble(paper_design)
    th = 2 * math.pi - math.radians(20.0)
    B = np.zeros((14, 3))
    for i, node in enumerate((2, 3, 4)):
        B[2 * (node - 1), i] = math.sin(th)
        B[10, i] = math.cos(th)
        B[11 + i, i] = 1.0
    assert_allclose(s.B, B, atol=1e-15)
    tray = replace(
        paper_design, actuators=tuple(replace(a, force_on="tray") for a in paper_design.actuators)
    )
    assert_allclose(assemble(tray).B, np.vstack([np.zeros((11, 3)), np.eye(3)]))


def rigid_motions(s):
    """Vertical translation, horizontal translation and rigid rotation of tray and actuators."""
    x = np.linspace(0, L, 5)
    vert = np.zeros(s.n)
    vert[[s.index(f"y{i}") for i in range(1, 6)]] = 1.0
    horiz = np.zeros(s.n)
    horiz[s.index("xt")] = 1.0
    rot = np.zeros(s.n)
    rot[[s.index(f"y{i}") for i in range(1, 6)]] = x
    rot[[s.index(f"phi{i}") for i in range(1, 6)]] = 1.0
    return vert, horiz, rot


def test_rigid_motion_of_tray_and_actuators_stores_no_elastic_energy(paper_design):
    free = replace(
        paper_design,
        supports=tuple(replace(sp, stiffness=0.0) for sp in paper_design.supports),
        dsm=DSMSettings(),
    )
    s = assemble(free)
    for z in rigid_motions(s):
        assert abs(z @ s.K @ z) < 1e-9 * np.abs(s.K).max()
    # ... while a stroke of actuator 1 alone stores exactly k_a1 s^2 / 2 in its leaf spring
    z = np.zeros(s.n)
    z[s.index("s1")] = 1e-3
    assert_allclose(0.5 * z @ s.K @ z, 0.5 * 4.6e5 * 1e-6, rtol=1e-12)


def test_kinetic_energy_couplings_of_the_actuators(paper_design):
    s = assemble(paper_design)
    m_tray = RHOA * L
    vert, horiz, _ = rigid_motions(s)
    # rigid vertical velocity: tray (consistent mass integrates to rho A L) plus three actuators
    assert_allclose(vert @ s.M @ vert, m_tray + 3 * 23.0, rtol=1e-12)
    assert_allclose(horiz @ s.M @ horiz, m_tray + 3 * 23.0, rtol=1e-12)
    # an actuator that stays still in space while the tray moves: x_t' = 1 and
    # s_1' = -cos(th) / ... cancel the actuator's absolute velocity along x, y_2' along y
    th = 2 * math.pi - math.radians(20.0)
    v = np.zeros(s.n)
    v[s.index("xt")] = math.cos(th)
    v[s.index("y2")] = math.sin(th)
    v[s.index("s1")] = -1.0
    absolute = np.array(
        [
            v[s.index("xt")] + v[s.index("s1")] * math.cos(th),
            v[s.index("y2")] + v[s.index("s1")] * math.sin(th),
        ]
    )
    assert_allclose(absolute, 0.0, atol=1e-15)
    ke = 0.5 * v @ s.M @ v
    Mt, _ = tray_matrices(paper_design.beam)
    vt = v[: s.index("xt")]
    # the still actuator adds nothing; the tray translates along x with its whole mass and
    # carries actuators 2 and 3 along x only
    expected = (
        0.5 * vt @ Mt @ vt + 0.5 * m_tray * math.cos(th) ** 2 + 2 * 0.5 * 23.0 * math.cos(th) ** 2
    )
    assert_allclose(ke, expected, rtol=1e-12)


def test_natural_frequencies_of_the_paper_feeder_are_positive_and_sorted(paper_design):
    f = natural_frequencies(assemble(paper_design))
    assert f.shape == (14,)
    assert np.all(np.diff(f) >= 0) and f[0] > 1.0


@pytest.mark.parametrize("n_el", [4, 8])
def test_nodal_masses_enter_y_and_xt(paper_design, n_el):
    d = replace(
        paper_design,
        beam=replace(paper_design.beam, elements=n_el),
        nodal_masses=(),
        interest=("xt",),
        actuators=paper_design.actuators,
        outputs=paper_design.outputs,
    )
    nodal = tuple(float(i) for i in range(1, n_el + 2))
    s0, s1 = assemble(d), assemble(replace(d, nodal_masses=nodal))
    dM = s1.M - s0.M
    for i, m in enumerate(nodal):
        assert dM[2 * i, 2 * i] == pytest.approx(m)
    assert dM[s0.index("xt"), s0.index("xt")] == pytest.approx(sum(nodal))
    assert np.count_nonzero(dM) == n_el + 2


def test_the_fields_derived_at_construction_are_the_direct_computations(paper_design):
    s = assemble(paper_design)
    n = len(s.labels)
    assert (s.n, s.n_inputs) == (n, len(paper_design.actuators))
    assert [s.positions[lab] for lab in s.labels] == list(range(n))
    assert s.index("xt") == s.labels.index("xt")
    with pytest.raises(ValueError, match="'q9' is not a coordinate"):
        s.index("q9")
    # x' = A x + Bs f with x = [z, z'] from M z'' + C z' + K z = B f, by the inverse of M
    Mi = np.linalg.inv(s.M)
    A, Bs = s.first_order
    np.testing.assert_allclose(A[:n, n:], np.eye(n))
    np.testing.assert_allclose(A[n:, :n], -Mi @ s.K, rtol=1e-9, atol=1e-9 * np.abs(Mi @ s.K).max())
    np.testing.assert_allclose(A[n:, n:], -Mi @ s.C, rtol=1e-9, atol=1e-9 * np.abs(Mi @ s.C).max())
    np.testing.assert_allclose(Bs[n:], Mi @ s.B, rtol=1e-9, atol=1e-12)
    assert not A.flags.writeable and s.state_space() is s.first_order
    d = paper_design.damping
    np.testing.assert_allclose(s.rayleigh, (d.alpha, d.beta), rtol=1e-9, atol=1e-15)
