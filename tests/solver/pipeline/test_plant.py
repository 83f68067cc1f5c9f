"""The plant built once: each field it derives at construction against the direct computation."""

import numpy as np

from workbench.solver.inverse.internal import internal_dynamics, transmission_zeros
from workbench.solver.pipeline.plant import Plant


def test_the_plant_fields_are_the_direct_computations(paper_solve):
    r = paper_solve
    d, s, ref = r.design, r.system, r.reference
    p = Plant(design=d, system=s, ref=ref, part=r.partition, actual=r.output_map)
    t = np.arange(d.simulation.steps + 1) * d.simulation.ts
    assert np.array_equal(p.t, t) and p.t[-1] > 0.29
    assert p.out_idx == [s.labels.index(o) for o in d.outputs]
    assert np.array_equal(p.eta_des, ref.desired(d.outputs, t)[0].T)
    assert np.array_equal(p.gains, ref.gains(d.outputs))
    orders = np.arange(len(p.E))
    assert len(p.E) > d.redefinition.harmonics
    assert np.array_equal(p.E, ref.phasors(d.outputs, orders))
    assert np.array_equal(p.exact.poles, internal_dynamics(r.partition, r.output_map).poles)
    assert np.array_equal(p.zeros, r.transmission_zeros)
    assert np.array_equal(p.zeros, transmission_zeros(s, r.output_map.S))
    A, _ = s.state_space()
    assert p.fastest == float(np.abs(np.linalg.eigvals(A)).max()) > 1e3
    assert {"y1", "phi1", *d.outputs, *d.interest} <= set(p.samples.labels)


def test_the_plants_floor_from_its_own_samples_is_the_direct_floor(paper_solve):
    from dataclasses import replace

    from workbench.solver import Reference, assemble
    from workbench.solver.inverse.partition import partition_outputs
    from workbench.solver.yardsticks.limits import design_floor

    for periods in (3.0, 0.0):  # with the soft start's window, and without one
        d = paper_solve.design
        d = replace(d, reference=replace(d.reference, soft_start_periods=periods))
        s = assemble(d)
        part, actual = partition_outputs(s, s.selection(d.outputs))
        p = Plant(design=d, system=s, ref=Reference(d.reference), part=part, actual=actual)
        direct = design_floor(s, d)
        assert p.floor.rms == direct.rms > 0 and p.floor.energy == direct.energy
        assert p.samples.shape_samples is not None
