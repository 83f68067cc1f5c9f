"""Least-squares forces from rest: the quadratic program, the shifted-response matrix against
direct simulation, the approach to the non-minimum-phase floor, and the study's Table 2."""

from dataclasses import replace

import numpy as np
import pytest
import scipy.optimize as so
from numpy.testing import assert_allclose

from workbench.modelfile import ModelFileError, loads_model
from workbench.solver import DesignError, assemble
from workbench.solver.dsm.study import run_study
from workbench.solver.inverse.simulation import simulate
from workbench.solver.model.reference import Reference
from workbench.solver.pipeline.solving import solve
from workbench.solver.yardsticks.optimal import (
    box_qp,
    optimal_forces,
    phasors_of_last_period,
)


def test_box_qp_matches_bounded_least_squares_by_bvls():
    """The active-set solution equals scipy's BVLS on the same bounded least squares, and the
    KKT conditions hold: zero gradient on the free values, the right sign on the bound ones."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(120, 40))
    b = 4.0 * rng.normal(size=120)
    mu = 1e-3
    N = A.T @ A + mu * np.eye(40)
    g = A.T @ b
    free = np.linalg.solve(N, g)
    bound = 0.4 * np.abs(free).max()
    c, active = box_qp(N, g, bound)
    ref = so.lsq_linear(
        np.vstack([A, np.sqrt(mu) * np.eye(40)]),
        np.concatenate([b, np.zeros(40)]),
        bounds=(-bound, bound),
        method="bvls",
        lsq_solver="exact",
        tol=1e-14,
    ).x
    assert active > 3
    assert_allclose(c, ref, atol=1e-9 * bound)
    r = N @ c - g
    on_lo, on_hi = np.isclose(c, -bound), np.isclose(c, bound)
    fr = ~(on_lo | on_hi)
    assert np.all(np.abs(c) <= bound * (1 + 1e-12))
    assert np.abs(r[fr]).max() <= 1e-8 * np.abs(g).max()
    assert np.all(r[on_lo] >= -1e-8 * np.abs(g).max()) and np.all(
        r[on_hi] <= 1e-8 * np.abs(g).max()
    )
    # a singular problem (zero force weight, a force pattern nothing sees) names the setting
    with pytest.raises(np.linalg.LinAlgError, match="yardsticks.optimal_force_weight"):
        box_qp(np.diag([1.0, 0.0]), np.ones(2), None)
    # unbounded (or a loose bound): the plain solution
    assert_allclose(box_qp(N, g, None)[0], free, rtol=1e-10)
    assert box_qp(N, g, 2 * np.abs(free).max())[1] == 0


def test_phasors_of_the_last_period_of_a_periodic_signal():
    w = 2 * np.pi * 35.0
    t = np.arange(0, 0.3 + 1e-12, 1e-5)
    z = np.stack([0.3 + np.cos(w * t + 0.2) - 0.5 * np.sin(3 * w * t), np.sin(2 * w * t)], axis=1)
    Z = phasors_of_last_period(t, z, w, np.arange(5))
    expect = np.array([[0.3, 0], [np.exp(0.2j), 0], [0, -1j], [0.5j, 0], [0, 0]])
    # the window falls short of a period by less than a step: error below ts / T = 3.5e-4
    # of the amplitude (measured 7e-5)
    assert_allclose(Z, expect, atol=3.5e-4)


def _coarse_run(design, of, substeps=5):
    """The imposed outputs under the optimal forces, simulated directly on the error grid."""
    system = assemble(design)
    he = of.knot_spacing / substeps
    te = np.arange(int(round(of.horizon / he)) + 1) * he
    z = simulate(system, of.at(te), he, integrator="exact", hold="foh").z
    return te, z @ system.selection(design.outputs).T


def test_shifted_responses_reproduce_a_direct_simulation_and_the_optimum_is_a_minimum(
    paper_imposed,
):
    """J at the optimum from the least-squares residual equals J from simulating Eq. 1 under
    those forces (the matrix is built by shifting one response per actuator), and random
    perturbations of the forces, simulated directly, never lower J.  (The reference without
    soft start: over this 0.06 s horizon the soft start would leave an error of 1e-9 m.)"""
    paper_design = paper_imposed
    system = assemble(paper_design)
    ref = Reference(paper_design.reference)
    outs = paper_design.outputs

    def eta(tt):
        return ref.desired(outs, tt)[0]

    of = optimal_forces(
        system, outs, eta, 0.06, ref.period, knot_spacing=2e-3, force_weight=1e-4, force_scale=6e4
    )
    te, y = _coarse_run(paper_design, of)

    def J(f_knots):
        o = replace(of, f_knots=f_knots)
        _, yy = _coarse_run(paper_design, o)
        e = (eta(te).T - yy)[1:]
        e_norm = float(np.sum(eta(te)[:, 1:] ** 2))
        mu = 1e-4 * e_norm / (of.horizon * 6e4**2 / of.knot_spacing)
        return float(np.sum(e**2)) / e_norm + mu * float(np.sum(f_knots[1:] ** 2)) / e_norm

    j0 = J(of.f_knots)
    assert j0 == pytest.approx(of.error_term + of.force_term, rel=1e-6)
    rng = np.random.default_rng(0)
    for _ in range(4):
        d = rng.normal(size=of.f_knots.shape) * 0.02 * np.abs(of.f_knots).max()
        d[0] = 0.0
        assert J(of.f_knots + d) > j0
    # from rest: no force at t = 0, and the response starts at zero
    assert np.all(of.f_knots[0] == 0) and np.all(y[0] == 0)


@pytest.mark.parametrize("modified", [False, True])
def test_optimal_forces_approach_the_floor_from_above(paper_imposed, modified):
    """The floor bounds every causal run from rest; equal weights, a small force weight and no
    force bound bring the run's e_eta RMS within 25 % of it, closer as the knots get denser.
    (With the static part imposed: the soft start's floor, 2e-9 m, lies far below what 1 ms
    knots resolve.)"""
    d = paper_imposed
    if modified:
        d = d.with_modification([v.paper or 0.0 for v in d.dsm.variables])
    got = []
    for spacing in (4e-3, 2e-3, 1e-3):
        ys = replace(
            d.yardsticks,
            output_tolerances=None,
            force_bound=None,
            optimal_force_weight=1e-8,
            knot_spacing=spacing,
        )
        r = solve(replace(d, yardsticks=ys), method="optimal")
        assert r.success, r.message
        got.append(r.metrics.summary["rms_e_eta"])
    floor = r.floor.rms
    assert floor < got[2] < got[1] < got[0], (got, floor)
    assert got[2] < 1.25 * floor, (got, floor)


@pytest.fixture(scope="module")
def optimal_study(paper_design, shared_store):
    return run_study(paper_design, methods=("causal", "optimal"), cache=shared_store)


def test_study_with_the_optimal_forces_reaches_the_issue_numbers(
    optimal_study, paper_design, paper_study
):
    """With forces at the NMP floor (the paper's file: output tolerances = the paper's original
    imposed RMS, forces within the paper's largest peak), the modified design cuts max e_yt and
    max e_yni by 40 % and max e_phi by 35 % over the run, with every imposed RMS within the
    paper's original figures."""
    st = optimal_study
    rows = {r["key"]: r for r in st.tables["optimal"]}
    assert rows["max_e_yt"]["variation_pct"] <= -40
    assert rows["max_e_yni"]["variation_pct"] <= -40
    assert rows["max_e_phi"]["variation_pct"] <= -35
    for o in paper_design.outputs:
        assert rows[f"rms_{o}"]["modified"] <= paper_design.published_table2[f"rms_{o}"][0]
    bound = paper_design.yardsticks.force_bound
    for res in st.others["optimal"]:
        assert np.abs(res.inversion.f).max() <= bound * (1 + 1e-9)
        # no causal forces from rest get below the floor
        assert res.metrics.summary["rms_e_eta"] >= res.floor.rms
    # the same rows, and the causal chain's figures are those of a study without the yardstick
    assert [r["key"] for r in st.table2] == [r["key"] for r in st.tables["optimal"]]
    assert [(r["original"], r["modified"]) for r in st.table2] == [
        (r["original"], r["modified"]) for r in paper_study.table2
    ]


def test_optimal_settings_are_checked_and_round_trip(paper_design):
    from workbench.modelfile import dumps_model

    text = dumps_model(paper_design)
    back = loads_model(text)
    assert back.yardsticks == paper_design.yardsticks
    assert back.yardsticks.output_tolerances == (2.51e-5, 9.76e-5, 1.26e-4)
    for key, value, reason in (
        ("knot_spacing", "0.0", "must be positive"),
        ("force_bound", "-1.0", "must be positive"),
        ("output_tolerances", "[1e-5, 1e-5]", "one value per imposed output"),
        ("output_tolerances", "[1e-5, 0.0, 1e-5]", "must be positive"),
    ):
        bad = text.replace("[yardsticks]", f"[yardsticks]\n{key} = {value}", 1)
        bad = "\n".join(
            ln
            for ln in bad.splitlines()
            if not (ln.startswith(f"{key} =") and ln != f"{key} = {value}")
        )
        with pytest.raises(ModelFileError) as exc:
            loads_model(bad)
        assert "yardsticks." + key in str(exc.value) and reason in str(exc.value)
    with pytest.raises(DesignError, match="yardsticks.force_bound"):
        replace(paper_design.yardsticks, force_bound=float("nan"))


def test_normal_equations_equal_those_of_the_matrix_built_column_by_column(paper_design):
    """A^T A and A^T b from the running sums equal those of A assembled by simulating Eq. 1
    once per knot and actuator (no time shift used)."""
    from workbench.solver.yardsticks.optimal import _normal_equations

    system = assemble(paper_design)
    S = system.selection(paper_design.outputs)
    nb, sub, he = 8, 4, 5e-4
    ne = nb * sub
    rng = np.random.default_rng(1)
    w = np.array([1.0, 0.5, 2.0])
    cols, rw = [], np.empty((system.n_inputs, ne + 1, 3))
    for a in range(system.n_inputs):
        for j in range(nb):
            f = np.zeros((ne + 1, system.n_inputs))
            k = np.arange(ne + 1)
            f[:, a] = np.maximum(0.0, 1.0 - np.abs(k - (j + 1) * sub) / sub)
            y = (simulate(system, f, he, integrator="exact", hold="foh").z @ S.T) * w
            cols.append(y.ravel())
            if j == 0:
                rw[a] = y
    A = np.stack(cols, axis=1)
    bw = rng.normal(size=(ne + 1, 3))
    bw[0] = 0.0
    N, g = _normal_equations(rw, bw, nb, sub)
    assert_allclose(N, A.T @ A, rtol=1e-9, atol=1e-12 * np.abs(A.T @ A).max())
    assert_allclose(g, A.T @ bw.ravel(), rtol=1e-9, atol=1e-12 * np.abs(g).max())


def test_too_many_knots_is_refused_with_the_field(paper_design):
    """A spacing that would make the normal equations too large is a clear failure, not a
    memory blow-up."""
    ys = replace(paper_design.yardsticks, knot_spacing=1e-5)
    r = solve(replace(paper_design, yardsticks=ys), method="optimal")
    assert not r.success and "yardsticks.knot_spacing" in r.message and "at most 6000" in r.message


def test_the_knot_responses_convolve_as_scipy_signal_does_without_importing_it():
    """``_fftconvolve0``: scipy.signal.fftconvolve's numbers, bit for bit, and a direct sum's
    within rounding; the solver path never imports scipy.signal (a second per process)."""
    import subprocess
    import sys

    from scipy.signal import fftconvolve

    from workbench.solver.yardsticks.optimal import _fftconvolve0

    rng = np.random.default_rng(3)
    for n1, no in ((3001, 4), (777, 1)):
        a = np.zeros((n1, 1))
        a[::25, 0] = rng.standard_normal(len(a[::25]))
        b = rng.standard_normal((n1, no))
        got = _fftconvolve0(a, b)
        assert np.array_equal(got, fftconvolve(a, b, axes=0))
        direct = np.stack([np.convolve(a[:, 0], b[:, j]) for j in range(no)], axis=1)
        np.testing.assert_allclose(got, direct, rtol=0, atol=1e-12 * np.abs(direct).max())
    code = (
        "import sys, workbench.solver.pipeline.solving as p, workbench.modelfile as m\n"
        "p.solve(m.load_model('models/paper-feeder.toml'), method='optimal')\n"
        "print('scipy.signal' in sys.modules)\n"
    )
    from pathlib import Path

    root = Path(__file__).resolve().parents[3]
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True)
    assert out.stdout.strip() == "False", out.stderr[-500:]
