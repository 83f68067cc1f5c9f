"""The yardstick methods (solver/yardstick_methods.py): periodic, uniform and optimal forces run
through the same verification as the causal chain."""

from dataclasses import replace

import numpy as np
from numpy.testing import assert_allclose

from workbench.solver import assemble
from workbench.solver.yardsticks.periodic import periodic_inverse_forces


def test_yardstick_methods_run_through_the_same_verification(paper_design):
    from workbench.solver.pipeline.solving import solve

    for method in ("periodic", "uniform"):
        r = solve(paper_design, method=method)
        assert r.success and r.method == method and r.redefinition is None
        assert r.metrics.forces["f1"]["rms"] > 0 and r.steady["nonuniformity_rms"] > 0
        # the steady state is the frequency-domain one: exact on the imposed outputs for periodic
        if method == "periodic":
            assert max(r.steady["errors_rms"][o] for o in paper_design.outputs) < 1e-12
    u = solve(paper_design, method="uniform").steady["nonuniformity_rms"]
    p = solve(paper_design, method="periodic").steady["nonuniformity_rms"]
    assert u < p


def test_force_rms_bound_is_met(paper_design):
    from workbench.solver.pipeline.solving import solve

    free = solve(paper_design, method="uniform")
    bound = 0.5 * max(free.harmonic_forces.force_rms())
    d = replace(paper_design, yardsticks=replace(paper_design.yardsticks, force_rms_bound=bound))
    r = solve(d, method="uniform")
    assert max(r.harmonic_forces.force_rms()) <= bound * (1 + 1e-9)
    assert max(r.harmonic_forces.force_rms()) >= 0.99 * bound  # the smallest penalty that meets it
    assert r.steady["nonuniformity_rms"] > free.steady["nonuniformity_rms"]


def test_a_zero_mean_reference_needs_no_static_force(paper_design, paper_imposed):
    """The exact periodic inverse's order-0 forces vanish when the static part is free, and
    are the static forces of the imposed step otherwise (-163 / -124 / -163 N on the original:
    the statics K z0 = B f0, checked here against a direct static solve)."""
    system = assemble(paper_design)
    free = periodic_inverse_forces(system, paper_design, 10)
    assert np.all(free.f[0] == 0) and np.all(free.z[0] == 0)
    imp = periodic_inverse_forces(system, paper_imposed, 10)
    assert np.abs(imp.f[0]).max() > 100.0
    assert_allclose(
        system.K @ imp.z[0], system.B @ imp.f[0], atol=1e-9 * np.abs(system.B @ imp.f[0]).max()
    )
    # the vibration (orders >= 1) is the same whichever static choice
    assert_allclose(free.f[1:], imp.f[1:], rtol=1e-12, atol=1e-9)
