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
