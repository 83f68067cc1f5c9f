"""The dashboard's Robustness and Sweep tabs, built from stored run records (no browser)."""

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # see pyproject: `pytest -m "not slow"`

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def robustness_record(paper_design, paper_study):
    from workbench.distributed import nominal_drives, robustness
    from workbench.runs import make_record

    doc, records = robustness(
        nominal_drives(paper_design, study=paper_study), {"stiffness": 0.05}, samples=5, seed=9
    )
    doc.update(name="paper-feeder")
    return make_record("robustness", paper_design, (doc, records))


def test_robustness_tab_shows_both_designs_from_the_stored_arrays(robustness_record):
    from bokeh.models import Quad

    from workbench.app.distributions import DESIGN_COLOURS, robustness_tabs
    from workbench.format import eng

    summary, arrays = robustness_record.summary, robustness_record.arrays
    ((name, pane),) = robustness_tabs(summary, arrays)
    assert name == "Robustness"
    table = pane.objects[0].object
    q = summary["modified"]["metrics"]["max_e_yt"]
    assert eng(q["p95"], "m") in table and "most sensitive to" in table and "stiffness" not in table
    # figures in words with units, never the internal keys or raw SI
    assert ">max e_yt, last period<" in table and ">last_max_e_yt<" not in table
    assert f"{q['p95']:.3g}<" not in table and " µm<" in table
    hist = pane.objects[1].object  # max_e_yt: one histogram per design on shared bins
    assert hist.xaxis[0].axis_label == "max e_yt [µm]"
    quads = [r for r in hist.renderers if isinstance(r.glyph, Quad)]
    assert [r.glyph.fill_color for r in quads] == [
        DESIGN_COLOURS["original"],
        DESIGN_COLOURS["modified"],
    ]
    a, b = (r.data_source.data for r in quads)
    assert np.array_equal(a["left"], b["left"]) and sum(a["top"]) == sum(b["top"]) == 5
    col = list(summary["original"]["nominal"]).index("max_e_yt")
    v = arrays["original_figures"][:, col]
    # drawn in µm: the bins hold the stored figures [m] times 1e6
    assert a["left"][0] <= 1e6 * v.min() and 1e6 * v.max() <= a["right"][-1]
    assert 1e-6 * a["right"][-1] == pytest.approx(
        max(
            v.max(),
            summary["original"]["nominal"]["max_e_yt"],
            arrays["modified_figures"][:, col].max(),
            summary["modified"]["nominal"]["max_e_yt"],
        ),
        rel=1e-12,
    )


def test_the_dashboard_shows_a_stored_robustness_run_and_a_sweep(robustness_record):
    from workbench.app.dashboard import DashboardSession
    from workbench.runs import RunRecord

    d = DashboardSession(ROOT / "models" / "paper-feeder.toml", ROOT / "sessions")
    try:
        d.show("robustness", robustness_record)
        assert (
            "Robustness" in d.results.figures.plots._names
            and "Harmonics (Fig. 3b)" in d.results.figures.plots._names
        )
        sweep = {
            "name": "paper-feeder",
            "run": "solve",
            "method": "periodic",
            "vary": [{"name": "amplitude", "lo": 1e-3, "hi": 2e-3, "n": 2}],
            "points": [
                {
                    "index": i,
                    "values": {"amplitude": a},
                    "success": True,
                    "message": "",
                    "summary": {
                        "max_e_yt": 0.1 * a,
                        "max_e_eta": 0.2 * a,
                        "rms_e_eta": 0.05 * a,
                        "avg_rms_f": 1e7 * a,
                    },
                }
                for i, a in enumerate((1e-3, 2e-3))
            ],
        }
        d.show("sweep", RunRecord("sweep", summary=sweep))
        assert (
            d.results.figures.plots._names[0] == "Sweep"
            and "Robustness" in d.results.figures.plots._names
        )
        fig = d.results.figures.plots.objects[0].objects[0].object
        line = next(
            r
            for r in fig.renderers
            if hasattr(r.glyph, "line_dash") and r.glyph.__class__.__name__ == "Line"
        )
        # in the units of the axis labels: amplitude 1 and 2 mm, max e_yt 100 and 200 µm
        assert list(line.data_source.data["y"]) == pytest.approx([100.0, 200.0], rel=1e-12)
        assert list(line.data_source.data["x"]) == pytest.approx([1.0, 2.0], rel=1e-12)
        assert fig.xaxis[0].axis_label == "amplitude [mm]"
        assert fig.yaxis[0].axis_label == "max e_yt [µm]"
    finally:
        d.close()


def test_a_robustness_run_from_the_dashboard_goes_through_the_worker(tmp_path):
    from workbench.app.dashboard import DashboardSession

    d = DashboardSession(ROOT / "models" / "paper-feeder.toml", ROOT / "sessions")
    try:
        d.run_panel.rb_tolerances.value = "springs=5%"
        d.run_robustness()
        assert (
            "tolerance.springs: names no physical parameter or group" in d.run_panel.notice.object
            and d.runner.status != "running"
        )
        d.run_panel.rb_tolerances.value = "kx=2%, ka2=2%"
        d.run_panel.rb_samples.value = 3
        d.run_robustness()
        assert d.runner.kind == "robustness"
        import time

        for _ in range(3000):  # the page's timer: poll until the job ends
            d.poll()
            if d.runner.status != "running":
                break
            time.sleep(0.1)
        assert d.runner.status == "done", d.runner.message
        assert any("robustness: 3 done" in s["text"] for s in d.runner.steps)
        summary, arrays = (
            d.session_panel.pending[-1][0].summary,
            d.session_panel.pending[-1][0].arrays,
        )
        assert (
            summary["samples"] == 3
            and set(summary["tolerances"]) == {"kx", "ka2"}
            and arrays["deviations"].shape == (3, 2)
        )
        assert "Robustness" in d.results.figures.plots._names
        # saved from the page, the run keeps its settings and replays identically
        from workbench.sessions import load_session, replay

        d.session_panel.sessions_root = tmp_path
        d.session_panel.session_name.value = "rb-page"
        d.save()
        assert "Saved session rb-page" in d.run_panel.status.object, d.run_panel.status.object
        sess = load_session(tmp_path / "rb-page")
        assert sess.runs[0].settings["tolerances"] == {"kx": 0.02, "ka2": 0.02}
        (entry,) = replay(sess, recompute=True)
        assert entry["differences"] == []
    finally:
        d.close()


def test_a_sweep_from_the_dashboard_goes_through_the_worker():
    import time

    from workbench.app.dashboard import DashboardSession

    d = DashboardSession(ROOT / "models" / "paper-feeder.toml", ROOT / "sessions")
    try:
        d.run_panel.sw_vary.value = "amplitude=-1e-3:1e-3:2"
        d.run_sweep()
        assert (
            "reference.amplitude: must not be negative" in d.run_panel.notice.object
            and d.runner.status != "running"
        )
        d.run_panel.sw_vary.value = "amplitude=2.5e-3:5e-3:2"
        d.run_panel.solve_method.value = "periodic"
        d.run_sweep()
        for _ in range(3000):
            d.poll()
            if d.runner.status != "running":
                break
            time.sleep(0.1)
        assert d.runner.status == "done", d.runner.message
        summary = d.session_panel.pending[-1][0].summary
        a, b = (p["summary"]["max_e_yt"] for p in summary["points"])
        assert b == pytest.approx(2 * a, rel=1e-9) and summary["method"] == "periodic"
        assert d.results.figures.plots._names[0] == "Sweep"
    finally:
        d.close()
