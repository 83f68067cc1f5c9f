"""The whole feeder: the checks across its records, and its modified copies."""

from dataclasses import replace

import pytest

from workbench.solver.model.schema import DesignError


def test_a_modification_adds_each_change_to_its_parameter(paper_design):
    d = paper_design
    p = [0.5 * (v.lower + v.upper) for v in d.dsm.variables]
    new = d.with_modification(p)
    for v, dv in zip(d.dsm.variables, p, strict=True):
        assert new.parameter_value(v) == pytest.approx(d.parameter_value(v) + dv, rel=1e-14)
    assert new.outputs == d.outputs and new.labels == d.labels
    with pytest.raises(DesignError, match=r"^p: expected"):
        d.with_modification(p[:-1])


def test_the_floor_ratio_copy_changes_only_the_dsm_bound(paper_design):
    new = paper_design.with_floor_ratio(2)
    assert new.dsm.max_floor_ratio == 2.0
    assert replace(new, dsm=paper_design.dsm) == paper_design


def test_outputs_are_one_per_actuator_and_name_coordinates(paper_design):
    with pytest.raises(DesignError, match=r"^outputs: needs as many outputs as actuators"):
        paper_design.with_changes(outputs=paper_design.outputs[:1])
    with pytest.raises(DesignError, match=r"'q9' names no coordinate"):
        paper_design.with_changes(outputs=("q9",) + paper_design.outputs[1:])


def test_nodal_masses_default_to_zero_at_every_node(paper_design):
    d = paper_design.with_changes(nodal_masses=())
    assert d.nodal_masses == (0.0,) * paper_design.beam.nodes
