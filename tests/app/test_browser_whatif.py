"""An engineer's what-if session in a real browser (Debian chromium, Playwright, the real server
and worker): the feeder edited on the page, solved and studied, saved, reopened, two runs
compared, the model file downloaded and uploaded, and the session replayed from the CLI."""

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_browser import browser, offline_page, server, set_input, untracked_before  # noqa: F401

pytestmark = pytest.mark.slow
playwright = pytest.importorskip("playwright.sync_api")
ROOT = Path(__file__).resolve().parents[2]


def value_of(page, css):
    return page.locator(f"{css} input").first.input_value()


# the Bokeh figure holding the renderer called ``name`` (or null)
FIGURE_OF = """const figureOf = (name) => { for (const doc of Bokeh.documents)
    for (const m of doc.all_models) if (m.x_range !== undefined && Array.isArray(m.renderers)
        && m.renderers.some(r => r.name === name)) return m;
    return null; };"""


def x_range_of(page, name):
    """(start, end) of the x range of the Bokeh figure holding the renderer ``name``."""
    return page.evaluate(
        f"(name) => {{ {FIGURE_OF} const m = figureOf(name);"
        " return m && [m.x_range.start, m.x_range.end]; }",
        name,
    )


def bokeh_texts(page, prop):
    """Every string value of property ``prop`` among the page's Bokeh models (axis labels,
    titles, tooltips' contents)."""
    return page.evaluate(
        """(prop) => { const out = [];
        for (const doc of Bokeh.documents) for (const m of doc.all_models) {
            const v = m[prop]; if (typeof v === 'string') out.push(v); }
        return out; }""",
        prop,
    )


def test_a_what_if_session_edited_on_the_page_replays_from_the_cli(server, browser, tmp_path):  # noqa: F811
    """The scripted session of issue 31 with its defects 1 (a reopened session shows its own
    values), 2 (every run kept with its design, an edit after a run saved without breaking
    replay), 3 (the feeder edited, downloaded, uploaded), 6 (robustness and sweep in words and
    units) and 7 (the plots get the screen)."""
    url, root = server
    page, seen = offline_page(browser, viewport=(1366, 768))
    page.goto(url, timeout=90000)  # a loaded machine builds the page slowly
    page.wait_for_selector(".run-study", timeout=60000)
    # defect 8: the throw amplitude's help says which amplitude
    helps = page.evaluate(
        """() => { const out = [];
        for (const doc of Bokeh.documents) for (const m of doc.all_models) {
            const h = m.html; if (typeof h === 'string') out.push(h);
            else if (Array.isArray(h)) out.push(h.filter(x => typeof x === 'string').join('')); }
        return out; }"""
    )  # the tooltips' texts (Bokeh HTML models)
    assert any("s_max" in t and "not peak-to-peak" in t for t in helps), helps
    # defect 1's edits: feed frequency, EI and s_max
    set_input(page, ".f-frequency_hz", 36)
    set_input(page, ".f-EI", 2e5)
    set_input(page, ".f-amplitude", 0.004)
    # the feeder itself: an actuator's nominal mass, then a finer tray (N_b 4 -> 5): the
    # nodal masses get a field per node
    page.locator(".act-card").get_by_text("Actuators").click()
    set_input(page, ".act-a2-mass", 25)
    set_input(page, ".f-elements", 5)
    page.locator(".nm-card").get_by_text("Nodal masses").click()
    playwright.expect(page.locator(".nm-6 input")).to_be_visible(timeout=20000)
    assert page.locator(".nodal-masses input").count() == 6
    # Table 1: a bound and a weight
    set_input(page, ".t1-kx-upper", 3e5)
    set_input(page, ".t1-ma1-weight", 0.01)
    set_input(page, ".omega", "1e5, 1e4, 1")
    playwright.expect(page.locator(".run-solve button")).to_be_enabled(timeout=20000)
    t0 = time.monotonic()
    page.locator(".run-solve button").click()
    page.wait_for_selector(".run-status >> text=/solve done in [0-9.]+ s/", timeout=120000)
    solve_s = time.monotonic() - t0
    # the plots get the screen: at 1366x768 the first figure starts in the top half
    page.get_by_text("Figures", exact=True).click()
    page.wait_for_function(
        """() => { for (const doc of Bokeh.documents) for (const m of doc.all_models)
        if (m.name === 'f1 design') return true; return false; }""",
        timeout=20000,
    )
    top = page.locator(".forces-view canvas").first.bounding_box()["y"]
    assert top < 768 / 2, top
    # one subplot per actuator, zoomed to the last period and back
    assert page.locator(".forces-view canvas").count() >= 3
    lo, hi = x_range_of(page, "f1 design")
    assert lo == 0.0 and hi > 3 / 36  # the whole run first
    page.locator(".forces-zoom").get_by_text("last period").click()
    page.wait_for_function(
        f"([name, hi]) => {{ {FIGURE_OF} const m = figureOf(name);"
        " return m !== null && Math.abs(m.x_range.start - (hi - 1 / 36)) < 1e-9; }",
        arg=["f1 design", hi],
        timeout=20000,
    )
    assert x_range_of(page, "f3 design") == x_range_of(page, "f1 design")  # one shared axis
    page.get_by_text("Tables", exact=True).click()
    # the study of the causal chain alone (the least-squares yardstick off: a lean test)
    page.locator(".run-settings-toggle button").click()
    page.locator(".study-optimal input").uncheck()
    page.locator(".run-settings-toggle button").click()
    t0 = time.monotonic()
    page.locator(".run-study button").click()
    page.wait_for_selector(".run-status >> text=/study done in [0-9.]+ s/", timeout=180000)
    study_s = time.monotonic() - t0
    page.wait_for_selector(".table2 >> text=max e_yni RMS", timeout=20000)
    # defect 6: round-off in Table 1 reads as 0, never as a number with an e-9 exponent
    page.wait_for_selector(".table1-result >> text=kx", timeout=20000)
    table1 = "\n".join(page.locator(".table1-result tr").all_inner_texts())
    assert "kx" in table1 and not re.search(r"e-\d", table1), table1
    # the model as the worker ran it, downloaded
    with page.expect_download() as dl:
        page.locator(".model-download button").click()
    model_file = tmp_path / "whatif.toml"
    dl.value.save_as(model_file)
    from workbench.modelfile import load_model, loads_model

    downloaded = load_model(model_file)
    assert downloaded.beam.elements == 5 and downloaded.actuators[1].mass == 25.0
    assert (downloaded.reference.frequency_hz, downloaded.beam.EI) == (36.0, 2e5)
    assert downloaded.reference.amplitude == 0.004
    # defect 2: an edit after the study marks it stale, and is saved with the runs
    stale = page.locator(".stale >> text=Stale")
    set_input(page, ".t1-ma1-weight", 0.02)
    playwright.expect(stale.first).to_be_visible(timeout=10000)
    set_input(page, ".session-name", "whatif")
    page.locator(".session-save button").click()
    page.wait_for_selector(".run-status >> text=Saved session whatif", timeout=90000)
    # a new browser session: the saved session opened, every field from its stored state
    page.reload(timeout=90000)
    page.wait_for_selector(".run-study", timeout=60000)
    page.locator(".session-select select").select_option("whatif")
    page.locator(".session-open button").click()
    page.wait_for_selector(".run-status >> text=Opened session whatif", timeout=90000)
    manifest = json.loads((root / "whatif" / "manifest.json").read_text())
    stored = loads_model(manifest["model"]["text"], "stored")
    var = {v.name: v for v in stored.dsm.variables}
    assert var["ma1"].weight == 0.02  # the sidebar's design, edited after the study
    run_designs = [loads_model(r["model"]["text"], r["id"]) for r in manifest["runs"]]
    assert run_designs == [downloaded, downloaded]  # each run with the design it ran
    # the study on show belongs to the design before the edit: still stale after opening
    playwright.expect(stale.first).to_be_visible(timeout=10000)
    playwright.expect(page.locator(".f-elements input").first).to_have_value("5", timeout=20000)
    page.locator(".act-card").get_by_text("Actuators").click()
    page.locator(".nm-card").get_by_text("Nodal masses").click()
    fields = {
        ".f-frequency_hz": stored.reference.frequency_hz,
        ".f-EI": stored.beam.EI,
        ".f-amplitude": stored.reference.amplitude,
        **{
            f".act-{a.name}-{col}": getattr(a, col)
            for a in stored.actuators
            for col in ("node", "mass", "stiffness", "throw_angle_deg")
        },
        ".t1-kx-upper": var["kx"].upper,
        ".t1-ma1-weight": var["ma1"].weight,
        **{f".nm-{n}": m for n, m in enumerate(stored.nodal_masses, start=1)},
    }
    for css, want in fields.items():
        playwright.expect(page.locator(f"{css} input").first).to_be_visible(timeout=20000)
        assert float(value_of(page, css)) == want, css
    assert [float(x) for x in value_of(page, ".omega").split(",")] == [1e5, 1e4, 1.0]
    assert stored.dsm.omega == (1e5, 1e4, 1.0)
    assert stored.beam.elements == 5 and var["kx"].upper == 3e5
    assert (stored.reference.frequency_hz, stored.beam.EI) == (36.0, 2e5)
    # the reopened design runs: a robustness run and a sweep, in words and units
    page.locator(".run-settings-toggle button").click()
    set_input(page, ".rb-samples", 12)
    set_input(page, ".sw-vary", "frequency=35:36:2")
    page.locator(".run-settings-toggle button").click()
    page.locator(".run-robustness button").click()
    page.wait_for_selector(".run-status >> text=/robustness done in [0-9.]+ s/", timeout=180000)
    page.get_by_text("Figures", exact=True).click()
    page.locator(".bk-tab", has_text=re.compile("^Robustness$")).click()
    rb = page.locator("table.robustness").first
    playwright.expect(rb).to_be_visible(timeout=20000)
    text = rb.inner_text()
    assert "_e_" not in text and "µm" in text and not re.search(r"\d\.\d{5,}", text), text
    page.locator(".run-sweep button").click()
    page.wait_for_selector(".run-status >> text=/sweep done in [0-9.]+ s/", timeout=180000)
    page.locator(".bk-tab", has_text=re.compile("^Sweep$")).click()
    page.wait_for_function(
        """() => { for (const doc of Bokeh.documents) for (const m of doc.all_models)
        if (m.axis_label === 'frequency [Hz]') return true; return false; }""",
        timeout=20000,
    )
    assert not [t for t in bokeh_texts(page, "axis_label") if "_e_" in t]
    set_input(page, ".session-name", "whatif")
    page.locator(".session-save button").click()
    page.wait_for_selector(".run-status >> text=/Saved session whatif .*4 run/", timeout=90000)
    # every run kept, in order, each with its own design
    runs = page.locator(".session-runs select option").all_inner_texts()
    assert [r.split()[:2] for r in runs] == [
        [f"run-000{i}", k] for i, k in ((4, "sweep"), (3, "robustness"), (2, "study"), (1, "solve"))
    ], runs
    manifest = json.loads((root / "whatif" / "manifest.json").read_text())
    later = loads_model(manifest["runs"][2]["model"]["text"], "run 3")
    assert later == stored and later != downloaded
    # two runs of the session side by side
    page.get_by_text("Compare runs", exact=True).click()
    page.locator(".compare-a select").select_option("run-0001 solve")
    page.locator(".compare-b select").select_option("run-0002 study")
    page.locator(".compare button").click()
    page.wait_for_selector(".compare-table >> text=difference B - A", timeout=30000)
    page.wait_for_selector(".compare-figures canvas", timeout=30000)
    # an upload the loader refuses is named in one line; nothing changes
    bad = tmp_path / "bad.toml"
    bad.write_text(model_file.read_text().replace("mass = 25.0", "mass = -25.0", 1))
    page.locator(".model-upload input").set_input_files(str(bad))
    msg = page.locator(".model-message").first
    playwright.expect(msg).to_contain_text("bad.toml", timeout=20000)
    assert "\n" not in msg.inner_text().strip()
    assert float(value_of(page, ".act-a2-mass")) == 25.0
    # replayed from the CLI: every run recomputes identically, each with its own design
    r = subprocess.run(
        [sys.executable, "-m", "workbench", "replay", str(root / "whatif"), "--recompute"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    print(f"\nwhat-if: solve click to result {solve_s:.2f} s, study {study_s:.2f} s")
    assert seen["external"] == [] and seen["errors"] == [], seen
    page.context.close()
