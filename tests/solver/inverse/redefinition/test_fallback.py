"""The collocated fallback and the chain's steady state (solver/redefinition/fallback.py)."""

import numpy as np

from workbench.solver.inverse.frequency import harmonic_s
from workbench.solver.inverse.redefinition import (
    collocated_redefinition,
    drive_phasors,
    steady_chain,
)


def test_the_collocated_output_is_regular_stable_and_exact_in_steady_state(paper_solve):
    r = paper_solve
    ref = r.reference
    fb = collocated_redefinition(
        r.system,
        r.partition,
        r.output_map,
        ref.omega,
        ref.gains(r.design.outputs),
        ref.shape_coefficients(12),
        sigma=30.0,
        max_pole=5e4,
        harmonics=12,
        reason="a test",
    )
    assert fb.success and fb.drive == "motion" and fb.fallback == "a test"
    np.testing.assert_array_equal(fb.S_tilde, r.system.B.T)
    # Gamma~_U = 0: Eq. 9 is the structure held at its actuators, symmetric positive definite
    Mt = fb.internal.Mt
    np.testing.assert_allclose(Mt, Mt.T, atol=1e-12 * np.abs(Mt).max())
    assert np.linalg.eigvalsh(Mt).min() > 0 and fb.stabilized_poles.real.max() < 0
    gains = np.abs(ref.gains(r.design.outputs)).max()
    assert np.nanmax(np.abs(fb.predicted_error)) <= 1e-9 * gains


def test_the_drive_follows_z_star_up_to_its_harmonics_and_eta_des_beyond(paper_solve):
    r = paper_solve
    red = r.redefinition
    orders = np.arange(30)
    s = harmonic_s(r.reference.omega, orders)
    E = r.reference.phasors(r.design.outputs, orders)
    Et = drive_phasors(r.system, r.output_map, red, s, E)
    np.testing.assert_array_equal(Et[red.drive_harmonics + 1 :], E[red.drive_harmonics + 1 :])
    ch = steady_chain(r.system, r.partition, r.output_map, red, s, E)
    # up to the drive's harmonics the fictitious output reads S~ z*: the real output reads E
    np.testing.assert_allclose(
        ch.eta[1 : red.drive_harmonics + 1], E[1 : red.drive_harmonics + 1], atol=1e-12
    )
