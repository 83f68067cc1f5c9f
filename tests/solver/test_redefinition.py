"""Output redefinition (Eqs. 8-9): the objective, its gradients and the reported result."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from workbench.solver import Reference, assemble
from workbench.solver.frequency import causal_chain, exact_inverse, harmonic_s
from workbench.solver.internal import internal_dynamics
from workbench.solver.partition import output_map, partition
from workbench.solver.redefinition import _Problem


@pytest.fixture(scope="module")
def problem(paper_imposed):
    # the transient term (a Lyapunov Gramian) models a start at full amplitude: no soft start
    paper_design = paper_imposed
    s = assemble(paper_design)
    part = partition(s)
    om = output_map(part, s.selection(paper_design.outputs))
    ref = Reference(paper_design.reference)
    H = 20
    k = np.arange(H + 1)
    E = np.outer(
        np.where(k == 0, 1, 2) * ref.shape_coefficients(H), ref.gains(paper_design.outputs)
    )
    prob = _Problem(s, part, om, om.S, harmonic_s(ref.omega, k), E, 30.0, 5e4, force_weight=1e-3)
    rng = np.random.default_rng(7)
    St = om.S.copy()
    for i in range(3):
        St[i, 11 + i] = 0.03
    St[:, [1, 3, 7, 9]] += rng.normal(size=(3, 4)) * 1e-2
    return prob, St, s, part, om, E


def test_physical_coordinate_objective_equals_the_partitioned_chain(problem):
    """Two formulations of the same steady state: z-form solve vs Eqs. 9, 6, 10, 1 in q."""
    prob, St, s, part, om, E = problem
    fmap = output_map(part, St)
    chain = causal_chain(s, part, om, internal_dynamics(part, fmap), fmap, prob.s, E)
    J_err = np.sum(np.abs(chain.error) ** 2) / prob.norm
    f_star, _ = exact_inverse(s, om.S, prob.s, E)
    J_f = 1e-3 * np.sum(np.abs(chain.f - f_star) ** 2) / prob.force_norm
    assert_allclose(prob.error(St)[0], J_err + J_f, rtol=1e-9)


def test_poles_of_the_physical_pencil_equal_eq_9_poles(problem):
    prob, St, s, part, om, E = problem
    lam = np.sort_complex(prob.poles(St)[0])
    ref = np.sort_complex(internal_dynamics(part, output_map(part, St)).poles)
    assert_allclose(lam, ref, rtol=1e-8)


@pytest.mark.parametrize("what", ["error", "force_gain", "cost"])
def test_gradients_match_finite_differences(problem, what):
    prob, St, *_ = problem
    rng = np.random.default_rng(11)
    dD = rng.normal(size=St.shape) * 1e-7
    if what == "cost":
        f = lambda X: prob.cost(X)
        g = prob.cost(St, grad=True)[1]
    else:
        fn = getattr(prob, what)
        f = lambda X: fn(X)[0]
        g = fn(St, grad=True)[1]
    fd = (f(St + dD) - f(St - dD)) / 2
    assert_allclose(np.sum(g * dD), fd, rtol=1e-5)


def test_pole_derivatives_match_finite_differences(problem):
    """Eigenvector sensitivities of the companion form against central differences, pole by pole."""
    prob, St, *_ = problem
    lam, vecs, eq9 = prob.poles(St, grad=True)
    dD = np.random.default_rng(12).normal(size=St.shape) * 1e-7
    lp, lm = prob.poles(St + dD)[0], prob.poles(St - dD)[0]
    for i in np.argsort(-lam.real)[:6]:
        fd = (lp[np.argmin(abs(lp - lam[i]))] - lm[np.argmin(abs(lm - lam[i]))]) / 2
        e = np.zeros(len(lam), complex)
        e[i] = 1.0
        d_re = np.sum(prob.pole_sensitivity(e, vecs, eq9) * dD)
        d_im = np.sum(prob.pole_sensitivity(-1j * e, vecs, eq9) * dD)
        assert abs(d_re + 1j * d_im - fd) <= 1e-5 * abs(fd) + 1e-12


@pytest.mark.parametrize("sigma", [30.0, 200.0])
def test_pole_penalty_gradient_matches_finite_differences(problem, sigma):
    """The start map is unstable (a pole at +276 1/s): the margin term is active for both
    margins, which scale it differently."""
    prob, St, *_ = problem
    old = prob.sigma
    prob.sigma = sigma
    try:
        pen, _, g = prob.penalty(St, grad=True)
        dD = np.random.default_rng(13).normal(size=St.shape) * 1e-7
        fd = (prob.penalty(St + dD)[0] - prob.penalty(St - dD)[0]) / 2
        assert pen > 0
        assert abs(np.sum(g * dD) - fd) <= 1e-5 * abs(fd) + 1e-14
    finally:
        prob.sigma = old


def test_high_frequency_force_gain_is_the_limit_of_the_chain(problem):
    prob, St, s, part, om, E = problem
    fmap = output_map(part, St)
    idyn = internal_dynamics(part, fmap)
    sbig = np.array([1j * 1e6])
    Eb = np.eye(3, dtype=complex)
    f = np.stack(
        [causal_chain(s, part, om, idyn, fmap, sbig, Eb[i : i + 1]).f[0] for i in range(3)], axis=1
    )
    G = f / sbig[0] ** 2
    assert_allclose(np.linalg.norm(G), prob.force_gain(St)[0], rtol=1e-4)


def test_redefinition_result_reports_poles_spillover_and_prediction(paper_solve):
    rd = paper_solve.redefinition
    assert rd.success
    assert rd.predicted_error.shape == (len(rd.orders), 3)
    assert np.all(np.isfinite(rd.predicted_rms)) and np.all(rd.predicted_rms < 1e-4)
    assert rd.candidates and 0 <= rd.chosen < len(rd.candidates)
    for sp in rd.spillover:
        assert sp["relative_shift"] >= 0
    # the fictitious output keeps the imposed coordinates and only adds allowed ones
    D = rd.S_tilde - paper_solve.output_map.S
    labels = paper_solve.system.labels
    allowed = [i for i, lab in enumerate(labels) if lab.startswith(("s", "phi"))]
    assert np.all(D[:, [i for i in range(14) if i not in allowed]] == 0)


def test_transient_term_gradient_matches_finite_differences(
    paper_design, problem, paper_imposed_solve
):
    paper_solve = paper_imposed_solve
    _, _, s, part, om, E = problem
    prob = _Problem(
        s,
        part,
        om,
        om.S,
        harmonic_s(Reference(paper_design.reference).omega, np.arange(E.shape[0])),
        E,
        30.0,
        5e4,
        duration=0.3,
    )
    St = paper_solve.redefinition.S_tilde  # stable: the Gramian needs a stable cascade
    J, g = prob.transient(St, grad=True)
    assert 0 < J < 1
    # the Gramian of a cascade with fast and slow modes carries a relative noise of ~1e-5 on J
    # (measured): a step that moves J by ~2 %, and 4-point differences so the truncation error
    # stays below that noise (measured agreement 0.05 %)
    dD = np.random.default_rng(13).normal(size=St.shape) * 1e-4
    f = lambda h: prob.transient(St + h * dD)[0]
    fd = (8 * (f(1) - f(-1)) - (f(2) - f(-2))) / 12
    assert_allclose(np.sum(g * dD), fd, rtol=3e-3)


def test_steady_state_plus_gramian_transient_predicts_the_time_domain_error(paper_imposed_solve):
    """The frequency-domain steady state plus the Lyapunov transient (of a start at full
    amplitude, so the reference without soft start) against the simulation."""
    r = paper_imposed_solve
    d = r.design
    ref = Reference(d.reference)
    H = d.redefinition.harmonics
    k = np.arange(H + 1)
    E = np.outer(np.where(k == 0, 1, 2) * ref.shape_coefficients(H), ref.gains(d.outputs))
    prob = _Problem(
        r.system,
        r.partition,
        r.output_map,
        r.output_map.S,
        harmonic_s(ref.omega, k),
        E,
        30.0,
        5e4,
        duration=d.simulation.duration,
    )
    St = r.redefinition.S_tilde
    predicted_ms = (prob.error(St)[0] + prob.transient(St)[0]) * prob.signal_ms / 3
    simulated_ms = np.mean([r.metrics.errors[o]["rms"] ** 2 for o in d.outputs])
    # the two differ by the cross term of steady state and transient, and the tail past 0.3 s
    assert abs(predicted_ms / simulated_ms - 1) < 0.35, (predicted_ms, simulated_ms)


def test_transient_aware_refinement_lowers_the_error_of_the_run_from_rest(
    paper_imposed, paper_imposed_solve
):
    """polish_iterations > 0: the chosen candidate refined with the start-up transient in the
    objective; kept only if the run from rest scores better, so the simulated run's imposed
    error falls against the unrefined solve (and is about the score the refinement reported)."""
    from dataclasses import replace

    from workbench.solver.pipeline import solve

    paper_design, paper_solve = paper_imposed, paper_imposed_solve
    d = paper_design.with_changes(
        redefinition=replace(paper_design.redefinition, polish_iterations=30)
    )
    r = solve(d)
    assert r.success
    last = r.redefinition.candidates[-1]
    assert "refinement_of" in last and last["accepted"]
    assert r.redefinition.chosen == len(r.redefinition.candidates) - 1
    assert r.metrics.summary["rms_e_eta"] < paper_solve.metrics.summary["rms_e_eta"]
    # the score's run uses the exact discretization, the reported run RK4 (the paper's): the
    # error energies agree to some percent (errors of 1e-5 m on a 5e-3 m motion)
    assert r.metrics.summary["rms_e_eta"] ** 2 == pytest.approx(last["score"], rel=0.15)


def test_equally_good_candidates_are_split_by_their_forces(paper_study):
    """Candidates whose run from rest tracks within the score tolerance of the best one are
    equally good; the chosen one needs the least force among them."""
    for res in (paper_study.original, paper_study.modified):
        rd = res.redefinition
        c = rd.candidates
        tol = res.design.redefinition.score_tolerance
        best = min(x["score"] for x in c)
        tied = [k for k, x in enumerate(c) if x["score"] <= (1 + tol) * best]
        assert rd.chosen == min(tied, key=lambda k: c[k]["force_ms"])
        # the recorded force is that of the run (scored with the exact integrator, run with RK4)
        assert c[rd.chosen]["force_ms"] == pytest.approx(
            float(np.mean(res.inversion.f**2)), rel=1e-3
        )


def test_a_negligible_design_change_leaves_the_forces_where_they_were(paper_study):
    """A leaf spring changed by a few 1e-3 N/m (1e-8 of it), solved as the dashboard's what-if
    loop solves it (the redefinition cache warm-starts from the previous design): the previous
    fictitious output still meets every constraint and is kept, so the forces move by about as
    little as the spring (measured 1e-6 to 7e-6 of their peak).  Solved cold, the multi-start
    search picks again and the force RMS moved by -8 % to +170 % over such changes (the README
    and docs/findings.md say so); the warm path is what makes an edit's effect readable."""
    from workbench.solver.pipeline import solve
    from workbench.solver.redefinition import RedefinitionCache

    d = paper_study.dsm
    cache = RedefinitionCache()
    base = solve(paper_study.modified.design, cache=cache)
    np.testing.assert_array_equal(base.inversion.f, paper_study.modified.inversion.f)
    peak = np.abs(base.inversion.f).max()
    for dp in (1e-3, -1e-3, 2e-3):
        p = d.p.copy()
        p[d.names.index("ka2")] += dp
        r = solve(paper_study.original.design.with_modification(p), cache=cache)
        assert r.success and not r.redefinition.cached
        assert np.abs(r.inversion.f - base.inversion.f).max() < 1e-4 * peak, dp
        assert r.metrics.average_force_rms == pytest.approx(
            base.metrics.average_force_rms, rel=1e-4
        )


def test_the_reduced_evaluation_equals_the_full_one(problem, paper_imposed_solve):
    """Through the null spaces of W(s_k) (N_A x N_A systems) and with the eigenvectors of
    the active poles only (``reduced``, from N = REDUCED_FROM on): the same objective, force
    gain, pole penalty, transient and gradients as the full N x N solves, to rounding."""
    prob, St, s, part, om, E = problem
    full = _Problem(s, part, om, om.S, prob.s, E, 30.0, 5e4, force_weight=1e-3, reduced=False)
    red = _Problem(s, part, om, om.S, prob.s, E, 30.0, 5e4, force_weight=1e-3, reduced=True)
    assert red.Z is not None and full.Z is None
    assert red.rayleigh is not None and full.rayleigh is None  # poles from X (Rayleigh C)
    for name in ("error", "force_gain"):
        (a, ga), (b, gb) = getattr(red, name)(St, grad=True), getattr(full, name)(St, grad=True)
        assert_allclose(a, b, rtol=1e-10)
        assert_allclose(ga, gb, rtol=1e-8, atol=1e-10 * np.abs(gb).max())
    (pa, la, ga), (pb, lb, gb) = red.penalty(St, grad=True), full.penalty(St, grad=True)
    assert pa > 0  # the start map is unstable: the margin term is active
    assert_allclose(pa, pb, rtol=1e-10)
    assert la.shape == lb.shape  # the same poles (matched: a pair's order may differ)
    for x, y in ((la, lb), (lb, la)):
        near = np.min(np.abs(x[:, None] - y[None, :]), axis=1)
        assert np.all(near <= 1e-10 * np.abs(x)), near.max()
    assert_allclose(ga, gb, rtol=1e-7, atol=1e-9 * np.abs(gb).max())
    # every pole's sensitivity (the full eigendecomposition path of _Eigenvectors)
    _, vr, eq9r = red.poles(St, grad=True)
    _, vf, eq9f = full.poles(St, grad=True)
    w = np.ones(len(la), complex)
    gr, gf = red.pole_sensitivity(w, vr, eq9r), full.pole_sensitivity(w, vf, eq9f)
    assert_allclose(gr, gf, rtol=1e-6, atol=1e-8 * np.abs(gf).max())
    # the transient (on a stable map; the Gramian of its fast and slow modes carries a
    # relative noise of about 1e-5, see the finite-difference test above)
    St2 = paper_imposed_solve.redefinition.S_tilde
    tr = red.with_transient(0.3).transient(St2, grad=True)
    tf = full.with_transient(0.3).transient(St2, grad=True)
    assert_allclose(tr[0], tf[0], rtol=1e-6)
    assert_allclose(tr[1], tf[1], rtol=1e-4, atol=1e-6 * np.abs(tf[1]).max())


def test_the_eigen_decomposition_is_scipys_bit_for_bit():
    """``_eig_lr`` calls LAPACK dgeev as ``scipy.linalg.eig(left=True, right=True)`` does and
    assembles the complex eigenvectors itself: the same bits, for real spectra, conjugate
    pairs and the companion matrices the search meets."""
    import scipy.linalg as sla

    from workbench.solver.redefinition import _eig_lr

    rng = np.random.default_rng(3)
    sym = rng.standard_normal((9, 9))
    cases = [sym + sym.T, rng.standard_normal((12, 12)), rng.standard_normal((22, 22))]
    nu = 11  # a companion [[0, I], [X, Y]] as in Eq. 9 (a lightly damped structure)
    comp = np.zeros((2 * nu, 2 * nu))
    comp[:nu, nu:] = np.eye(nu)
    comp[nu:, :nu] = -np.diag(np.linspace(1.0, 1e4, nu)) + 1e-2 * rng.standard_normal((nu, nu))
    comp[nu:, nu:] = -1e-3 * np.eye(nu)
    cases.append(comp)
    for A in cases:
        w, vl, vr = _eig_lr(A)
        w0, vl0, vr0 = sla.eig(A, left=True, right=True)
        assert np.iscomplexobj(vl) and np.iscomplexobj(vr)
        for a, b in ((w, w0), (vl, vl0), (vr, vr0)):  # (scipy's real vectors: imag +0)
            assert a.tobytes() == np.asarray(b, complex).tobytes()
        for a, b in ((vl, vl0), (vr, vr0)):  # and the layout (matrix kernels may follow it)
            assert a.flags.f_contiguous == b.flags.f_contiguous
            assert a.flags.c_contiguous == b.flags.c_contiguous
    assert np.any(np.abs(_eig_lr(cases[1])[0].imag) > 0)  # pairs were among them


def test_the_lu_routines_are_scipys_bit_for_bit():
    """``_lu_factor`` / ``_lu_solve`` call LAPACK getrf / getrs as ``scipy.linalg`` does: the
    same bits, for each transpose, and a singular factor is refused rather than returned."""
    import scipy.linalg as sla

    from workbench.solver.redefinition import _lu_factor, _lu_solve

    rng = np.random.default_rng(5)
    a = rng.standard_normal((11, 11))
    b = rng.standard_normal((11, 22))
    lu, lu0 = _lu_factor(a), sla.lu_factor(a, check_finite=False)
    assert lu[0].tobytes() == lu0[0].tobytes() and lu[1].tobytes() == lu0[1].tobytes()
    for trans in (0, 1, 2):
        for rhs in (b, b[:, 0], b + 1j * rng.standard_normal(b.shape)):
            x = _lu_solve(lu, rhs, trans=trans)
            assert x.tobytes() == sla.lu_solve(lu0, rhs, trans=trans).tobytes()
    with pytest.raises(np.linalg.LinAlgError):
        _lu_factor(np.zeros((3, 3)))


@pytest.mark.parametrize("maxiter, maxfun", [(15000, 15000), (7, 15000), (200, 9)])
def test_the_lbfgsb_driver_is_scipys_bit_for_bit(maxiter, maxfun):
    """``_lbfgsb`` drives scipy's L-BFGS-B routine as ``scipy.optimize.minimize`` does: the
    same final point bit for bit and the same number of evaluations, to convergence and when
    stopped by ``maxiter`` or ``maxfun`` (here a weighted, non-convex Rosenbrock valley in
    eight variables, the weight passed through ``args`` as the search passes its penalty)."""
    import scipy.optimize as so

    from workbench.solver.redefinition import _lbfgsb

    def counted(calls):
        def fun(x, weight):
            calls.append(x.copy())
            r = x[1:] - x[:-1] ** 2
            c = float(weight * np.sum(r**2) + np.sum((1 - x[:-1]) ** 2))
            g = np.zeros_like(x)
            g[1:] += 2 * weight * r
            g[:-1] += -4 * weight * r * x[:-1] - 2 * (1 - x[:-1])
            return c, g

        return fun

    x0 = np.linspace(-1.2, 1.0, 8)
    ours, theirs = [], []
    x = _lbfgsb(counted(ours), x0, args=(30.0,), maxiter=maxiter, maxfun=maxfun)
    res = so.minimize(
        counted(theirs),
        x0,
        args=(30.0,),
        jac=True,
        method="L-BFGS-B",
        options={"maxiter": maxiter, "maxfun": maxfun},
    )
    assert x.tobytes() == res.x.tobytes()
    assert len(ours) == len(theirs) == res.nfev
    assert all(a.tobytes() == b.tobytes() for a, b in zip(ours, theirs, strict=True))
    if maxiter == 15000:
        assert res.success and np.max(np.abs(x - 1.0)) < 1e-3  # it did converge
    else:
        assert not res.success  # the stop was the limit's


def test_the_small_solves_are_numpys_bit_for_bit():
    """``_solve`` is ``np.linalg.solve`` without its wrapper: the same bits for real and
    complex stacks (and a real right-hand side against a complex matrix), and LinAlgError
    for a singular matrix."""
    from workbench.solver.redefinition import _solve

    rng = np.random.default_rng(7)
    a = rng.standard_normal((3, 3))
    b = rng.standard_normal((3, 11))
    A = rng.standard_normal((13, 14, 14)) + 1j * rng.standard_normal((13, 14, 14))
    B = rng.standard_normal((13, 14, 1))
    for m, r in ((a, b), (A, B + 0j), (A, B), (A.real.copy(), B)):
        x = _solve(m, r)
        assert x.dtype == np.linalg.solve(m, r).dtype
        assert x.tobytes() == np.linalg.solve(m, r).tobytes()
    with pytest.raises(np.linalg.LinAlgError):
        _solve(np.zeros((3, 3)), b)


def test_the_full_residual_with_its_work_arrays_is_the_plain_solve_bit_for_bit(problem):
    """The full evaluation writes each candidate into work arrays kept by the problem (the
    fictitious rows of [W; S~] and of its conjugate transpose, Eq. 9's companion): whatever
    candidate came before, and on a copy (a start run beside another) interleaved with the
    original, the error, force gain and penalty and their gradients are those of the plain
    solves and of a companion built afresh, bit for bit; a copy's work arrays are its own."""
    import copy

    prob, St0, *_ = problem
    nu = prob.W.shape[1]

    def plain(W, E, a, R, St):
        h = W.shape[0]
        A = np.zeros((h, prob.n, prob.n), complex)
        A[:, :nu] = W
        A[:, nu:] = St
        rhs = np.zeros((h, prob.n, 1), complex)
        rhs[:, nu:, 0] = E
        zt = np.linalg.solve(A, rhs)[..., 0]
        r = a + np.einsum("hij,hj->hi", R, zt)
        g = np.einsum("hji,hj->hi", R.conj(), r)
        mu = np.linalg.solve(np.conj(np.transpose(A, (0, 2, 1))), g[..., None])[..., 0]
        return float(np.sum(np.abs(r) ** 2)), -2.0 * np.real(
            np.einsum("hi,hj->ij", mu[:, nu:].conj(), zt)
        )

    def expected(St):
        J, dJ = plain(prob.W, prob.E, prob.a, prob.R, St)
        Ji, dJi = plain(prob.W_inf, prob.E_inf, prob.a_inf, prob.R_inf, St)
        gi = np.sqrt(Ji)
        return J, dJ, gi, dJi / (2 * gi)

    rng = np.random.default_rng(5)
    cands = [St0, St0 + 1e-3 * rng.standard_normal(St0.shape), St0]
    other = copy.copy(prob)
    for k, St in enumerate(cands):
        for p in (prob, other) if k % 2 == 0 else (other, prob):
            J, dJ = p.error(St, grad=True)
            g, dg = p.force_gain(St, grad=True)
            J0, dJ0, g0, dg0 = expected(St)
            assert J == J0 and g == g0
            assert dJ.tobytes() == dJ0.tobytes() and dg.tobytes() == dg0.tobytes()
            assert p.error(St)[0] == J0  # without the gradient too
            # the penalty through the kept companion against one built afresh
            fresh = copy.copy(p)
            pen, lam, dP = p.penalty(St, grad=True)
            pen0, lam0, dP0 = fresh.penalty(St, grad=True)
            assert pen == pen0 and lam.tobytes() == lam0.tobytes()
            assert dP.tobytes() == dP0.tobytes()
    assert {"h", "inf", "companion"} <= set(prob._full_systems) == set(other._full_systems)
    for key, arrays in other._full_systems.items():
        mine = prob._full_systems[key]
        if isinstance(arrays, np.ndarray):  # the companion
            arrays, mine = [arrays], [mine]
        pairs = zip(arrays, mine, strict=True)
        for x, y in pairs:
            assert not np.shares_memory(x, y)


def test_proportional_damping_is_recognised_and_only_it(paper_design):
    """``_rayleigh`` finds the design's (alpha, beta) in C = alpha M + beta K, and refuses a
    C that is not of that form (the reduced evaluation then keeps the companion form)."""
    from dataclasses import replace

    from workbench.solver.redefinition import _rayleigh

    design = paper_design
    system = assemble(design)
    alpha, beta = _rayleigh(system)
    assert_allclose([alpha, beta], [design.damping.alpha, design.damping.beta], rtol=1e-9)
    C = np.array(system.C)
    C[0, 0] += 1e-6 * np.abs(C).max()
    assert _rayleigh(replace(system, C=C)) is None
    assert _rayleigh(replace(system, C=np.zeros_like(C))) == (0.0, 0.0)


def test_the_rayleigh_poles_and_their_sensitivity_match_the_companion_form():
    """``_RayleighPoles``: the poles of [[0, I], [X, -alpha I + beta X]] from X's eigenvalues,
    and d Re(sum w_k lambda_k) / dX against central differences; at a critically damped mode
    (a double root, where each root alone is not differentiable) the pair's sum moves by its
    exact -b'(omega) = beta mu' (here beta on the mode's diagonal entry)."""
    from workbench.solver.redefinition import _RayleighPoles

    rng = np.random.default_rng(11)
    nu, alpha, beta = 6, 3.0, 2e-3
    X = -np.diag(np.linspace(1.0, 4e3, nu)) + 5.0 * rng.standard_normal((nu, nu))
    comp = np.block([[np.zeros((nu, nu)), np.eye(nu)], [X, -alpha * np.eye(nu) + beta * X]])
    rp = _RayleighPoles(X, alpha, beta)
    ref = np.linalg.eigvals(comp)
    near = np.min(np.abs(rp.lam[:, None] - ref[None, :]), axis=1)
    assert np.all(near <= 1e-11 * np.maximum(np.abs(rp.lam), 1.0)), near.max()
    w = rng.standard_normal(2 * nu) + 1j * rng.standard_normal(2 * nu)
    G = rp.sensitivity(w)
    E = rng.standard_normal((nu, nu))
    h = 1e-6

    def phi(Xp):
        lam = _RayleighPoles(Xp, alpha, beta).lam
        order = [int(np.argmin(np.abs(lam - x))) for x in rp.lam]  # follow each pole
        return float(np.real(np.sum(w * lam[order])))

    fd = (phi(X + h * E) - phi(X - h * E)) / (2 * h)
    assert fd == pytest.approx(float(np.sum(G * E)), rel=1e-6)
    # a critically damped mode: omega = 4 with alpha = 2 sqrt(4) - 4 beta
    beta = 0.1
    Xc = np.diag([-4.0, -9.0])
    rc = _RayleighPoles(Xc, 4.0 - 4.0 * beta, beta)
    assert np.abs(rc.lam[0] - rc.lam[2]) < 1e-6  # the double root
    Gc = rc.sensitivity(np.array([1.0, 0.0, 1.0, 0.0], complex))
    assert np.all(np.isfinite(Gc))
    assert_allclose(Gc, [[beta, 0.0], [0.0, 0.0]], atol=1e-9)


def test_a_changed_private_routine_falls_back_to_the_public_one(monkeypatch):
    """``_lbfgsb`` and ``_solve`` use scipy's and numpy's private routines; one that no longer
    takes their arguments (a TypeError before any evaluation) is dropped for the public
    ``scipy.optimize.minimize`` / ``np.linalg.solve``, with the same results."""
    import types

    import scipy.optimize as so

    from workbench.solver import redefinition as rd

    def changed(*args, **kwargs):
        raise TypeError("setulb() takes other arguments")

    monkeypatch.setattr(rd, "_LBFGSB", types.SimpleNamespace(setulb=changed))
    monkeypatch.setattr(rd, "_umath_linalg", types.SimpleNamespace(solve=changed))

    def fun(x, weight):
        return float(weight * np.sum((x - 1.0) ** 4) + np.sum(x**2)), 4 * weight * (
            x - 1.0
        ) ** 3 + 2 * x

    x0 = np.linspace(-1.0, 2.0, 5)
    x = rd._lbfgsb(fun, x0, args=(3.0,), maxiter=50)
    ref = so.minimize(fun, x0, args=(3.0,), jac=True, method="L-BFGS-B", options={"maxiter": 50})
    assert x.tobytes() == ref.x.tobytes() and rd._LBFGSB is None
    a, b = np.array([[2.0, 1.0], [1.0, 3.0]]), np.array([[1.0], [2.0]])
    assert rd._solve(a, b).tobytes() == np.linalg.solve(a, b).tobytes()
    assert rd._umath_linalg is None
