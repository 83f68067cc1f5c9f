"""The DSM problem: its residual against the modified undamped system, its Jacobian, Omega."""

import numpy as np

from workbench.solver import assemble
from workbench.solver.dsm.modification import structural_modification
from workbench.solver.dsm.problem import dsm_problem


def test_residual_is_the_unactuated_rows_of_the_modified_undamped_system(paper_design):
    """Eq. 17 against a direct assembly of the modified design (no Delta-matrix algebra)."""
    prob = dsm_problem(paper_design)
    rng = np.random.default_rng(2)
    p = prob.lower + rng.random(prob.n_p) * (prob.upper - prob.lower)
    zf = rng.normal(size=(len(prob.orders), len(prob.free))) * 1e-3
    x = np.concatenate([p, zf.ravel()])
    s = assemble(paper_design.with_modification(p))
    from workbench.solver.inverse.partition import partition

    QU = partition(s).Q[:, 3:]
    r, _ = prob.residual(x, 1.0)
    direct = []
    for k, w in enumerate(prob.w):
        z = prob.zs[k].copy()
        z[prob.free] = zf[k]
        direct.append(np.sqrt(prob.Omega[k]) * QU.T @ (s.K - w * w * s.M) @ z)
    direct.append(prob.Lambda * p)
    np.testing.assert_allclose(r, np.concatenate(direct), rtol=1e-9, atol=1e-9 * np.abs(r).max())


def test_jacobian_matches_finite_differences(paper_design):
    prob = dsm_problem(paper_design)
    rng = np.random.default_rng(3)
    x = np.concatenate(
        [
            prob.lower + rng.random(prob.n_p) * (prob.upper - prob.lower),
            rng.normal(size=prob.n_f) * 1e-3,
        ]
    )
    for lam in (0.0, 0.4, 1.0):
        r, J = prob.residual(x, lam)
        dx = rng.normal(size=x.size) * prob.scale() * 1e-7
        fd = (prob.residual(x + dx, lam)[0] - prob.residual(x - dx, lam)[0]) / 2
        np.testing.assert_allclose(J @ dx, fd, rtol=1e-6, atol=1e-8 * np.abs(fd).max())


# ---------------------------------------------------------------- floor-constrained DSM
def test_a_model_file_without_omega_gets_weights_from_its_own_reference(tmp_path):
    """No [dsm] omega: one weight per dominant harmonic of the feeder's own reference,
    Omega_k = 1e5 (k_1/k)^4 (the inertia-dominated residual grows as (k w)^2); with four
    harmonics the DSM runs, where the paper's three weights would be refused."""
    import re
    from pathlib import Path

    from workbench.modelfile import dumps_model, loads_model
    from workbench.solver.dsm.problem import default_omega
    from workbench.solver.model.reference import Reference

    text = (Path(__file__).resolve().parents[3] / "models" / "paper-feeder.toml").read_text()
    text = re.sub(r"omega = \[.*\].*\n", "", text).replace(
        "count = 3             # N_H", "count = 4             # N_H"
    )
    d = loads_model(text, "m.toml")
    orders = Reference(d.reference).dominant_orders()
    assert len(orders) == 4 and len(d.dsm.omega) == 4
    np.testing.assert_allclose(
        d.dsm.omega, [1e5 * (orders[0] / k) ** 4 for k in orders], rtol=1e-15
    )
    assert d.dsm.omega == default_omega(d.reference)
    res = structural_modification(d)
    assert res.converged and res.cost_final < res.cost_initial
    assert loads_model(dumps_model(d), "rt.toml") == d
