"""Zero assignment in closed form (solver/redefinition/assignment.py): every assigned w is an
eigenvalue of the restricted pencil, Eq. 9's poles are their pairs, no basis enters S~, the
infinite zeros sit where the force gain meets its bound, and the result is continuous."""

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sla
from test_zeros import assert_same_roots

from workbench.solver.inverse.internal import internal_dynamics
from workbench.solver.inverse.partition import output_map, partition
from workbench.solver.inverse.redefinition import motion_gain, translating_mass
from workbench.solver.inverse.redefinition.assignment import (
    AssignmentError,
    assign_zeros,
    complement_map,
)
from workbench.solver.inverse.redefinition.zeros import (
    PoleLimits,
    exact_zeros,
    pair_poles,
)
from workbench.solver.model.assembly import assemble


def _assign(design, **limits):
    s = assemble(design)
    part = partition(s)
    actual = output_map(part, s.selection(design.outputs))
    rd = design.redefinition
    a, b = s.rayleigh
    kw = dict(sigma=rd.sigma, max_pole=rd.max_pole, min_damping=rd.min_damping, fast_pole=5e3)
    lim = PoleLimits(**{**kw, **limits})
    z = exact_zeros(s, part, actual.S, a, b, lim)
    bound = 50 * translating_mass(s)
    res = assign_zeros(s, part, actual, z, a, b, lim, bound)
    return s, part, actual, lim, res, bound


def test_every_assigned_w_is_an_eigenvalue_and_the_poles_are_their_pairs(paper_design):
    s, part, _, lim, res, _ = _assign(paper_design)
    St = res.S_tilde
    N = sla.null_space(St)
    QU = part.Q[:, part.n_a :]
    lam = sla.eigvals(QU.T @ s.K @ N, QU.T @ s.M @ N)
    assigned = np.array([z["assigned"] for z in res.zeros])
    assert len(assigned) == s.n - part.n_a == len(lam)
    for w in assigned:  # each assigned w, with its multiplicity, to 1e-9 relative
        assert np.min(np.abs(lam - w)) <= 1e-9 * abs(w), w
    kinds = [z["kind"] for z in res.zeros]
    assert kinds.count("kept") == 7 and kinds.count("moved") == 1 and kinds.count("infinite") == 3
    moved = next(z for z in res.zeros if z["kind"] == "moved")
    assert moved["exact"].real < 0 and moved["assigned"] == pytest.approx(-moved["exact"])
    a, b = s.rayleigh
    want = [p for w in assigned for p in pair_poles(w, a, b)]
    got = internal_dynamics(part, output_map(part, St)).poles
    assert_same_roots(got, want, 1e-7)
    assert lim.admits(got)


def test_no_basis_of_the_kernel_enters_the_map():
    rng = np.random.default_rng(0)
    S = rng.standard_normal((3, 14))
    ker = rng.standard_normal((14, 11))
    T = rng.standard_normal((11, 11))
    np.testing.assert_allclose(complement_map(S, ker), complement_map(S, ker @ T), atol=1e-12)
    St = complement_map(S, ker)
    assert np.abs(St @ ker).max() <= 1e-12 and np.allclose(St @ St.T, np.eye(3))


def test_the_infinite_zeros_sit_where_the_gain_meets_its_bound(paper_design):
    s, part, actual, lim, res, bound = _assign(paper_design)
    assert res.force_gain == pytest.approx(bound, rel=1e-9)
    assert res.force_gain == motion_gain(s, res.S_tilde)  # the gain of the map returned
    assert res.w_infinite < lim.interval(*s.rayleigh)[1]
    # the gain at the infinite zeros' w is the chain's own limit (s -> infinity, Eq. 6 with
    # the fictitious map): f = (S~ M^-1 B)^-1 eta~'' there
    fmap = output_map(part, res.S_tilde)
    idyn = internal_dynamics(part, fmap)
    from workbench.solver.inverse.frequency import causal_chain

    big = np.array([1j * 1e7])
    f = np.stack(
        [causal_chain(s, part, fmap, idyn, fmap, big, np.eye(3)[i : i + 1]).f[0] for i in range(3)],
        axis=1,
    )
    np.testing.assert_allclose(np.linalg.norm(f / big[0] ** 2), res.force_gain, rtol=1e-4)


@pytest.mark.parametrize("which", ["kx", "EI", "ma2", "ka3"])
def test_a_tiny_edit_moves_the_fictitious_output_a_tiny_bit(paper_design, which):
    from workbench.solver.analysis.perturbation import physical_parameters, with_parameters

    base = _assign(paper_design)[4]
    v = physical_parameters(paper_design)[which][0]
    for sign in (1, -1):
        edited = with_parameters(paper_design, {which: v * (1 + sign * 1e-8)})
        res = _assign(edited)[4]
        dS = np.abs(res.S_tilde - base.S_tilde).max() / np.abs(base.S_tilde).max()
        assert dS <= 1e-5, (which, sign, dS)
        assert abs(res.w_infinite / base.w_infinite - 1) <= 1e-5


def test_limits_no_w_can_meet_are_refused_with_the_reason(paper_design):
    with pytest.raises(AssignmentError, match="no real w meets the pole limits"):
        _assign(paper_design, sigma=5e4)
    d = replace(paper_design, damping=replace(paper_design.damping, alpha=1e-3, beta=1e-9))
    with pytest.raises(AssignmentError, match="no real w meets the pole limits"):
        _assign(d)
