"""The study's tables: Table 1 against the design and its change, Table 2 against the runs."""

import numpy as np
import pytest

from workbench.solver.dsm.tables import table1, table2


def test_table1_is_each_variable_before_and_after_the_change(paper_study, paper_design):
    rows = table1(paper_design, paper_study.dsm)
    assert [r["name"] for r in rows] == [v.name for v in paper_design.dsm.variables]
    for r, v, p in zip(rows, paper_design.dsm.variables, paper_study.dsm.p, strict=True):
        base = paper_design.parameter_value(v)
        assert r["original"] == base and r["change"] == float(p)
        assert r["modified"] == pytest.approx(base + float(p), rel=1e-15)
        assert r["lower"] <= r["modified"] <= r["upper"]


def test_table2_rows_are_the_two_runs_figures_and_their_variation(paper_study):
    rows = table2(paper_study.original, paper_study.modified, published={})
    assert rows == table2(paper_study.original, paper_study.modified, published={})
    by_key = {r["key"]: r for r in rows}
    o, m = paper_study.original.metrics, paper_study.modified.metrics
    # the rows read each run's own figures: an imposed output's error, a force, the maxima
    assert by_key["rms_y2"]["original"] == o.errors["y2"]["rms"]
    assert by_key["max_y2"]["modified"] == m.errors["y2"]["max"]
    assert by_key["max_e_yt"]["original"] == o.summary["max_e_yt"]
    assert by_key["avg_rms_f"]["modified"] == m.average_force_rms
    for r in rows:
        assert r["paper_original"] is None
        if r["original"]:
            want = 100.0 * (r["modified"] / r["original"] - 1.0)
            assert r["variation_pct"] == pytest.approx(want, rel=1e-12, abs=1e-12)
    assert np.isfinite([r["original"] for r in rows]).all()
