"""The redefinition's record and the integrator's pole bound (solver/redefinition/result.py)."""

import numpy as np
import pytest

from workbench.solver.inverse.redefinition.result import (
    POLE_SAFETY,
    RK4_REAL_LIMIT,
    integrator_pole_bound,
    spillover,
)


def test_the_bound_follows_the_step_and_the_integrator():
    assert integrator_pole_bound(1e-5) == pytest.approx(POLE_SAFETY * RK4_REAL_LIMIT / 1e-5)
    assert integrator_pole_bound(5e-6) == pytest.approx(2 * integrator_pole_bound(1e-5))
    assert integrator_pole_bound(1e-5, "exact", 1e7) == pytest.approx(1.01e7)
    assert integrator_pole_bound(1e-5, "exact", 1.0) == pytest.approx(2 * np.pi / 1e-5)
    with pytest.raises(ValueError, match="simulation.ts"):
        integrator_pole_bound(0.0)
    with pytest.raises(ValueError, match="simulation.integrator"):
        integrator_pole_bound(1e-5, "euler")


def test_spillover_pairs_each_stable_exact_pole_with_its_nearest():
    exact = np.array([76.9, -100.0, -50 + 20j])
    stab = np.array([-101.0, -49 + 20j, -56.0])
    sp = spillover(exact, stab)
    assert [s["exact"] for s in sp] == [-100.0, -50 + 20j]  # the unstable one is not a spill
    assert sp[0]["stabilized"] == -101.0 and sp[0]["relative_shift"] == pytest.approx(0.01)
    assert sp[1]["relative_shift"] == pytest.approx(1 / abs(-50 + 20j))
