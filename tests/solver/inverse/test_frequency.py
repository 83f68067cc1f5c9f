"""The steady state per harmonic: P(s)^-1 B and the exact inverse against direct solves."""

import numpy as np

from workbench.solver.inverse.frequency import (
    ChainResponse,
    exact_inverse,
    harmonic_s,
    receptance_B,
)
from workbench.solver.model.assembly import assemble


def test_the_receptance_and_the_exact_inverse_solve_eq_1_per_harmonic(paper_design):
    sys_ = assemble(paper_design)
    s = harmonic_s(2 * np.pi * 35.0, [1, 2, 5])
    np.testing.assert_allclose(s, 1j * 2 * np.pi * 35.0 * np.array([1, 2, 5]), rtol=1e-15)
    R = receptance_B(sys_, s)
    for k, sk in enumerate(s):
        P = sk**2 * sys_.M + sk * sys_.C + sys_.K
        np.testing.assert_allclose(P @ R[k], sys_.B, atol=1e-9 * np.abs(sys_.B).max())
    S = sys_.selection(paper_design.outputs)
    E = np.array([[1e-3, 2e-3j, -1e-3], [1e-4, 0.0, 1e-4j], [1e-5, 1e-5, 1e-5]])
    f, z = exact_inverse(sys_, S, s, E)
    np.testing.assert_allclose(z @ S.T, E, atol=1e-12 * np.abs(E).max())
    for k, sk in enumerate(s):
        P = sk**2 * sys_.M + sk * sys_.C + sys_.K
        np.testing.assert_allclose(P @ z[k], sys_.B @ f[k], atol=1e-8 * np.abs(sys_.B @ f[k]).max())


def test_the_steady_error_rms_is_parsevals():
    s = np.array([0.0, 1j, 2j])
    E = np.array([[1.0], [2.0], [0.0]])
    eta = np.array([[0.5], [2.0 - 1.0j], [0.3]])
    chain = ChainResponse(s=s, E=E, q_U=E, q_A=E, f=E, z=E, eta=eta)
    # e(t) = 0.5 + Re(1j e^{jt}) - Re(0.3 e^{2jt}): mean square 0.25 + 1/2 + 0.09/2
    np.testing.assert_allclose(chain.rms, [np.sqrt(0.25 + 0.5 + 0.045)], rtol=1e-15)
    assert np.array_equal(chain.error, E - eta)


def test_the_steady_chain_at_harmonic_orders_is_the_chain_at_their_s(paper_solve):
    from workbench.solver.inverse.frequency import harmonic_chain, steady_chain

    r = paper_solve
    orders = np.arange(6)
    E = r.reference.phasors(r.design.outputs, orders)
    s = harmonic_s(r.reference.omega, orders)
    args = (r.system, r.partition, r.output_map, r.redefinition)
    got = harmonic_chain(*args, r.reference.omega, orders, E)
    want = steady_chain(*args, s, E)
    assert np.array_equal(got.s, s) and np.array_equal(got.z, want.z)
    assert np.array_equal(got.rms, want.rms) and got.rms.max() < 1e-3 * np.abs(E).max()


def test_the_exact_motions_at_shifted_harmonics_are_each_exact_inverse(paper_solve):
    from workbench.solver.inverse.frequency import exact_motions

    r = paper_solve
    orders = np.arange(4)
    E = r.reference.phasors(r.design.outputs, orders)
    S = r.output_map.S
    s, zs = exact_motions(r.system, S, r.reference.omega, orders, E, [-1j, 0.0, 2j])
    assert np.array_equal(s, harmonic_s(r.reference.omega, orders))
    M, C, K, B = r.system.M, r.system.C, r.system.K, r.system.B
    for d, z in zip([-1j, 0.0, 2j], zs, strict=True):
        # at s + d: the imposed outputs are E, and Eq. 1 holds with forces in range B
        np.testing.assert_allclose(z @ S.T, E, rtol=0, atol=1e-12 * np.abs(E).max())
        for k, sk in enumerate(s + d):
            r_k = (sk**2 * M + sk * C + K) @ z[k]
            f_k = np.linalg.lstsq(B, r_k, rcond=None)[0]
            assert np.linalg.norm(r_k - B @ f_k) <= 1e-9 * np.linalg.norm(r_k)
    assert not np.allclose(zs[0], zs[1]) and not np.allclose(zs[1], zs[2])  # shifted
