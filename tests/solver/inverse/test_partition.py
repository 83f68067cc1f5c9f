"""The QR partition of B (Eqs. 2-3) and the output map (Eq. 5) against their definitions."""

import numpy as np
import pytest

from workbench.solver.inverse.partition import SingularOutputError, output_map, partition
from workbench.solver.model.assembly import assemble


@pytest.fixture(scope="module")
def system(paper_design):
    return assemble(paper_design)


def test_q_is_orthonormal_and_takes_b_to_an_upper_triangular_block(system):
    part = partition(system)
    n, na = system.B.shape
    np.testing.assert_allclose(part.Q.T @ part.Q, np.eye(n), atol=1e-13)
    QtB = part.Q.T @ system.B
    np.testing.assert_allclose(QtB[:na], part.B_A, atol=1e-12 * np.abs(system.B).max())
    np.testing.assert_allclose(QtB[na:], 0.0, atol=1e-12 * np.abs(system.B).max())
    assert np.allclose(np.tril(part.B_A, -1), 0.0) and (part.n_a, part.n_u) == (na, n - na)
    for X, (xaa, xau, xuu) in ((system.M, part.M), (system.K, part.K), (system.C, part.C)):
        Y = part.Q.T @ X @ part.Q
        scale = np.abs(X).max()
        np.testing.assert_allclose(Y[:na, :na], xaa, atol=1e-12 * scale)
        np.testing.assert_allclose(Y[:na, na:], xau, atol=1e-12 * scale)
        np.testing.assert_allclose(Y[na:, na:], xuu, atol=1e-12 * scale)


def test_the_output_map_is_s_q_split_and_a_singular_gamma_a_is_refused(system, paper_design):
    part = partition(system)
    S = system.selection(paper_design.outputs)
    om = output_map(part, S)
    np.testing.assert_allclose(np.hstack([om.Gamma_A, om.Gamma_U]), S @ part.Q, atol=1e-15)
    twice = np.vstack([S[0], S[0], S[1]])[: part.n_a]
    with pytest.raises(SingularOutputError, match="outputs: Gamma_A is singular"):
        output_map(part, twice)
    with pytest.raises(ValueError, match="must be 3 x"):
        output_map(part, S[:2])


def test_the_partition_with_its_output_map_in_one(system, paper_design):
    from workbench.solver.inverse.partition import partition_outputs

    S = system.selection(paper_design.outputs)
    part, omap = partition_outputs(system, S)
    want = output_map(partition(system), S)
    assert np.array_equal(part.Q, partition(system).Q) and (part.n_a, part.n_u) == (3, 11)
    assert np.array_equal(omap.Gamma_A, want.Gamma_A)
    with pytest.raises(SingularOutputError, match="^wanted: Gamma_A is singular"):
        partition_outputs(system, S[[0, 0, 1]], what="wanted")
