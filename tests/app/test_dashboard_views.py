"""Dashboard views built from run documents, without a browser."""

import numpy as np
import pytest

from workbench.app.tables import solve_html, table1_html
from workbench.app.tradeoff_view import tradeoff_html
from workbench.reports import solve_report

pytestmark = pytest.mark.slow  # see pyproject: `pytest -m "not slow"`

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


@pytest.fixture
def dash():
    from workbench.app.dashboard import DashboardSession

    d = DashboardSession(ROOT / "models" / "paper-feeder.toml", ROOT / "sessions")
    yield d
    d.close()


def test_a_solve_shows_its_errors_forces_and_floor(dash, paper_solve):
    doc = solve_report(paper_solve)
    html = solve_html(doc)
    from workbench.format import eng

    assert "e_y2 (imposed)" in html and "<td>f1</td>" in html and "max e_yt" in html
    assert "non-minimum-phase floor" in html and eng(doc["nmp_floor"]["rms"], "m") in html
    assert f"<td>{eng(doc['errors']['y3']['rms'], 'm')}</td>" in html
    # engineering notation with units: 3 significant figures, an SI prefix
    rms = doc["errors"]["y3"]["rms"]
    text = eng(rms, "m")
    value, unit = text.split()
    assert unit in ("m", "mm", "µm", "nm") and len(value.replace(".", "").lstrip("0")) == 3
    np.testing.assert_allclose(
        float(value) * {"m": 1, "mm": 1e-3, "µm": 1e-6, "nm": 1e-9}[unit], rms, rtol=5e-3
    )


def test_a_tradeoff_runs_as_a_job_and_shows_its_table(dash, paper_design):
    """The trade-off through the entry point the worker and the sessions use, then its view."""
    from workbench.runs import execute

    seen = []
    rec = execute(
        paper_design,
        "tradeoff",
        {"ratios": [None, 3.0]},
        callback=lambda k, lam, cost, p: seen.append(lam),
    )
    summary, arrays = rec.summary, rec.arrays
    assert (
        rec.ok and rec.settings == {"ratios": [None, 3.0]} and seen == [0.5, 1.0] and arrays == {}
    )
    free, bounded = summary["tradeoff"]
    assert bounded["floor_ratio"] <= 3.0 * (1 + 1e-6) < free["floor_ratio"]
    html = tradeoff_html(summary["tradeoff"])
    assert "<td>none</td>" in html and "<td>x3</td>" in html
    assert f"{bounded['variation_pct']['last_max_e_yt']:+.1f} %" in html


def test_bounds_that_do_not_bind_are_named_and_their_points_share_one_label():
    """Issue 31, item 6: bounds above the DSM's own floor repeat the unbounded row: the table
    says they are inactive, and the curve labels the coincident points once, not on top of
    each other."""
    from workbench.app.tradeoff_view import inactive, tradeoff_plot

    keys = ("max_e_yt", "max_e_yni", "max_e_phi", "last_max_e_yt", "last_max_e_yni")
    free = {k: -40.0 for k in keys + ("last_max_e_phi",)}
    row = lambda bound, floor, var, rms: {  # noqa: E731
        "success": True,
        "max_floor_ratio": bound,
        "floor_ratio": floor,
        "variation_pct": var,
        "imposed_rms": {"xt": rms, "yt": rms},
    }
    rows = [
        row(None, 1.4, free, 2e-6),
        row(4.0, 1.4, dict(free), 2e-6),
        row(3.0, 1.4, dict(free), 2e-6),
        row(1.2, 1.2, {**free, "last_max_e_yt": -30.0, "max_e_yt": -31.0}, 1e-6),
    ]
    assert inactive(rows) == ["x4", "x3"]
    html = tradeoff_html(rows)
    assert "x4 (inactive)" in html and "x3 (inactive)" in html and "x1.2 (inactive)" not in html
    assert "Inactive: x4, x3." in html
    # a design without a floor (0: its imposed outputs can be tracked exactly) has no ratio
    # for a bound to hold; every bound is then inactive, and the table says there is no floor
    from workbench.format import times
    from workbench.solver.dsm.study import _ratio

    assert (_ratio(0.0, 0.0), _ratio(2.0, 1.0), times(None), times(1.416)) == (
        None,
        2.0,
        "no floor",
        "x1.42",
    )
    flat = [{**r, "floor_ratio": None} for r in rows]
    assert inactive(flat) == ["x4", "x3", "x1.2"] and "<td>no floor</td>" in tradeoff_html(flat)
    plot = tradeoff_plot(rows).object
    labels = [r.source.data["label"] for r in plot.center if hasattr(r, "source")]
    assert labels and all(sorted(lab) == ["", "", "none, x4, x3", "x1.2"] for lab in labels)


def test_a_study_with_the_optimal_forces_shows_both_tables(dash, paper_design):
    """The controls ask the worker for the optimal forces beside the causal chain; the Tables
    tab then shows the causal Table 2 and the optimal one, each with its own figures."""
    from workbench.runs import execute

    assert dash.run_panel.run_settings("study") == {"methods": ["causal", "optimal"]}
    dash.run_panel.study_optimal.value = False
    assert dash.run_panel.run_settings("study") is None
    dash.run_panel.solve_method.value = "optimal"
    assert dash.run_panel.run_settings("solve") == {"method": "optimal"}
    record = execute(paper_design, "study", {"methods": ["causal", "optimal"]})
    summary = record.summary
    assert record.ok and summary["optimal_table2"]
    dash.show("study", record)
    html = dash.results.table2.object
    assert html.count("<table class='t2'>") == 2 and "least-squares forces from rest" in html
    opt = {r["key"]: r for r in summary["optimal_table2"]}
    causal = {r["key"]: r for r in summary["table2"]}
    assert (
        f"{opt['max_e_yt']['variation_pct']:+.1f}" in html
        and f"{causal['max_e_yt']['variation_pct']:+.1f}" in html
    )
    # the optimal forces of both designs have their own figure tab
    arrays = record.arrays
    assert arrays["optimal_original_f"].shape == arrays["original_f"].shape
    assert "Forces, optimal" in dash.results.figures.plots._names
    # the Export forces tab: the modified design's last period at 7 kHz, from the run on show
    assert dash.outputs.export_design.value == "modified" and not dash.outputs.export_btn.disabled
    dash.outputs.export_rate.value = 7000.0
    text = dash.outputs._export_csv().getvalue().splitlines()
    assert text[0] == "t [s],f1 [N],f2 [N],f3 [N]" and len(text) == 201
    # from the last period stored at the run's own step (runs.SERIES_KEYS: period_t, period_f)
    t, f = arrays["modified_period_t"], np.asarray(arrays["modified_period_f"], float)
    assert np.diff(t).max() < 1.1e-5 and t[-1] == arrays["modified_t"][-1]
    row = [float(x) for x in text[1].split(",")]
    np.testing.assert_allclose(
        row[1:], [np.interp(t[-1] - 1 / 35, t, f[:, i]) for i in range(3)], rtol=1e-7
    )


def test_numbers_read_as_an_engineer_writes_them():
    from workbench.format import eng, snap

    assert eng(1.71e-05, "m") == "17.1 µm"
    assert eng(4.7e-20, "kg") == "0 kg"  # round-off, not a mass
    assert (eng(7.034e-3, "kg", 4), eng(4e-5, "kg"), eng(0.5, "kg")) == (
        "7.034 g",
        "40.0 mg",
        "0.500 kg",
    )
    assert eng(540000.0, "N/m") == "540 kN/m"
    assert eng(999.7, "m") == "1.00 km"  # rounding carries to the next prefix
    assert eng(0.0806, "deg") == "0.0806 deg" and eng(-36.68, "%") == "-36.7 %"
    assert eng(1e5) == "100e3"
    assert snap(18.0 + 1e-12, 18.0, 28.0) == 18.0 and snap(18.5, 18.0, 28.0) == 18.5
    from workbench.format import noise_free

    assert noise_free([0.0377, 4.3e-12, 0.027]) == [0.0377, 0.0, 0.027]
    assert noise_free([1e-3, 2e-12]) == [1e-3, 2e-12]  # 2e-9 of the largest: a value


def test_round_off_reads_as_zero_on_the_page(dash, paper_solve, paper_study, paper_design):
    """A symmetric tray's phi3 error (1e-12 deg) and a DSM optimum 1e-7 of the bound span
    from its bound (a nodal mass at 9e-7 kg) print as 0, not as noise."""
    doc = solve_report(paper_solve)
    assert 0 < doc["errors"]["phi3"]["rms"] < 1e-9 * doc["errors"]["phi1"]["rms"]
    html = solve_html(doc)
    assert "<td>e_phi3</td><td>0 deg</td><td>0 deg</td>" in html
    from workbench.reports import dsm_report

    params = dsm_report(paper_design, paper_study.dsm)["parameters"]
    tiny = [n for n, r in params.items() if 0 < abs(r["modified"] - r["lower"]) < 1e-6 * 3]
    assert tiny, "no parameter within round-off of its bound: nothing tested"
    html = table1_html(params, paper_design)
    for n in tiny:
        row = html.split(f"<tr><td>{n}</td>")[1].split("</tr>")[0]
        assert "e-9" not in row and "e-6" not in row and ">0 kg" in row, row


def test_forces_resampled_for_a_drive(paper_solve):
    """One steady period and the whole run at a chosen rate, against the simulation grid."""
    from workbench.drive import forces_csv, resample_forces

    t, f = paper_solve.simulation.t, paper_solve.inversion.f
    period = 1.0 / paper_solve.design.reference.frequency_hz
    tk, fk = resample_forces(t, f, 14000.0, "period", period)
    assert len(tk) == 400 and fk.shape == (400, f.shape[1])  # 14 kHz x 1/35 s, whole
    # the period's samples carry the last period's force RMS (computed on the simulation grid)
    last = t >= t[-1] - period
    np.testing.assert_allclose(
        np.sqrt(np.mean(fk**2, axis=0)),
        np.sqrt(np.mean(np.asarray(f)[last] ** 2, axis=0)),
        rtol=5e-3,
    )
    np.testing.assert_allclose(tk[1] - tk[0], 1 / 14000.0) and np.testing.assert_allclose(
        tk[0], 0.0
    )
    tr, fr = resample_forces(t, f, 1000.0, "run")
    assert len(tr) == int(round(t[-1] * 1000)) + 1
    np.testing.assert_allclose(
        fr[::10], np.asarray(f)[::1000][: len(fr[::10])], rtol=0, atol=1e-6 * np.abs(f).max()
    )
    text = forces_csv(tk, fk, ["f1", "f2", "f3"])
    lines = text.splitlines()
    assert lines[0] == "t [s],f1 [N],f2 [N],f3 [N]" and len(lines) == 401
    with pytest.raises(ValueError, match="rate"):
        resample_forces(t, f, -1.0, "period", period)


def test_opening_a_session_shows_every_saved_input(tmp_path):
    """Headless twin of the browser test: the widgets that are not pn.Param's follow the load."""
    from workbench.app.dashboard import DashboardSession
    from workbench.app.state import SIDEBAR
    from workbench.modelfile import loads_model
    from workbench.sessions import load_session

    a = DashboardSession(
        ROOT / "models" / "paper-feeder.toml", tmp_path, shipped_root=ROOT / "sessions"
    )
    try:
        names = [r["name"] for r in a.state.dsm_table]
        lo, hi, w = a.sidebar.table1_inputs[names.index("kx")]
        hi.value = 400000.0
        a.sidebar.table1_inputs[names.index("ma1")][2].value = 0.01
        a.sidebar.omega_w.value = "1e5, 1e4, 1"
        side = a.sidebar.params._widgets  # issue 31: the sidebar's own widgets (pn.Param's)
        side["frequency_hz"].value, side["EI"].value, side["amplitude"].value = 36.0, 2e5, 0.004
        assert a.state.valid
        a.session_panel.session_name.value = "inputs"
        a.save()
        assert a.session_panel.open_select.value == (
            str(tmp_path),
            "inputs",
        )  # the session just saved is selected
        assert "paper-study (shipped)" in a.session_panel.open_select.options
    finally:
        a.close()
    b = DashboardSession(
        ROOT / "models" / "paper-feeder.toml", tmp_path, shipped_root=ROOT / "sessions"
    )
    try:
        assert b.sidebar.table1_inputs[names.index("kx")][1].value != 400000.0
        b.session_panel.open_select.value = (str(tmp_path), "inputs")
        b.open()
        assert b.sidebar.table1_inputs[names.index("kx")][1].value == 400000.0
        assert b.sidebar.table1_inputs[names.index("ma1")][2].value == 0.01
        side = b.sidebar.params._widgets
        assert (side["frequency_hz"].value, side["EI"].value, side["amplitude"].value) == (
            36.0,
            2e5,
            0.004,
        )
        stored = loads_model(load_session(tmp_path / "inputs").model_text)
        for n in SIDEBAR:  # every sidebar field shows the stored state
            assert side[n].value == getattr(b.state, n), n
        assert b.state.to_design() == stored
        assert [float(x) for x in b.sidebar.omega_w.value.split(",")] == [1e5, 1e4, 1.0]
        kx = {r["name"]: r for r in b.state.dsm_table}["kx"]
        assert kx["upper"] == 400000.0 and b.state.omega == [1e5, 1e4, 1.0]
    finally:
        b.close()


def test_a_figure_tab_is_built_when_first_opened(paper_study, paper_design):
    """Issue 14: showing a result builds only the figure tab on show; the others are built
    from the same stored series when opened, and drawing what the run stored."""
    from workbench.app.dashboard import DashboardSession
    from workbench.runs import make_record

    record = make_record("study", paper_design, paper_study)
    d = DashboardSession(ROOT / "models" / "paper-feeder.toml", ROOT / "sessions")
    try:
        d.layout()  # the page: the Tables tab is on show, so no figure is built yet
        d.show("study", record)
        names = list(d.results.figures.plots._names)
        assert names[:7] == [
            "Forces (Fig. 5)",
            "Imposed (Fig. 6)",
            "Non-imposed (Fig. 7)",
            "Poles (Fig. 4)",
            "Tray nodes (Fig. 8)",
            "Rotations (Fig. 9)",
            "RMS (Fig. 10)",
        ]
        lazy = [c for c in d.results.figures.plots.objects if "lazy-figure" in c.css_classes]
        assert names[-2:] == ["Harmonics (Fig. 3b)", "Conveying"]
        assert len(lazy) == len(names) == 9 and not any(c.objects for c in lazy)
        d.main_tabs.active = 1  # Figures: the active tab (Forces) is built, only it
        built = [bool(col.objects) for col in lazy]
        assert built[0] and not any(built[1:])
        # one subplot per actuator (after the zoom buttons), both designs on each
        subplots = d.results.figures.plots.objects[0].objects[0].objects[1:]
        assert [{r.name for r in p.object.renderers} for p in subplots] == [
            {f"f{i} {w}" for w in ("original", "modified")} for i in (1, 2, 3)
        ]
        d.results.figures.plots.active = names.index("RMS (Fig. 10)")
        rms = (
            d.results.figures.plots.objects[d.results.figures.plots.active]
            .objects[0]
            .objects[0]
            .object
        )
        line = next(r for r in rms.renderers if r.name == "e_yt modified")
        peak = float(np.max(np.abs(line.data_source.data["y"])))
        want = 1e3 * record.summary["modified"]["summary"]["max_e_yt"]
        assert abs(peak - want) <= 1e-6 * want
        assert not d.results.figures.plots.objects[
            1
        ].objects  # the imposed errors: still not opened
        d.build_all_figures()
        assert all(c.objects for c in lazy)
    finally:
        d.close()


def test_a_running_solve_shows_its_progress_never_an_animated_bar(no_store):
    """The bar is determinate and never goes back, the status shows what the redefinition
    did (its closed form's assignment, as the worker reports it), and the page has no busy
    spinner (in a browser without a GPU its animation took most of a core from the
    worker)."""
    import time

    from workbench.app.dashboard import DashboardSession

    d = DashboardSession(ROOT / "models" / "paper-feeder.toml", ROOT / "sessions")
    try:
        assert d.layout().busy_indicator is None
        d.run("solve")
        values, texts = [], []
        end = time.monotonic() + 120
        while d.runner.status == "running" and time.monotonic() < end:
            d.poll()
            values.append(d.run_panel.progress.value)
            texts.append(d.run_panel.status.object)
            time.sleep(0.05)
        d.poll()
        assert d.runner.status == "done"
        assert all(0 <= v <= 100 for v in values) and not d.run_panel.progress.active
        shown = [t for t in dict.fromkeys(texts) if "zeros assigned in closed form" in t]
        assert shown, texts[-5:]
        assert values == sorted(values)
    finally:
        d.close()


def test_a_figure_that_cannot_be_drawn_says_so_in_its_tab():
    from workbench.app.dashboard import DashboardSession

    d = DashboardSession(ROOT / "models" / "paper-feeder.toml", ROOT / "sessions")
    try:

        def broken():
            raise KeyError("modified_z")

        d.results.figures.set(
            [("Forces (Fig. 5)", broken), ("Harmonics (Fig. 3b)", d.results.harmonics)]
        )
        (shown,) = d.results.figures.plots.objects[0].objects
        assert "could not be drawn" in shown.object and "modified_z" in shown.object
        d.results.figures.plots.active = 1  # the other tab still builds
        assert d.results.figures.plots.objects[1].objects[0].object.renderers
    finally:
        d.close()


def test_the_shown_run_says_where_its_fictitious_output_came_from(dash, paper_design):
    """Under the solve's table, from the stored document: the zeros assigned (kept, moved,
    infinite), or the fallback and why; a cache hit is the same result and says so."""
    from dataclasses import replace

    from workbench.solver.inverse.redefinition import RedefinitionCache
    from workbench.solver.pipeline.solving import solve

    cache = RedefinitionCache()
    cold = solve(paper_design, cache=cache)
    again = solve(paper_design, cache=cache)
    assert again.redefinition.cached
    fb = solve(replace(paper_design, redefinition=replace(paper_design.redefinition, sigma=1e5)))
    notes = [solve_html(solve_report(r)) for r in (cold, again, fb)]
    assert "design: zeros assigned in closed form (7 kept, 1 moved, 3 infinite)" in notes[0]
    assert "from the cache: the same result" in notes[1] and "cache" not in notes[0]
    assert "design: the collocated fallback" in notes[2]


def _finish(d, timeout=120):
    import time

    end = time.monotonic() + timeout
    d.poll()
    while d.runner.status == "running" and time.monotonic() < end:
        time.sleep(0.05)
        d.poll()
    assert d.runner.status == "done", d.runner.message


def test_a_session_saved_from_the_page_is_a_lab_notebook(tmp_path):
    """Issue 31, item 2: two solves of two designs are both kept, each with its own design,
    though the sidebar was edited after them; replay recomputes both (exit 0); reopened, the
    page shows the stale banner and which run its results are from; a run is deleted."""
    import subprocess
    import sys

    from workbench.app.dashboard import DashboardSession
    from workbench.sessions import load_session

    a = DashboardSession(ROOT / "models" / "paper-feeder.toml", tmp_path)
    try:
        side = a.sidebar.params._widgets
        side["duration"].value = 0.15  # short runs
        first = a.state.model_text()
        a.run("solve")
        _finish(a)
        assert "unsaved run 1" in a.results.provenance.object
        side["frequency_hz"].value = 36.0
        second = a.state.model_text()
        a.run("solve")
        _finish(a)
        side["EI"].value = 2e5  # edited after the runs: they keep their own designs
        assert a.results.stale.visible
        a.session_panel.session_name.value = "nb"
        a.save()
        assert "2 run(s)" in a.run_panel.status.object, a.run_panel.status.object
        assert "run-0002 of session nb" in a.results.provenance.object
        edited = a.state.model_text()
    finally:
        a.close()
    s = load_session(tmp_path / "nb")
    assert [r.model_text for r in s.runs] == [first, second] and s.model_text == edited
    r = subprocess.run(
        [sys.executable, "-m", "workbench", "replay", str(tmp_path / "nb"), "--recompute"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr
    b = DashboardSession(ROOT / "models" / "paper-feeder.toml", tmp_path)
    try:
        b.session_panel.open_select.value = (str(tmp_path), "nb")
        b.open()
        assert b.state.EI == 2e5 and b.sidebar.params._widgets["EI"].value == 2e5
        assert (
            b.results.stale.visible
        )  # the results on show are run-0002's, not the edited design's
        assert "solve from run-0002" in b.results.provenance.object
        assert list(b.session_panel.runs_select.options.values()) == ["run-0002", "run-0001"]
        b.save()  # saved again: the runs saved before keep their series on the page
        assert "2 run(s)" in b.run_panel.status.object, b.run_panel.status.object
        b.compare.a.value, b.compare.b.value = "run-0001 solve", "run-0002 solve"
        b.compare.compare()
        (figures,) = b.compare.figures.objects
        assert len(figures.objects) == 3 and "Bokeh" in repr(figures.objects[-1])
        b.session_panel.runs_select.value = "run-0001"
        b.delete_run()
        assert "Deleted run-0001" in b.run_panel.status.object
        assert [r.id for r in load_session(tmp_path / "nb").runs] == ["run-0002"]
    finally:
        b.close()


def test_validation_clears_when_fixed_and_speaks_the_users_words(tmp_path):
    """Issue 31, item 5: each field's outline and message go when it is fixed; Omega's text
    restored after an error clears it (and re-enables the runs); a failed save says so on the
    page; a too long simulated time is marked at the simulated time; the controls' errors name
    the field and the reason, never a parse error or an option of the command line."""
    from workbench.app.dashboard import DashboardSession

    d = DashboardSession(ROOT / "models" / "paper-feeder.toml", tmp_path)
    try:
        side, red = d.sidebar.params._widgets, "2px solid #d62728"
        side["EI"].value = -1.0
        assert side["EI"].styles["outline"] == red and d.run_panel.buttons["solve"].disabled
        assert d.sidebar.errors.visible and d.state.param["EI"].label in d.sidebar.errors.object
        side["EI"].value = 2e5
        assert side["EI"].styles["outline"] == "none" and not d.sidebar.errors.visible
        assert not d.run_panel.buttons["solve"].disabled and not d.run_panel.rb_button.disabled
        original = d.sidebar.omega_w.value
        d.sidebar.omega_w.value = "1e5, x"
        assert d.sidebar.omega_w.styles["outline"] == red and d.run_panel.buttons["solve"].disabled
        side["EI"].value = 1.93e5  # another edit keeps the unread text's error
        assert "dsm.omega" in d.state.errors and d.run_panel.buttons["study"].disabled
        d.session_panel.session_name.value = "bad"
        d.save()
        assert d.run_panel.status.object.startswith("Not saved: fix the fields marked in red")
        assert (
            "not a list of numbers" in d.run_panel.status.object and not (tmp_path / "bad").exists()
        )
        d.sidebar.omega_w.value = original
        assert d.state.errors == {} and d.sidebar.omega_w.styles["outline"] == "none"
        assert not any(b.disabled for b in d.run_panel.job_buttons.values())
        side["duration"].value = 1e9  # too many steps: the simulated time was edited, not ts
        assert list(d.state.errors) == ["simulation.duration"]
        assert side["duration"].styles["outline"] == red
        assert side["ts"].styles["outline"] == "none"
        side["duration"].value = 0.3
        assert d.state.valid
        d.run_panel.tradeoff_ratios.value = "none, x"
        d.run("tradeoff")
        assert "'x' is not a number" in d.run_panel.notice.object
        assert "could not convert" not in d.run_panel.notice.object
        d.run_panel.sw_vary.value = "frequency=30:40"
        d.run_sweep()
        assert d.run_panel.notice.object.startswith("Sweep: 'frequency=30:40' is not NAME=LO:HI:N")
        d.run_panel.rb_tolerances.value = "kx=-5%"
        d.run_robustness()
        assert (
            d.run_panel.notice.object == "Robustness: kx: must be a percentage in [0, 50], got -5"
        )
        assert d.runner.status != "running"
    finally:
        d.close()


def test_a_shipped_name_is_refused_and_a_busy_port_named_in_one_line(tmp_path, capsys):
    """Issue 31, item 8: saving as a shipped session's name would hide it (refused, saying
    why and what to do; opening a shipped session proposes another name); a busy port is one
    line with a --port hint, before the server announces an address."""
    import socket

    from workbench.app.dashboard import DashboardSession
    from workbench.cli import main

    d = DashboardSession(
        ROOT / "models" / "paper-feeder.toml", tmp_path, shipped_root=ROOT / "sessions"
    )
    try:
        d.session_panel.session_name.value = "paper-study"
        d.save()
        assert "shipped with the workbench" in d.run_panel.status.object and "paper-study-mine" in (
            d.run_panel.status.object
        )
        assert not (tmp_path / "paper-study").exists()
        d.session_panel.open_select.value = (str(ROOT / "sessions"), "paper-study")
        d.open()
        assert (
            d.session_panel.session_name.value == "paper-study-mine"
            and d.session_panel.delete_run_btn.disabled
        )
    finally:
        d.close()
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        model = str(ROOT / "models" / "paper-feeder.toml")
        assert main(["serve", "--model", model, "--port", str(port)]) == 2
    out, err = capsys.readouterr()
    assert "feeder workbench at" not in out
    assert err.count("\n") == 1 and f"port {port} on 127.0.0.1 is in use" in err
    assert f"--port {port + 1}" in err
