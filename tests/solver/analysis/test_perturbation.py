"""The plant's physical parameters by name and group, and the seeded deviations."""

import numpy as np
import pytest

from workbench.solver.analysis.perturbation import (
    expand_tolerances,
    physical_parameters,
    sample_deviations,
    with_parameters,
)
from workbench.solver.model.schema import DesignError


def test_parameters_by_name_and_group(paper_design):
    p = physical_parameters(paper_design)
    assert list(p)[:5] == ["EI", "rhoA", "kl", "kr", "kx"]
    assert (
        p["ka2"] == (4.6e5, "stiffness") and p["ma1"] == (23.0, "mass") and p["m3"] == (0.0, "mass")
    )
    assert p["alpha"] == (1e2, "damping") and p["beta"] == (1e-3, "damping")
    d = with_parameters(
        paper_design, {"kx": 2.0e5, "ka2": 5.0e5, "EI": 2.0e5, "m2": 1.5, "beta": 2e-3}
    )
    assert next(s for s in d.supports if s.name == "kx").stiffness == 2.0e5
    assert d.actuators[1].stiffness == 5.0e5 and d.actuators[0].stiffness == 4.6e5
    assert d.beam.EI == 2.0e5 and d.nodal_masses[1] == 1.5 and d.damping.beta == 2e-3
    with pytest.raises(DesignError, match="kz: names no physical parameter"):
        with_parameters(paper_design, {"kz": 1.0})
    # a group reaches its non-zero members only (a zero nodal mass stays zero anyway); a name
    # overrides its group
    t = expand_tolerances([paper_design], {"mass": 0.02, "ma2": 0.05})
    assert t == {"rhoA": 0.02, "ma1": 0.02, "ma2": 0.05, "ma3": 0.02}
    assert set(expand_tolerances([paper_design], {"stiffness": 0.05})) == {
        "EI",
        "kl",
        "kr",
        "kx",
        "ka1",
        "ka2",
        "ka3",
    }
    with pytest.raises(
        DesignError, match="tolerance.springs: names no physical parameter or group"
    ):
        expand_tolerances([paper_design], {"springs": 0.05})
    with pytest.raises(DesignError, match="tolerance.kx: must be a finite non-negative"):
        expand_tolerances([paper_design], {"kx": -0.01})


def test_deviations_depend_on_seed_and_sample_only(paper_design):
    a = sample_deviations(paper_design, {"kx": 0.05}, seed=7, index=3)
    b = sample_deviations(
        paper_design, expand_tolerances([paper_design], {"stiffness": 0.05}), seed=7, index=3
    )
    c = sample_deviations(paper_design, {"kx": 0.02}, seed=7, index=3)
    assert a["kx"] == b["kx"] and c["kx"] == pytest.approx(a["kx"] * 0.4, rel=1e-15)
    assert sample_deviations(paper_design, {"kx": 0.05}, seed=8, index=3)["kx"] != a["kx"]
    assert sample_deviations(paper_design, {"kx": 0.05}, seed=7, index=4)["kx"] != a["kx"]
    u = [
        sample_deviations(paper_design, {"kl": 0.1}, seed=1, index=i, distribution="uniform")["kl"]
        for i in range(200)
    ]
    assert max(np.abs(u)) <= 0.1 and max(np.abs(u)) > 0.09  # a half-width
    n = np.array(
        [sample_deviations(paper_design, {"kl": 0.1}, seed=1, index=i)["kl"] for i in range(400)]
    )
    assert abs(n.std() - 0.1) < 0.015 and abs(n.mean()) < 0.015  # a standard deviation
