"""The content hash: equal values hash equal, any change of a value or of the structure does not."""

from dataclasses import replace

import numpy as np

from workbench.solver.model.content import content_hash


def test_equal_designs_hash_equal_and_any_changed_value_does_not(paper_design):
    same = replace(paper_design)  # another object, the same content
    assert same is not paper_design and content_hash(same) == content_hash(paper_design)
    beam = replace(paper_design.beam, EI=paper_design.beam.EI * (1 + 1e-15))
    assert content_hash(paper_design.with_changes(beam=beam)) != content_hash(paper_design)
    ref = replace(paper_design.reference, desired={**paper_design.reference.desired, "y1": 0.0})
    assert content_hash(paper_design.with_changes(reference=ref)) != content_hash(paper_design)


def test_arrays_hash_by_dtype_shape_and_bytes_and_structures_do_not_collide():
    a = np.arange(6.0)
    assert content_hash(a) == content_hash(a.copy())
    assert content_hash(a) != content_hash(a.reshape(2, 3))
    assert content_hash(a) != content_hash(a.astype(np.float32))
    assert content_hash((1, 2)) != content_hash(((1,), 2))
    assert content_hash({"a": 1, "b": 2}) == content_hash({"b": 2, "a": 1})
    assert content_hash(0.1) != content_hash(0.1 + 2**-56)


def test_a_field_derived_at_construction_is_not_content():
    from dataclasses import dataclass, field

    @dataclass(frozen=True)
    class Rec:
        a: float
        derived: float = field(init=False, compare=False)

        def __post_init__(self):
            object.__setattr__(self, "derived", np.random.default_rng().random())

    assert content_hash(Rec(1.0)) == content_hash(Rec(1.0)) != content_hash(Rec(2.0))
