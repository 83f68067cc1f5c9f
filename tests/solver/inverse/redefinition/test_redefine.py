"""One design's redefinition (solver/redefinition/redefine.py): exact at the harmonics its
drive follows, a function of the design (a 1e-8 edit moves the study's figures by round-off,
a cache changes nothing), and clear refusals."""

from dataclasses import replace

import numpy as np
import pytest

from workbench.solver.analysis.perturbation import physical_parameters, with_parameters
from workbench.solver.inverse.frequency import harmonic_s
from workbench.solver.inverse.partition import output_map, partition
from workbench.solver.inverse.redefinition import (
    RedefinitionCache,
    output_redefinition,
    steady_chain,
)
from workbench.solver.model.assembly import assemble
from workbench.solver.model.reference import Reference
from workbench.solver.pipeline.solving import solve


def _inputs(design):
    s = assemble(design)
    part = partition(s)
    actual = output_map(part, s.selection(design.outputs))
    ref = Reference(design.reference)
    rd = design.redefinition
    return (
        s,
        part,
        actual,
        ref.omega,
        ref.gains(design.outputs),
        ref.shape_coefficients(rd.harmonics),
    )


def test_the_chain_is_exact_at_the_harmonics_its_drive_follows(paper_solve, paper_design):
    """Frequency domain: the steady chain's error is round-off at the drive's harmonics and
    not beyond them; time domain: the last period of the run equals that prediction."""
    red = paper_solve.redefinition
    assert red.success and red.drive == "motion" and red.drive_harmonics == 12
    ref = paper_solve.reference
    gains = np.abs(ref.gains(paper_design.outputs)).max()
    assert np.nanmax(np.abs(red.predicted_error)) <= 1e-9 * gains
    orders = np.arange(40)
    E = ref.phasors(paper_design.outputs, orders)
    ch = steady_chain(
        paper_solve.system,
        paper_solve.partition,
        paper_solve.output_map,
        red,
        harmonic_s(ref.omega, orders),
        E,
    )
    err = np.abs(ch.error)
    assert err[:13].max() <= 1e-9 * gains < err[13:].max()
    for lab, v in paper_solve.last_period.items():
        assert v["simulated_rms"] <= 1e-3 * gains, (lab, v)


def test_imposed_errors_and_forces_are_within_the_papers(paper_solve):
    """The paper's original design (SPEC §6): imposed RMS errors at least 10x below the
    paper's, forces within its Table 2 (RMS 105 / 121 / 115 kN, MAX 430 / 340 / 340 kN)."""
    m = paper_solve.metrics
    for lab, paper in (("y2", 2.51e-5), ("y4", 9.76e-5), ("xt", 1.26e-4)):
        assert m.errors[lab]["rms"] <= paper / 10, lab
    for f, rms, peak in (("f1", 105e3, 430e3), ("f2", 121e3, 340e3), ("f3", 115e3, 340e3)):
        assert m.forces[f]["rms"] <= rms and m.forces[f]["max"] <= peak, f


CONTINUITY = ["kx", "kl", "EI", "rhoA", "ma2", "ka1", "ka3", "alpha"]


@pytest.fixture(scope="module")
def study_figures(paper_design):
    from workbench.solver.dsm.study import run_study

    def figures(design):
        st = run_study(design)
        rows = {r["key"]: r for r in st.table2}
        cuts = [rows[k]["variation_pct"] for k in ("max_e_yt", "max_e_yni", "max_e_phi")]
        forces = [
            np.mean([v["rms"] for v in half.metrics.forces.values()])
            for half in (st.original, st.modified)
        ]
        return np.array(cuts), np.array(forces)

    return figures, figures(paper_design)


@pytest.mark.parametrize("which", CONTINUITY)
def test_a_1e8_edit_of_any_value_leaves_the_study_where_it_was(paper_design, study_figures, which):
    """The figure a result must be (issue: 0.2 percentage points on Table 2's cuts, 1 % on
    the forces); a closed form gives round-off, checked here at 1e-4 of each."""
    figures, (cuts0, forces0) = study_figures
    v = physical_parameters(paper_design)[which][0]
    for sign in (1, -1):
        cuts, forces = figures(with_parameters(paper_design, {which: v * (1 + sign * 1e-8)}))
        assert np.abs(cuts - cuts0).max() <= 0.2 and np.abs(cuts - cuts0).max() <= 1e-4
        assert np.abs(forces / forces0 - 1).max() <= 1e-2
        assert np.abs(forces / forces0 - 1).max() <= 1e-4, (which, sign, forces / forces0)


def test_a_cache_that_saw_other_designs_gives_the_cold_result(paper_design, paper_solve):
    """What the dashboard shows for a design does not depend on how the engineer got there."""
    cache = RedefinitionCache()
    for f in (0.99, 1.01, 1.05):
        solve(with_parameters(paper_design, {"kx": 1.8e5 * f}), cache=cache)
    again = solve(paper_design, cache=cache)
    assert not again.redefinition.cached
    np.testing.assert_array_equal(again.redefinition.S_tilde, paper_solve.redefinition.S_tilde)
    np.testing.assert_array_equal(again.inversion.f, paper_solve.inversion.f)
    hit = solve(paper_design, cache=cache)
    assert hit.redefinition.cached
    np.testing.assert_array_equal(hit.inversion.f, paper_solve.inversion.f)


def test_modes_none_and_manual_and_an_unset_bound(paper_design, paper_solve):
    args = _inputs(paper_design)
    rd = paper_design.redefinition
    none = output_redefinition(*args, replace(rd, mode="none"))
    assert not none.success and "singular" in none.message
    St = paper_solve.redefinition.S_tilde
    manual = output_redefinition(*args, replace(rd, mode="manual", matrix=tuple(map(tuple, St))))
    assert manual.drive == "outputs" and "force gain" in manual.message
    np.testing.assert_array_equal(manual.S_tilde, St)
    with pytest.raises(ValueError, match="redefinition.max_pole"):
        output_redefinition(*args, replace(rd, max_pole=None))


def test_an_inadmissible_assignment_is_said_plainly(paper_design):
    args = _inputs(paper_design)
    rd = replace(paper_design.redefinition, sigma=1e5)  # below -1e5 and within |p| <= 5e4
    red = output_redefinition(*args, rd)
    assert not red.success
    assert red.message.startswith("zero assignment: no real w meets the pole limits")
    # the pipeline then names the fallback and why
    res = solve(replace(paper_design, redefinition=rd))
    assert res.redefinition.fallback and "collocated fallback" in res.redefinition.message


def test_a_damping_that_is_not_rayleigh_is_refused_by_name(paper_design):
    s, part, actual, *rest = _inputs(paper_design)
    C = s.C.copy()
    C[0, 0] *= 2
    s2 = replace(s, C=C)
    red = output_redefinition(s2, partition(s2), actual, *rest, paper_design.redefinition)
    assert not red.success and "Rayleigh damping" in red.message


def test_the_prediction_over_the_checks_harmonics_is_the_chains_own(paper_design):
    """Asked for more harmonics (``check_harmonics``), the redefinition predicts over them in
    the same steady state: its own prediction stays bit for bit, its steady motion and the
    check's RMS are the chain's at those harmonics."""
    from workbench.solver.inverse.frequency import harmonic_chain

    s, part, actual, omega, gains, _ = _inputs(paper_design)
    ref = Reference(paper_design.reference)
    rd = paper_design.redefinition
    K, n = 60, rd.harmonics + 1
    coeffs = ref.shape_coefficients(K)
    plain = output_redefinition(s, part, actual, omega, gains, coeffs[:n], rd)
    wide = output_redefinition(s, part, actual, omega, gains, coeffs, rd, check_harmonics=K)
    for f in ("predicted_error", "predicted_rms", "steady_s", "steady_z", "S_tilde"):
        assert np.array_equal(getattr(plain, f), getattr(wide, f)), f
    assert plain.check_rms is None and plain.check_harmonics is None and wide.check_harmonics == K
    for orders in (np.arange(n), np.arange(K + 1)):
        ch = harmonic_chain(
            s, part, actual, wide, omega, orders, ref.phasors(paper_design.outputs, orders)
        )
        if len(orders) == n:
            assert np.allclose(wide.steady_z, ch.z, rtol=1e-12, atol=0)
            assert np.array_equal(wide.steady_s, ch.s)
        else:
            assert np.allclose(wide.check_rms, ch.rms, rtol=1e-12, atol=0)
    # beyond the drive's harmonics the error is no longer round-off
    assert np.all(wide.check_rms > 1e3 * wide.predicted_rms)
    with pytest.raises(ValueError, match="shape_coefficients: 13 given, orders 0..60 needed"):
        output_redefinition(s, part, actual, omega, gains, coeffs[:n], rd, check_harmonics=K)
