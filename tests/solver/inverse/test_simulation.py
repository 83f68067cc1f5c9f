"""The run of Eq. 1: RK4 against exact on the paper's feeder, the lifted and stacked plants."""

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from workbench.solver import assemble
from workbench.solver.inverse.discretization import (
    exact_discretization,
    rk4_discretization,
    run_recurrence,
)
from workbench.solver.inverse.simulation import (
    LiftedResponse,
    lifted_plant,
    simulate,
    simulate_positions,
)


def test_rk4_and_exact_agree_on_the_paper_feeder(paper_design):
    s = assemble(paper_design)
    t = np.arange(30001) * 1e-5
    f = np.stack(
        [1e5 * np.sin(2 * np.pi * 35 * t + p) * (1 - np.exp(-t / 0.01)) for p in (0, 1, 2)], axis=1
    )
    a = simulate(s, f, 1e-5, "rk4", "foh").z
    b = simulate(s, f, 1e-5, "exact", "foh").z
    assert np.abs(a - b).max(axis=0).max() <= 1e-6 * np.abs(b).max(axis=0).min()


def test_composed_output_maps_equal_the_step_by_step_chain(paper_design, paper_solve):
    """The inversion's one composed map [x, w] -> [f, q_A, z] against Eqs. 9, 6, 10 applied
    in turn."""
    from workbench.solver.inverse.discretization import run_recurrence
    from workbench.solver.inverse.inversion import causal_inversion
    from workbench.solver.model.reference import Reference

    r = paper_solve
    ref = Reference(paper_design.reference)
    t = np.arange(3001) * 1e-5
    eta_fn = lambda tt: ref.desired(paper_design.outputs, tt)  # noqa: E731
    inv = causal_inversion(
        r.partition, r.output_map, r.redefinition.internal, eta_fn, t, integrator="exact"
    )
    A, Bw = r.redefinition.internal.state_matrices()
    e, de, dde = eta_fn(t)
    w = np.vstack([e, de, dde]).T
    d = exact_discretization(A, Bw, 1e-5, "foh")
    x = run_recurrence(d.Phi, w[:-1] @ d.G0.T + w[1:] @ d.G1.T, method="loop")
    nu = A.shape[0] // 2
    qU, dqU = x[:, :nu], x[:, nu:]
    ddqU = x @ A[nu:].T + w @ Bw[nu:].T
    GAi = np.linalg.inv(r.output_map.Gamma_A)
    GU = r.output_map.Gamma_U
    qA, dqA, ddqA = ((y.T - q @ GU.T) @ GAi.T for y, q in ((e, qU), (de, dqU), (dde, ddqU)))
    (Maa, Mau, _), (Caa, Cau, _), (Kaa, Kau, _) = r.partition.M, r.partition.C, r.partition.K
    f = np.linalg.solve(
        r.partition.B_A,
        (ddqA @ Maa.T + ddqU @ Mau.T + dqA @ Caa.T + dqU @ Cau.T + qA @ Kaa.T + qU @ Kau.T).T,
    ).T
    z = np.hstack([qA, qU]) @ r.partition.Q.T
    # Eq. 10 sums stiffness and mass terms that cancel to a few parts in 1e7 of each: the
    # former step-by-step code and the plain loop differed by 6e-8 of the peak force already
    for got, want in ((inv.f, f), (inv.q_A, qA), (inv.z_planned, z), (inv.q_U, qU)):
        assert_allclose(got, want, rtol=0, atol=2e-7 * np.abs(want).max())


def _forces(t, scale=1e5):
    """Three soft-started forces with the reference's harmonics and a little noise."""
    rng = np.random.default_rng(8)
    w = 2 * np.pi * 35
    ramp = 1 - np.exp(-t / 0.01)
    cols = [
        scale * ramp * (np.sin(w * t + p) + 0.3 * np.sin(2 * w * t) + 0.1 * np.sin(3 * w * t + p))
        for p in (0.0, 1.0, 2.0)
    ]
    return np.stack(cols, axis=1) + 1e-3 * scale * rng.normal(size=(len(t), 3))


@pytest.mark.parametrize("integrator", ["rk4", "exact"])
@pytest.mark.parametrize("hold", ["foh", "zoh"])
@pytest.mark.parametrize("method", ["lifted", "modal"])
def test_the_lifted_and_modal_simulations_equal_the_step_by_step_loop_on_the_paper_feeder(
    paper_design, integrator, hold, method
):
    """Eq. 1 lifted over blocks, and in the plant's own modes, against the plain recurrence of
    the full state, step by step (not a multiple of the block length, so the padded last block
    is exercised, and over more than one of the modal run's chunks)."""
    s = assemble(paper_design)
    t = np.arange(5004) * 1e-5
    f = _forces(t)
    got = simulate(s, f, 1e-5, integrator, hold, method=method)
    ref = simulate(s, f, 1e-5, integrator, hold, method="loop")
    assert got.integrator == ref.integrator
    for a, b in ((got.z, ref.z), (got.zdot, ref.zdot)):
        assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max())
        # column by column too: every coordinate to round-off of its own size
        assert np.all(np.abs(a - b).max(axis=0) <= 1e-9 * np.abs(b).max(axis=0))


def test_a_plant_without_classical_damping_is_simulated_block_lifted(paper_design):
    """Damping that couples the modes (V^T C V not diagonal) has no modal form: ``"modal"``
    runs the block-lifted recurrence instead, still the loop's states."""
    s0 = assemble(paper_design)
    from workbench.solver.inverse.simulation import ModalPlant

    C = s0.C.copy()
    C[0, 0] += 0.05 * abs(C[0, 0])  # a dashpot on one coordinate alone
    s = replace(s0, C=C)
    assert ModalPlant.of(s.M, s.C, s.K, s.B, 1e-5) is None
    assert ModalPlant.of(s0.M, s0.C, s0.K, s0.B, 1e-5) is not None
    f = _forces(np.arange(3001) * 1e-5)
    got = simulate(s, f, 1e-5, "exact", method="modal")
    assert np.array_equal(got.z, simulate(s, f, 1e-5, "exact", method="lifted").z)
    ref = simulate(s, f, 1e-5, "exact", method="loop")
    assert_allclose(got.z, ref.z, rtol=0, atol=1e-12 * np.abs(ref.z).max())
    # the dashpot changes the motion by more than round-off
    assert (
        np.abs(got.z - simulate(s0, f, 1e-5, "exact", method="modal").z).max()
        > 1e-6 * np.abs(ref.z).max()
    )


@pytest.mark.parametrize("make", ["rk4", "exact"])
def test_the_lifted_recurrence_equals_the_loop_on_a_random_stable_system(make):
    """A random stable system, a start off rest, a subset of the states, several block
    lengths and two inputs through the same lifted factors (computed once)."""
    rng = np.random.default_rng(21)
    n, m = 9, 2
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    A = Q @ np.diag(-rng.uniform(5.0, 400.0, n)) @ Q.T + 30 * rng.normal(size=(n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 5.0) * np.eye(n)  # stable
    B = rng.normal(size=(n, m))
    h = 1e-3
    d = rk4_discretization(A, B, h) if make == "rk4" else exact_discretization(A, B, h, "foh")
    G0, G1 = (d.G0 + 0.5 * d.Gm, d.G1 + 0.5 * d.Gm) if make == "rk4" else (d.G0, d.G1)
    x0 = rng.normal(size=n)
    cols = [0, 3, 4, 8]
    for block in (1, 5, 8, 13):
        lifted = LiftedResponse.of(d.Phi, G0, G1, block, cols)
        for K in (1, 7, 1000):
            u = rng.normal(size=(K + 1, m))
            ref = run_recurrence(d.Phi, u[:-1] @ G0.T + u[1:] @ G1.T, x0, method="loop")[:, cols]
            got = lifted.states(u, x0)[0]
            assert got.shape == ref.shape
            assert_allclose(got, ref, rtol=0, atol=1e-9 * np.abs(ref).max())


def test_positions_are_the_simulations_columns_to_the_bit(paper_design):
    s = assemble(paper_design)
    t = np.arange(3001) * 1e-5
    f = _forces(t)
    labels = ["y1", "phi3", "xt", "y5"]
    for integrator in ("rk4", "exact"):
        full = simulate(s, f, 1e-5, integrator, method="lifted").z[
            :, [s.index(lab) for lab in labels]
        ]
        assert np.array_equal(simulate_positions(s, f, 1e-5, labels, integrator), full)
    # the lifted factors are made once per plant and serve any input
    lifted = lifted_plant(s, 1e-5, "exact", columns=[s.index("xt")])
    for scale in (1.0, -2.0):
        want = simulate(s, scale * f, 1e-5, "exact", method="lifted").z[:, s.index("xt")]
        assert_allclose(
            lifted.states(scale * f)[0, :, 0], want, rtol=0, atol=1e-12 * abs(want).max()
        )


@pytest.mark.parametrize("integrator", ["rk4", "exact"])
def test_a_stack_of_plants_gives_each_plants_own_simulation_to_the_bit(paper_design, integrator):
    """Plants simulated together (one stack, the same forces) are each what ``simulate`` of
    that plant alone gives, to the bit, whatever else is in the stack."""
    from dataclasses import replace

    from workbench.solver.inverse.simulation import simulate_many_positions

    t = np.arange(2401) * 1e-5
    f = _forces(t)
    plants = [
        assemble(
            replace(paper_design, beam=replace(paper_design.beam, EI=paper_design.beam.EI * c))
        )
        for c in (1.0, 1.07, 0.9)
    ]
    cols = [plants[0].index(lab) for lab in ("y1", "y3", "phi5", "xt")]
    stack = {k: np.stack([getattr(p, k) for p in plants]) for k in ("M", "C", "K")}
    Z = simulate_many_positions(
        stack["M"], stack["C"], stack["K"], plants[0].B, f, 1e-5, cols, integrator
    )
    alone = simulate_many_positions(
        stack["M"][1:2], stack["C"][1:2], stack["K"][1:2], plants[0].B, f, 1e-5, cols, integrator
    )
    for s, p in enumerate(plants):
        assert np.array_equal(Z[s], simulate(p, f, 1e-5, integrator, method="lifted").z[:, cols])
    assert np.array_equal(alone[0], Z[1])
    assert not np.array_equal(Z[0], Z[1])
    # the coordinates in another unit: the same states times the factors, to round-off
    k = np.array([1.0, 2.0, 57.3, 1e3])
    Zk = simulate_many_positions(
        stack["M"], stack["C"], stack["K"], plants[0].B, f, 1e-5, cols, integrator, scale=k
    )
    assert_allclose(Zk, Z * k, rtol=0, atol=1e-13 * np.abs(Z * k).max())
