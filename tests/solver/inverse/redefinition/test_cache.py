"""Redefinitions by content (solver/redefinition/cache.py): the key follows the content, a hit
is the computed result, the DSM selections are kept beside them."""

from dataclasses import replace

import numpy as np

from workbench.solver.inverse.redefinition import RedefinitionCache, redefinition_key
from workbench.solver.model.assembly import assemble


def test_the_key_follows_the_content(paper_design):
    s = assemble(paper_design)
    S = s.selection(paper_design.outputs)
    args = (1.0, np.ones(3), np.ones(4), {"sigma": 30.0})
    k = redefinition_key(s, S, *args)
    assert k == redefinition_key(assemble(replace(paper_design)), S.copy(), *args)
    edited = replace(paper_design, beam=replace(paper_design.beam, EI=193000.0 * (1 + 1e-12)))
    assert k != redefinition_key(assemble(edited), S, *args)
    assert k != redefinition_key(s, S, *args[:3], {"sigma": 30.000001})
    assert k != redefinition_key(s, S, 1.0 + 1e-15, *args[1:])


def test_the_least_recently_used_entry_goes_first():
    c = RedefinitionCache(size=2)
    for k in "abc":
        c.put(k, k)
    assert c.keys() == ["b", "c"] and c.get("a") is None and c.get("b") == "b"
    c.put("d", "d")
    assert c.keys() == ["b", "d"] and (c.hits, c.misses) == (1, 1)
    for i in range(20):
        c.put_selection(str(i), i)
    assert len(c.modifications) == RedefinitionCache.SELECTIONS and c.get_selection("19") == 19
