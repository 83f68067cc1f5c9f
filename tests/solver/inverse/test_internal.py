"""Internal dynamics (Eq. 7): poles against the Rosenbrock pencil zeros, computed independently."""

import numpy as np
from conftest import min_phase_design
from numpy.testing import assert_allclose

from workbench.solver import assemble
from workbench.solver.inverse.internal import internal_dynamics, transmission_zeros
from workbench.solver.inverse.partition import output_map, partition


def match(a, b):
    """Greedy nearest matching of two pole sets; returns the largest relative distance."""
    a, b = list(a), list(b)
    assert len(a) == len(b), (len(a), len(b))
    worst = 0.0
    for p in a:
        j = int(np.argmin([abs(p - q) for q in b]))
        worst = max(worst, abs(p - b[j]) / max(abs(p), 1.0))
        b.pop(j)
    return worst


def setup(design):
    s = assemble(design)
    part = partition(s)
    S = s.selection(design.outputs)
    return s, part, output_map(part, S), S


def test_qr_partition_is_orthonormal_and_triangular(paper_design):
    s, part, _, _ = setup(paper_design)
    assert_allclose(part.Q.T @ part.Q, np.eye(14), atol=1e-12)
    assert_allclose(part.Q[:, :3] @ part.B_A, s.B, atol=1e-12)
    assert_allclose(np.tril(part.B_A, -1), 0, atol=1e-15)
    Maa, Mau, Muu = part.M
    assert_allclose(np.block([[Maa, Mau], [Mau.T, Muu]]), part.Q.T @ s.M @ part.Q, atol=1e-10)


def test_paper_internal_dynamics_is_singular_with_one_real_unstable_pole(paper_design):
    s, part, om, S = setup(paper_design)
    idyn = internal_dynamics(part, om)
    assert not idyn.regular and idyn.n_infinite > 0
    unstable = idyn.poles[idyn.poles.real > 0]
    assert len(unstable) == 1 and abs(unstable[0].imag) < 1e-9 * abs(unstable[0])
    zeros = transmission_zeros(s, S)
    assert match(idyn.poles, zeros) < 1e-6
    assert len(idyn.poles) + idyn.n_infinite == 2 * (14 - 3)


def test_poles_equal_pencil_zeros_on_another_feeder(long_design):
    s, part, om, S = setup(long_design)
    idyn = internal_dynamics(part, om)
    assert match(idyn.poles, transmission_zeros(s, S)) < 1e-6


def test_minimum_phase_outputs_give_a_regular_stable_internal_dynamics(paper_design):
    d = min_phase_design(paper_design)
    s, part, om, S = setup(d)
    idyn = internal_dynamics(part, om)
    assert idyn.regular and idyn.n_infinite == 0
    assert idyn.max_real < 0
    assert match(idyn.poles, transmission_zeros(s, S)) < 1e-6


def test_the_outputs_dynamics_are_eq_7_and_the_zeros_with_their_directions(paper_design):
    from workbench.solver.inverse.internal import output_dynamics

    s = assemble(paper_design)
    part = partition(s)
    omap = output_map(part, s.selection(paper_design.outputs))
    exact, z, W = output_dynamics(s, part, omap)
    assert match(exact.poles, z) < 1e-6  # Eq. 7's poles are the zeros
    assert np.allclose(np.linalg.norm(W, axis=0), 1.0, rtol=0, atol=1e-12)
    # each direction w_k annihilates G(z_k) = S P(z_k)^-1 B where G loses rank there (the
    # -1/beta of the infinite zeros is no rank drop of G)
    dropped = 0
    for zk, wk in zip(z, W.T, strict=True):
        G = omap.S @ np.linalg.solve(zk**2 * s.M + zk * s.C + s.K, s.B)
        if np.linalg.svd(G, compute_uv=False)[-1] < 1e-5 * np.linalg.norm(G):
            dropped += 1
            assert np.linalg.norm(wk.conj() @ G) <= 1e-4 * np.linalg.norm(G), zk
    assert dropped == len(z) - exact.n_infinite
