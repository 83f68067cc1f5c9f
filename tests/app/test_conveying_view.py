"""The conveying figures in the dashboard (issue 19), read from the stored run documents."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_a_study_shows_its_conveying_rows_and_the_speed_along_the_tray(paper_study, paper_design):
    from workbench.app.dashboard import DashboardSession, conveying_tabs
    from workbench.runs import summarize_study

    record = summarize_study(paper_design, paper_study)
    summary = record[3]
    dash = DashboardSession(ROOT / "models" / "paper-feeder.toml", ROOT / "sessions")
    try:
        dash.show("study", record)
        html = dash.table2.object
        spread = next(r for r in summary["table2"] if r["key"] == "conveying_spread")
        assert "conveying speed spread [m/s]" in html and f"{spread['variation_pct']:+.1f}" in html
        names = list(dash.plots._names)
        assert "Conveying" in names
    finally:
        dash.close()
    docs = [("original", summary["original"], "original_"), ("modified", summary["modified"], "modified_")]
    (name, view), = conveying_tabs(docs, paper_design)
    fig = view.objects[0].object
    xs = [r.data_source.data["x"] for r in fig.renderers]
    ys = [list(r.data_source.data["y"]) for r in fig.renderers]
    assert list(xs[0]) == [0.0, 0.9, 1.8, 2.7, 3.6]  # the nodes along the 3.6 m tray
    c = summary["modified"]["conveying"]
    assert [c["nodes"][f"node{k}"]["speed"] for k in range(1, 6)] in ys  # both designs on the same axes
    assert "flight %" in view.objects[1].object
    assert conveying_tabs([("design", {"name": "x"}, "")], paper_design) == []  # an old run without the figures
