"""Two runs side by side, read from their stored results (no browser)."""

import copy
from pathlib import Path

import pytest

from workbench.app.compare_view import compare_html, figures_of
from workbench.format import eng

ROOT = Path(__file__).resolve().parents[2]


def test_the_difference_column_is_b_minus_a_and_round_off_is_zero():
    a = [("Table 2, modified", "max e_yt RMS", "m", 4.0e-4), ("g", "same", "m", 1.0)]
    b = [("Table 2, modified", "max e_yt RMS", "m", 3.0e-4), ("g", "same", "m", 1.0 + 1e-13)]
    html = compare_html("run-0001 study", a, "unsaved 1 study", b)
    row = html.split("max e_yt RMS")[1].split("</tr>")[0]
    assert f"<td>{eng(-1.0e-4, 'm')}</td>" in row and "-25.0 %" in row
    same = html.split(">same<")[1].split("</tr>")[0]
    assert "<td>0 m</td>" in same and "+0.0 %" in same
    assert html.count("cmp-group") == 2  # one heading per group


@pytest.mark.slow
def test_a_session_run_against_an_edited_copy_of_it_on_the_page(tmp_path):
    from workbench.app.dashboard import DashboardSession

    d = DashboardSession(
        ROOT / "models" / "paper-feeder.toml", tmp_path, shipped_root=ROOT / "sessions"
    )
    try:
        d.layout()
        d.session_panel.open_select.value = (str(ROOT / "sessions"), "paper-study")
        d.open()
        ((kind, rec, text),) = d.session_panel.runs().values()
        assert kind == "study"
        # a second run on the page: the same study with one stored figure changed
        other = copy.deepcopy(rec)
        row = next(r for r in other.summary["table2"] if r["key"] == "max_e_yt")
        row["modified"] *= 0.5
        d._finished("study", other, text)
        assert d.compare.a.value == "run-0001 study" and d.compare.b.value == "unsaved 1 study"
        d.compare.compare()
        html = d.compare.table.object
        want = eng(row["modified"] - 2 * row["modified"], row["unit"])
        modified = html.split("Table 2, modified")[1]
        assert f"<td>{want}</td><td>-50.0 %</td>" in modified.split("max e_yt RMS")[1]
        # every other figure of Table 2 and Table 1 is the same in both: a difference of 0
        rows = figures_of("study", rec.summary, d.base)
        nonzero = [v for _, _, _, v in rows if v]  # a change of a zero has no share: "-"
        assert html.count("<td>+0.0 %</td>") == len(nonzero) - 1
        assert html.count("<td>-</td>") == len(rows) - len(nonzero)
        # the figures: both runs' forces, an actuator per subplot, and the RMS histories
        view = d.compare.figures.objects[0]
        forces = view.objects[0].objects[1].object
        assert {r.name for r in forces.renderers} == {
            f"f1 {t} {w}" for t in "AB" for w in ("original", "modified")
        }
        # a solve lines up with a study's original design (the design as edited)
        from workbench.runs import RunRecord

        solve = RunRecord("solve", summary=copy.deepcopy(rec.summary["original"]))
        d._finished("solve", solve, text)
        d.compare.a.value, d.compare.b.value = "run-0001 study", "unsaved 2 solve"
        d.compare.compare()
        html = d.compare.table.object
        original = html.split("errors, original")[1].split("cmp-group")[0]
        assert original.count("<td>+0.0 %</td>") > 10
        assert original.count("<td>+0.0 %</td>") == sum(
            1 for g, _, _, v in rows if g == "errors, original" and v
        )
        assert d.main_tabs._names.index("Compare runs") > d.main_tabs._names.index("Figures")
    finally:
        d.close()
