"""Dashboard views built from run documents, without a browser."""

import pytest

from workbench.reports import solve_report

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


@pytest.fixture
def dash():
    from workbench.app.dashboard import DashboardSession

    d = DashboardSession(ROOT / "models" / "paper-feeder.toml", ROOT / "sessions")
    yield d
    d.close()


def test_a_solve_shows_its_errors_forces_and_floor(dash, paper_solve):
    doc = solve_report(paper_solve)
    html = dash._solve_html(doc)
    assert "y2 (imposed)" in html and "f1 [N]" in html and "max e yt" in html
    assert "non-minimum-phase floor" in html and f"{doc['nmp_floor']['rms']:.3g}" in html
    assert f"{doc['errors']['y3']['rms']:.3g}" in html


def test_a_tradeoff_runs_as_a_job_and_shows_its_table(dash, paper_design):
    """The trade-off through the entry point the worker and the sessions use, then its view."""
    from workbench.runs import execute

    seen = []
    status, message, timings, summary, arrays = execute(paper_design, "tradeoff", {"ratios": [None, 3.0]},
                                                        callback=lambda k, lam, cost, p: seen.append(lam))
    assert status == "ok" and seen == [0.5, 1.0] and arrays == {}
    free, bounded = summary["tradeoff"]
    assert bounded["floor_ratio"] <= 3.0 * (1 + 1e-6) < free["floor_ratio"]
    html = dash._tradeoff_html(summary["tradeoff"])
    assert "<td>none</td>" in html and "<td>x3</td>" in html
    assert f"{bounded['variation_pct']['last_max_e_yt']:+.1f}" in html


def test_a_study_with_the_optimal_forces_shows_both_tables(dash, paper_design):
    """The controls ask the worker for the optimal forces beside the causal chain; the Tables
    tab then shows the causal Table 2 and the optimal one, each with its own figures."""
    from workbench.runs import execute

    assert dash.run_settings("study") == {"methods": ["causal", "optimal"]}
    dash.study_optimal.value = False
    assert dash.run_settings("study") is None
    dash.solve_method.value = "optimal"
    assert dash.run_settings("solve") == {"method": "optimal"}
    record = execute(paper_design, "study", {"methods": ["causal", "optimal"]})
    summary = record[3]
    assert record[0] == "ok" and summary["optimal_table2"]
    dash.show("study", record)
    html = dash.table2.object
    assert html.count("<table class='t2'>") == 2 and "least-squares forces from rest" in html
    opt = {r["key"]: r for r in summary["optimal_table2"]}
    causal = {r["key"]: r for r in summary["table2"]}
    assert f"{opt['max_e_yt']['variation_pct']:+.1f}" in html and f"{causal['max_e_yt']['variation_pct']:+.1f}" in html
    # the optimal forces of both designs have their own figure tab
    arrays = record[4]
    assert arrays["optimal_original_f"].shape == arrays["original_f"].shape
    assert "Forces, optimal" in dash.plots._names
