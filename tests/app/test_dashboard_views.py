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
