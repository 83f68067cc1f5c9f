"""The zeros as pencil eigenvalues (solver/redefinition/zeros.py): the pole pairs of Eq. 9,
the admissible interval of w in closed form, and the exact output's zeros against the
Rosenbrock pencil's transmission zeros."""

import numpy as np
import pytest
import scipy.linalg as sla

from workbench.solver.inverse.internal import transmission_zeros
from workbench.solver.inverse.partition import partition
from workbench.solver.inverse.redefinition.assignment import kernel_block
from workbench.solver.inverse.redefinition.zeros import (
    PoleLimits,
    exact_zeros,
    pair_poles,
)
from workbench.solver.model.assembly import assemble, rayleigh_fit


def assert_same_roots(got, want, rtol):
    """Two multisets of complex numbers equal to ``rtol`` (conjugates in any order)."""
    got, want = list(np.asarray(got, complex)), list(np.asarray(want, complex))
    assert len(got) == len(want)
    for g in got:
        d = [abs(g - w) for w in want]
        j = int(np.argmin(d))
        assert d[j] <= rtol * max(abs(g), 1e-300), (g, want[j])
        want.pop(j)


def test_pair_poles_are_the_roots_of_the_quadratic():
    rng = np.random.default_rng(1)
    for w in [-1.3e4, 0.0, 2.2e3, 7.3e4, 4.8e7, 1e3 + 2e3j]:
        a, b = rng.uniform(1, 200), rng.uniform(1e-5, 2e-3)
        assert_same_roots(pair_poles(w, a, b), np.roots([1.0, a + b * w, w]), 1e-10)


@pytest.mark.parametrize("alpha,beta,sigma,P", [(100, 1e-3, 30, 5e4), (20, 2e-4, 15, 2.5e5)])
def test_the_admissible_interval_is_the_set_of_admissible_real_w(alpha, beta, sigma, P):
    """The closed form [w_lo, w_hi] against a brute-force check of the pair's roots."""
    lim = PoleLimits(sigma=sigma, max_pole=P, min_damping=0.0, fast_pole=np.inf)
    lo, hi = lim.interval(alpha, beta)
    w = np.geomspace(1.0, 1e12, 4000)
    ok = np.array([lim.admits(pair_poles(x, alpha, beta)) for x in w])
    inside = (w >= lo) & (w <= hi)
    # equal except within 1e-3 of the two ends (the grid's resolution there)
    far = (np.abs(np.log(w / lo)) > 1e-3) & (np.abs(np.log(w / max(hi, 1e-300))) > 1e-3)
    assert np.array_equal(ok[far], inside[far])
    # at the ends a pole sits on a limit
    r_lo, r_hi = pair_poles(lo, alpha, beta), pair_poles(hi, alpha, beta)
    assert np.isclose(r_lo.real.max(), -sigma, rtol=1e-9)
    assert np.isclose(np.abs(r_hi).max(), P, rtol=1e-9)


def test_rayleigh_damping_is_recognised_and_only_it(paper_design):
    s = assemble(paper_design)
    assert s.rayleigh == pytest.approx((100.0, 1e-3))
    C = s.C.copy()
    C[0, 0] *= 1.5
    assert rayleigh_fit(s.M, C, s.K) is None


def test_the_exact_zeros_are_the_transmission_zeros(paper_design):
    """Every finite w of the pencil gives a pair of Eq. 7's poles; together with the -1/beta
    of each infinite w they are the Rosenbrock zeros of (M, C, K, B, S) (SPEC §1)."""
    s = assemble(paper_design)
    part = partition(s)
    S = s.selection(paper_design.outputs)
    a, b = s.rayleigh
    lim = PoleLimits(30.0, 5e4, 0.3, 5e3)
    z = exact_zeros(s, part, S, a, b, lim)
    assert z.n_infinite == 3 and len(z.moved) == 1 and z.moved[0].real < 0
    poles = [p for w in z.w if np.isfinite(w) for p in pair_poles(w, a, b)]
    poles += [-1.0 / b] * z.n_infinite
    tz = transmission_zeros(s, S)
    assert len(poles) == len(tz)
    assert_same_roots(poles, tz, 1e-6)  # the Rosenbrock pencil resolves them to ~2e-7
    # the kept zeros' eigenvectors lie in ker S, and each is a kernel vector of its own w
    assert np.abs(S @ z.kept_basis).max() <= 1e-10
    QU = part.Q[:, part.n_a :]
    for w in z.kept_w:
        M = QU.T @ (s.K - w.real * s.M) @ z.kept_basis
        assert np.linalg.svd(M, compute_uv=False)[-1] <= 1e-9 * np.linalg.norm(M)


def test_a_kernel_vector_assigns_its_w(paper_design):
    """q = (K - w M)^-1 B u in a kernel makes w an eigenvalue of the restricted pencil."""
    s = assemble(paper_design)
    part = partition(s)
    QU = part.Q[:, part.n_a :]
    rng = np.random.default_rng(3)
    ws = [3e3, 4e4, 7e5]
    N = np.column_stack(
        [kernel_block(s, w) @ rng.standard_normal(3) for w in ws]
        + [rng.standard_normal((s.n, s.n - 3 - len(ws)))]
    )
    lam = sla.eigvals(QU.T @ s.K @ N, QU.T @ s.M @ N)
    for w in ws:
        assert np.min(np.abs(lam - w)) <= 1e-9 * w


def test_the_checks_of_a_set_of_w_are_those_of_each_pair():
    lim = PoleLimits(sigma=30.0, max_pole=5e4, min_damping=0.0, fast_pole=5e4)
    alpha, beta = 2.0, 1e-5
    lo, hi = lim.interval(alpha, beta)
    inside = [lo * 1.5, np.sqrt(lo * hi), hi * 0.9]
    lam, ok = lim.pairs(inside, alpha, beta)
    want = np.concatenate([pair_poles(w, alpha, beta) for w in inside])
    assert ok and np.array_equal(lam, want[np.lexsort((want.imag, want.real))])
    assert lim.first_outside(inside, alpha, beta) is None
    w_bad, p_bad = lim.first_outside(inside + [-4.0, hi * 4.0], alpha, beta)
    assert w_bad == -4.0 and not lim.admits(p_bad)
    assert np.array_equal(p_bad, pair_poles(-4.0, alpha, beta))
    assert not lim.pairs(inside + [hi * 4.0], alpha, beta)[1]


def test_the_moved_zeros_targets_are_their_mirrors_inside_the_interval(paper_design):
    """Each inadmissible finite zero goes to ``mirror(|w_0|)`` a hair inside the interval,
    with its own input; the targets and the infinite zeros' start are checked against the
    limits before any kernel is built, and a set of limits none meets says so."""
    from workbench.solver.inverse.redefinition.zeros import mirror

    s = assemble(paper_design)
    part = partition(s)
    S = s.selection(paper_design.outputs)
    a, b = s.rayleigh
    lim = PoleLimits(30.0, 5e4, 0.3, 5e3)
    z = exact_zeros(s, part, S, a, b, lim, spread=3.0)
    lo, hi = z.interval
    assert z.inner == (lo * (1 + 1e-6), hi * (1 - 1e-6)) and lo < hi
    assert len(z.targets) == len(z.moved) == 1 and z.outside is None
    w, kind, w0, u = z.targets[0]
    assert kind == "moved" and w0 == z.moved[0] and w == mirror(abs(w0), *z.inner)
    assert lo < w < hi and np.array_equal(u, np.real(z.moved_inputs[0]))
    assert mirror(4 * hi, lo, hi) == pytest.approx(hi / 4) and mirror(lo / 4, lo, hi) == 4 * lo
    # the fastest pole asked for below the infinite zeros' start: that start is outside
    slow = PoleLimits(30.0, 5e4, 0.999, 10.0)
    zs = exact_zeros(s, part, S, a, b, slow)
    assert zs.outside is not None and not slow.admits(zs.outside[1])
    # no w meets these limits: nothing is placed
    none = exact_zeros(s, part, S, a, b, PoleLimits(1e6, 10.0, 0.3, 5.0))
    assert none.interval[0] > none.interval[1] and none.targets == () and none.outside is None
