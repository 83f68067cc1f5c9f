"""The causal chain (solver/causal.py): output redefinition (Eqs. 8-9), causal inversion and
their refusals."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import min_phase_design

from workbench.solver.pipeline.solving import solve

PAPER_RMS = {"y2": 2.51e-5, "y4": 9.76e-5, "xt": 1.26e-4}


def test_stabilized_poles_meet_the_settings(paper_solve):
    rd = paper_solve.redefinition
    st = paper_solve.design.redefinition
    p = rd.stabilized_poles
    assert rd.success and rd.internal.regular
    assert p.real.max() <= -st.sigma
    assert np.abs(p).max() <= st.max_pole
    # exactly one exact pole was unstable; every stable exact pole has a spillover entry
    assert np.sum(rd.exact_poles.real > 0) == 1
    assert len(rd.spillover) == np.sum(rd.exact_poles.real < 0)


def test_minimum_phase_exact_inverse_tracks_to_discretization_precision(paper_design):
    errs = []
    for ts in (1e-5, 5e-6):
        r = solve(min_phase_design(paper_design, ts=ts))
        assert r.success and r.redefinition.mode == "none", r.message
        assert np.allclose(r.redefinition.S_tilde, r.output_map.S)
        errs.append(max(r.metrics.errors[o]["max"] for o in r.design.outputs))
    amplitude = 5e-3
    assert errs[0] < 1e-5 * amplitude
    # the only error left is the discretization's: it falls at least as h^2
    assert errs[1] < errs[0] / 3.5


def test_a_redefinition_that_misses_the_margin_is_reported(paper_design):
    S = np.zeros((3, 14))
    for i, j in enumerate((2, 6, 10)):
        S[i, j] = 1.0
        S[i, 11 + i] = 0.03  # regular, but leaves a pole in the right half plane
    d = replace(
        paper_design,
        redefinition=replace(paper_design.redefinition, mode="manual", matrix=tuple(map(tuple, S))),
    )
    r = solve(d)
    assert not r.success and "does not reach the margin" in r.message
    assert r.inversion is None and r.redefinition.internal.max_real > 0


def test_a_step_too_long_for_rk4_is_refused(paper_design):
    r = solve(min_phase_design(paper_design, ts=2e-4))
    assert not r.success and "simulation.ts" in r.message and "too long" in r.message
    assert r.inversion is None


def test_exact_inversion_is_refused_when_the_internal_dynamics_is_singular(paper_design):
    r = solve(replace(paper_design, redefinition=replace(paper_design.redefinition, mode="none")))
    assert not r.success and "singular" in r.message


def test_the_verifications_alternatives_run_side_by_side_with_the_same_outcome(paper_design):
    """A run that misses ``run_tolerance`` (here set below what any drive from rest reaches)
    sends the verification to its alternatives (``_judge``: the assigned output over every
    harmonic, the collocated one): with ``spawn`` those after the first are verified in a
    forked helper beside it, and the outcome is the sequential one bit for bit (map, message,
    forces, motion)."""
    from workbench.forking import fork_spawn

    d = replace(paper_design, redefinition=replace(paper_design.redefinition, run_tolerance=1e-9))
    names = []

    def spawn(fn, *args):
        names.append(fn.__name__)
        return fork_spawn(fn, *args)

    seq, par = solve(d), solve(d, spawn=spawn)
    assert "verified" in names  # the judge's alternatives went through the helper
    assert seq.success, seq.message
    assert seq.redefinition.message == par.redefinition.message
    assert seq.redefinition.S_tilde.tobytes() == par.redefinition.S_tilde.tobytes()
    assert seq.inversion.f.tobytes() == par.inversion.f.tobytes()
    assert seq.simulation.z.tobytes() == par.simulation.z.tobytes()


def test_a_reused_redefinition_gets_the_steady_motion_of_the_design_solved(paper_solve):
    """The figures read the redefinition's steady motion; a redefinition given to the solve
    (here the unedited design's, with an actuator 1 % stiffer) gets this design's chain."""
    from workbench.solver.inverse.frequency import harmonic_chain

    d = paper_solve.design
    acts = list(d.actuators)
    acts[1] = replace(acts[1], stiffness=acts[1].stiffness * 1.01)
    edited = replace(d, actuators=tuple(acts))
    red = paper_solve.redefinition
    r = solve(edited, redefinition=red)
    orders = np.asarray(red.orders)
    ch = harmonic_chain(
        r.system,
        r.partition,
        r.output_map,
        red,
        r.reference.omega,
        orders,
        r.reference.phasors(d.outputs, orders),
    )
    assert r.success and np.array_equal(r.redefinition.steady_s, red.steady_s)
    assert np.allclose(r.redefinition.steady_z, ch.z, rtol=1e-12, atol=0)
    assert not np.allclose(r.redefinition.steady_z, red.steady_z, rtol=1e-6, atol=0)
    # the same design given its own redefinition: the same figures as its cold solve
    again = solve(d, redefinition=red)
    assert np.allclose(again.redefinition.steady_z, red.steady_z, rtol=1e-12, atol=0)
    for lab, v in paper_solve.last_period.items():
        for k, x in v.items():
            assert again.last_period[lab][k] == pytest.approx(x, rel=1e-9, abs=1e-15), (lab, k)
    for block, want_block in paper_solve.steady.items():
        if isinstance(want_block, dict):
            for lab, x in want_block.items():
                assert again.steady[block][lab] == pytest.approx(x, rel=1e-9, abs=1e-15)
