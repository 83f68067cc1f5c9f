"""The dashboard in a real browser: Debian chromium driven by Playwright against the real server."""

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import urlsplit

import pytest

pytestmark = pytest.mark.slow  # see pyproject: `pytest -m "not slow"`

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

if CHROMIUM is None:
    if os.environ.get("CI"):
        raise RuntimeError(
            "CI must provide Debian's chromium for the browser tests (.ci/run installs it)"
        )
    pytest.skip("no chromium on this machine", allow_module_level=True)
playwright = pytest.importorskip("playwright.sync_api")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def untracked():
    """The checkout's untracked files (git), or None without git."""
    if not shutil.which("git") or not (ROOT / ".git").exists():
        return None
    return subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=all"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    ).stdout


@pytest.fixture(scope="module")
def untracked_before():
    return untracked()


@pytest.fixture(scope="module")
def server(tmp_path_factory, untracked_before):
    root = tmp_path_factory.mktemp("sessions")
    port = free_port()
    log = open(
        root.parent / "server.log", "w"
    )  # a file, not a pipe nobody reads (it would fill and block the server)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "workbench",
            "serve",
            "--port",
            str(port),
            "--sessions-root",
            str(root),
            "--model",
            str(ROOT / "models" / "paper-feeder.toml"),
        ],
        cwd=ROOT,
        stdout=log,
        stderr=subprocess.STDOUT,
        text=True,
    )
    url = f"http://127.0.0.1:{port}/"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1):
                break
        except OSError:
            time.sleep(0.2)
    else:
        proc.kill()
        pytest.fail(
            "the dashboard server did not start: " + (root.parent / "server.log").read_text()
        )
    yield url, root
    proc.terminate()
    proc.wait(10)
    log.close()
    print(
        "\n--- server log (tail) ---\n"
        + "\n".join((root.parent / "server.log").read_text().splitlines()[-30:])
    )


@pytest.fixture(scope="module")
def browser():
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
        yield b
        b.close()


def differing_pixels(png_a: bytes, png_b: bytes) -> int:
    import io

    import numpy as np
    from PIL import Image

    a = np.asarray(Image.open(io.BytesIO(png_a)).convert("RGB"), int)
    b = np.asarray(Image.open(io.BytesIO(png_b)).convert("RGB"), int)
    return int((np.abs(a - b).sum(axis=-1) > 30).sum())


def tray_columns(png: bytes):
    """Which columns of a 3D-view screenshot hold the original's (blue) and the modified
    design's (red) tray, in the band between the viewer's notice and its controls."""
    import io

    import numpy as np
    from PIL import Image

    a = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), int)
    band = a[int(0.25 * len(a)) : int(0.68 * len(a))]
    r, g, b = band[..., 0], band[..., 1], band[..., 2]
    blue = (b > 140) & (r < 90)
    red = (r > 170) & (g < 90) & (b < 90)
    return blue.any(axis=0), red.any(axis=0)


def set_input(page, css, value):
    box = page.locator(f"{css} input").first
    box.fill(str(value))
    box.press("Enter")


def offline_page(browser, viewport=(1280, 800)):
    """A page whose requests to anything but this machine are blocked and recorded, with its
    console errors (the dashboard must work on an offline machine)."""
    ctx = browser.new_context(viewport={"width": viewport[0], "height": viewport[1]})
    seen = {"external": [], "errors": []}

    def route(r):
        host = urlsplit(r.request.url).hostname
        if r.request.url.startswith(("data:", "blob:")) or host in ("127.0.0.1", "localhost"):
            r.continue_()
        else:
            seen["external"].append(r.request.url)
            r.abort()

    ctx.route("**/*", route)
    page = ctx.new_page()
    page.on("console", lambda m: seen["errors"].append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: seen["errors"].append(str(e)))
    page.on("requestfailed", lambda r: seen.setdefault("failed", []).append((r.url, r.failure)))
    return page, seen


def test_a_study_offline_in_3d_and_rerun_then_saved(server, browser, tmp_path):
    """The whole page offline: no request leaves the machine and the console stays clean
    through a study, the 3D view, the rerun viewer and a save."""
    url, root = server
    # a laptop-sized window: the software-rendered 3D and rerun views cost by the pixel
    page, seen = offline_page(browser, viewport=(1100, 760))
    t0 = time.monotonic()
    page.goto(url, timeout=90000)  # a loaded machine builds the page slowly
    page.wait_for_selector(".run-study", timeout=60000)
    load_s = time.monotonic() - t0
    page.wait_for_selector(".table2 >> text=Run the study", timeout=20000)
    # an impossible bound shows at its field and blocks the run
    set_input(page, ".t1-kx-upper", -2e5)
    page.wait_for_selector(".field-errors >> text=dsm.variables.kx", timeout=20000)
    playwright.expect(page.locator(".run-study button")).to_be_disabled(timeout=10000)
    # a possible one: k_x may grow by 3e5 N/m at most (it ends on that bound)
    set_input(page, ".t1-kx-upper", 3e5)
    playwright.expect(page.locator(".run-study button")).to_be_enabled(timeout=20000)
    t1 = time.monotonic()
    page.locator(".run-study button").click()
    # the server stays responsive while the worker computes: another tab loads and edits
    other = browser.new_page()
    t2 = time.monotonic()
    other.goto(url, timeout=90000)  # a loaded machine builds the page slowly
    other.wait_for_selector(".run-study", timeout=30000)
    other_load_s = time.monotonic() - t2
    set_input(other, ".t1-ma1-upper", 4.0)
    playwright.expect(other.locator(".run-study button")).to_be_enabled(timeout=20000)
    other.close()
    page.wait_for_selector(".table2 >> text=max e_yni RMS", timeout=180000)
    run_s = time.monotonic() - t1
    # (against this page's own load, so that a machine loaded by other work does not fail it:
    # a server that computed on its event loop would hold the tab until the study's end)
    assert other_load_s < max(10, 3 * load_s), (other_load_s, load_s)
    page.wait_for_selector(".table1-result >> text=480.0 kN/m", timeout=5000)
    # the bound a variable ends on is marked in its row, and the paper's column is on the page
    kx_row = page.locator(".table1-result tr", has_text="kx").first
    assert "480.0 kN/m (at upper)" in kx_row.inner_text(), kx_row.inner_text()
    # (in this narrow window by scrolling the table sideways: it is not cut off)
    last = page.locator(".table1-result th").last
    assert last.inner_text() == "paper"
    last.scroll_into_view_if_needed()
    pane, box = page.locator(".table1-result").first.bounding_box(), last.bounding_box()
    assert pane["x"] <= box["x"] and box["x"] + box["width"] <= pane["x"] + pane["width"] + 1
    # the study ran the least-squares forces from rest beside the causal chain (the default)
    page.wait_for_selector(
        ".table2 >> text=Table 2 with the least-squares forces from rest", timeout=5000
    )
    # issue 19: the study run from the page has its conveying rows in Table 2
    page.wait_for_selector(".table2 >> text=conveying speed spread [m/s]", timeout=5000)
    page.wait_for_selector(".table2 >> text=conveying speed, node 3 [m/s]", timeout=5000)
    page.screenshot(path=str(tmp_path / "study.png"))
    # the embedded viser view: connected, and animating (two shots differ where the tray is)
    page.get_by_text("3D view", exact=True).click()
    frame_el = page.locator(".scene-frame iframe")
    playwright.expect(frame_el).to_be_visible(timeout=20000)
    frame = page.frame_locator(".scene-frame iframe")
    playwright.expect(frame.get_by_text("Connected")).to_be_visible(timeout=30000)
    # both trays are whole in this narrow view: drawn, and clear of its left and right edges
    # once the browser's camera report has come back framed for this canvas (until then the
    # view shows the server's initial 16:9 camera: on a loaded machine that can be seconds)
    deadline = time.monotonic() + 30
    while True:
        a = frame_el.screenshot()
        blue, red = tray_columns(a)
        whole = blue.any() and red.any() and blue.argmax() < red.argmax()
        clear = not (blue[:4].any() or blue[-4:].any() or red[:4].any() or red[-4:].any())
        if (whole and clear) or time.monotonic() > deadline:
            break
        time.sleep(0.3)
    assert whole and clear, {
        k: (bool(c.any()), bool(c[:4].any()), bool(c[-4:].any()))  # drawn, at left, at right
        for k, c in (("blue", blue), ("red", red))
    }
    # and animating: two shots differ where the tray is
    for _ in range(8):  # until the tray has moved (each software-rendered shot takes ~1 s)
        time.sleep(0.4)
        b = frame_el.screenshot()
        if differing_pixels(a, b) > 200:
            break
    assert differing_pixels(a, b) > 200
    # "play" off: the tray stands still (and the software-rendered view stops drawing)
    play = frame.locator("input[type=checkbox]:visible").first  # (viser's settings: hidden)
    play.click()
    playwright.expect(play).not_to_be_checked(timeout=5000)
    time.sleep(0.5)
    c = frame_el.screenshot()
    time.sleep(0.5)
    assert differing_pixels(c, frame_el.screenshot()) == 0
    # save while the 3D view shows (the controls are above the tabs); the list then selects
    # the session just saved (reopening is the what-if session's, test_browser_whatif.py)
    set_input(page, ".session-name", "browser-study")
    page.locator(".session-save button").click()
    page.wait_for_selector(".run-status >> text=Saved session browser-study", timeout=90000)
    assert (root / "browser-study" / "manifest.json").is_file()
    assert (root / "browser-study" / "recordings" / "run-0001.rrd").is_file()
    assert (
        page.locator(".session-select select").first.evaluate(
            "s => s.options[s.selectedIndex].text"
        )
        == "browser-study"
    )
    # the run's time series in a local rerun web viewer, started on demand (last: the
    # software-rendered viewer's tab is not left while it loads, which would abort its fetches)
    page.get_by_text("Time series (rerun)", exact=True).click()
    with page.expect_request_finished(
        lambda r: re.search(r"recording-[0-9]+[.]rrd", r.url) is not None, timeout=90000
    ):  # the viewer loaded and read it
        page.locator(".rerun-open button").click()
    page.wait_for_selector(".run-status >> text=rerun viewer at http://127.0.0.1", timeout=60000)
    rr_frame = page.locator(".rerun-frame iframe")
    playwright.expect(rr_frame).to_be_visible(timeout=20000)
    import urllib.request

    with urllib.request.urlopen(rr_frame.get_attribute("src"), timeout=20) as r:
        assert r.status == 200
    print(
        f"\npage load {load_s:.2f} s, a second tab during the run {other_load_s:.2f} s, run-study "
        f"click to Table 2 {run_s:.2f} s"
    )
    assert seen["external"] == [], seen["external"]
    # a fetch of a local recording that the browser aborted (a page reloaded or a tab left during
    # it) is logged by the viewer as a network error: not a missing resource
    failed = seen.get("failed") or []
    aborted_local = bool(failed) and all(
        u.startswith(url.rstrip("/")) and "recording-" in u and e == "net::ERR_ABORTED"
        for u, e in failed
    )
    errors = [e for e in seen["errors"] if not (aborted_local and e == "TypeError: network error")]
    assert errors == [], (seen["errors"], failed)
    page.context.close()


# ---------------------------------------------------- issue 15: what it shows is what was computed
def open_page(browser, url):
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.goto(url, timeout=90000)  # a loaded machine builds the page slowly
    page.wait_for_selector(".run-study", timeout=60000)
    page.wait_for_selector(".table2 >> text=Run the study", timeout=20000)
    return page


def value_of(page, css):
    return page.locator(f"{css} input").first.input_value()


def outline(page, css):
    """The computed outline of the element with class ``css`` (a bad field's is solid red)."""
    return page.locator(css).first.evaluate("e => getComputedStyle(e).outline")


def renderer_peak(page, name):
    """max |y| of the Bokeh renderer called ``name`` on the page (what the figure draws)."""
    return page.evaluate(
        """(name) => {
        for (const doc of Bokeh.documents) for (const m of doc.all_models) {
            if (m.name === name && m.data_source !== undefined) {
                return Math.max(...Array.from(m.data_source.data.y, Math.abs)); } }
        return null; }""",
        name,
    )


@pytest.fixture(scope="module")
def study_session(server):
    """A study session in the server's folder, saved by the entry point the worker uses."""
    from workbench.modelfile import load_model
    from workbench.runs import execute
    from workbench.sessions import Session

    url, root = server
    design = load_model(ROOT / "models" / "paper-feeder.toml")
    s = Session(name="series", model_text=(ROOT / "models" / "paper-feeder.toml").read_text())
    s.add_run(execute(design, "study"))
    s.save(root)
    return "series", s.runs[-1].summary


def test_figures_draw_the_stored_errors_of_table2_and_a_tradeoff_goes_beside_it(
    server, browser, study_session
):
    """Defect 2: the Figures' error histories are the run's stored ones, the same as Table 2's
    maxima.  Defect 4, on the same page: the trade-off goes beside the study's Table 2, with a
    curve."""
    url, root = server
    name, summary = study_session
    page = open_page(browser, url)
    # the shipped session is listed beside the server's own
    options = page.locator(".session-select select option").all_inner_texts()
    assert "paper-study (shipped)" in options and name in options, options
    page.locator(".session-select select").select_option(name)
    page.locator(".session-open button").click()
    page.wait_for_selector(".table2 >> text=max e_yni RMS", timeout=60000)
    page.get_by_text("Figures", exact=True).click()
    page.wait_for_selector("text=RMS (Fig. 10)", timeout=20000)
    page.wait_for_function("() => Bokeh.documents.length > 0", timeout=20000)
    # a figure tab is built when it is first opened (issue 14): before, its series are not there
    assert renderer_peak(page, "e_eta original") is None
    for tab, name, value in [
        (tab, name, value)
        for which in ("original", "modified")
        for tab, name, value in (
            ("RMS (Fig. 10)", f"e_eta {which}", 1e3 * summary[which]["summary"]["max_e_eta"]),
            ("RMS (Fig. 10)", f"e_yt {which}", 1e3 * summary[which]["summary"]["max_e_yt"]),
            ("RMS (Fig. 10)", f"e_yni {which}", 1e3 * summary[which]["summary"]["max_e_yni"]),
            ("RMS (Fig. 10)", f"e_phi {which}", summary[which]["summary"]["max_e_phi"]),
            ("Imposed (Fig. 6)", f"e_xt {which}", 1e3 * summary[which]["errors"]["xt"]["max"]),
            ("Non-imposed (Fig. 7)", f"e_y3 {which}", 1e3 * summary[which]["errors"]["y3"]["max"]),
        )
    ]:
        page.get_by_text(tab, exact=True).click()
        page.wait_for_function(
            """(name) => { for (const doc of Bokeh.documents) for (const m of doc.all_models)
            if (m.name === name) return true; return false; }""",
            arg=name,
            timeout=20000,
        )
        drawn = renderer_peak(page, name)
        assert drawn is not None, name
        assert abs(drawn - value) <= 1e-6 * value, (name, drawn, value)
    # issue 19: the speed along the tray, a row per design and node, and its plot
    page.get_by_text("Conveying", exact=True).click()
    page.wait_for_selector(".conveying-table >> text=flight %", timeout=30000)
    playwright.expect(page.locator(".conveying-view canvas").first).to_be_visible(timeout=30000)
    n_nodes = len(summary["original"]["conveying"]["nodes"])
    assert n_nodes == 5  # the paper's feeder: nodes 1..5
    assert page.locator(".conveying-table tr").count() == 1 + 2 * n_nodes  # header, both designs
    # one format per column (issue 31, defect 6): shares with one decimal, the rest with units
    for row in page.locator(".conveying-table tr").all_inner_texts()[1:]:
        cells = row.split("\t")
        assert all(re.fullmatch(r"\d+\.\d", c) for c in cells[3:7]), cells
        assert cells[2].endswith("m/s") and cells[7].endswith("m"), cells
    # the trade-off, bound 3 as the sessions' and the views' trade-off tests: the suite's store
    # then holds its DSM whichever of them runs first (what this checks is the page, not the DSM)
    page.get_by_text("Tables", exact=True).click()
    page.locator(".run-settings-toggle button").click()  # the run settings, folded by default
    set_input(page, ".tradeoff-ratios", "none, 3")
    page.locator(".run-tradeoff button").click()
    page.wait_for_selector(".run-status >> text=tradeoff done", timeout=150000)
    page.wait_for_selector(".tradeoff >> text=x3", timeout=10000)
    assert page.locator(".table2 >> text=max e_yni RMS").count() >= 1
    page.wait_for_function(
        """() => { for (const doc of Bokeh.documents) for (const m of doc.all_models)
        if (m.name === 'tradeoff last period') return m.data_source.data.x.length === 2;
        return false; }""",
        timeout=20000,
    )
    page.close()


def test_buttons_follow_the_job_a_killed_worker_is_reported_and_edits_mark_results_stale(
    server, browser
):
    """Defects 3 and 5 of issue 15, 4 of issue 31: every job kind's run buttons off during
    it, Cancel on only then and cancelling it; a killed worker is reported as killed; an edit
    after a run marks its results stale."""
    url, root = server
    page = open_page(browser, url)
    cancel = page.locator(".run-cancel button")
    playwright.expect(cancel).to_be_disabled(timeout=10000)
    # a design no other test solves: its trade-off searches cold, so it is still running when
    # the worker is killed (the suite's store could serve the paper's within a second)
    set_input(page, ".f-EI", 1.94e5)
    playwright.expect(page.locator(".run-tradeoff button")).to_be_enabled(timeout=20000)
    page.locator(".run-tradeoff button").click()
    for k in ("solve", "dsm", "study", "tradeoff"):
        playwright.expect(page.locator(f".run-{k} button")).to_be_disabled(timeout=10000)
    playwright.expect(cancel).to_be_enabled(timeout=10000)
    status = page.locator(".run-status >> text=/pid [0-9]+/").first
    pid = int(re.search(r"pid (\d+)", status.text_content()).group(1))
    os.kill(pid, signal.SIGKILL)
    page.wait_for_selector(".run-status >> text=was killed (SIGKILL)", timeout=30000)
    playwright.expect(cancel).to_be_disabled(timeout=10000)
    for k in ("solve", "dsm", "study", "tradeoff"):
        playwright.expect(page.locator(f".run-{k} button")).to_be_enabled(timeout=10000)
    # robustness and sweeps follow the same run state (defect 4 of issue 31), and cancel
    page.locator(".run-settings-toggle button").click()
    set_input(page, ".rb-samples", 20000)
    set_input(page, ".sw-vary", "frequency=30:40:300")
    page.locator(".run-settings-toggle button").click()
    every = ("solve", "dsm", "study", "tradeoff", "robustness", "sweep")
    for kind in ("robustness", "sweep"):
        page.locator(f".run-{kind} button").click()
        for k in every:
            playwright.expect(page.locator(f".run-{k} button")).to_be_disabled(timeout=10000)
        playwright.expect(cancel).to_be_enabled(timeout=10000)
        page.wait_for_selector(f".run-status >> text=/{kind} [0-9.]+ s/", timeout=30000)
        cancel.click()
        page.wait_for_selector(f".run-status >> text={kind} cancelled", timeout=30000)
        playwright.expect(cancel).to_be_disabled(timeout=10000)
        for k in every:
            playwright.expect(page.locator(f".run-{k} button")).to_be_enabled(timeout=10000)
    # a new worker serves the next run; an edit after it marks the results stale
    page.locator(".run-dsm button").click()
    page.wait_for_selector(".run-status >> text=dsm done", timeout=120000)
    stale = page.locator(".stale >> text=Stale")
    assert stale.count() == 0 or not stale.first.is_visible()
    set_input(page, ".f-EI", 2.0e5)
    playwright.expect(stale.first).to_be_visible(timeout=10000)
    set_input(page, ".f-EI", 1.94e5)  # back to what was run: no longer stale
    playwright.expect(stale.first).to_be_hidden(timeout=10000)
    page.close()


def test_every_bad_field_is_listed_and_outlined_bad_outputs_refused_and_the_floor_bound_used(
    server, browser
):
    """Defect 6 of issue 15: all scalar errors at once, each field outlined; outputs with a
    singular Gamma_A are refused in the form. Issue 31's defects 5 (validation that clears,
    errors in the user's words, a refused save said on the page) and 8 (a shipped name).
    First, on the same page, the "Max floor ratio" field: a ratio below 1 is refused at the
    field, 1.2 reaches the DSM (with the soft-started reference the unbounded DSM's floor
    ratio is about 1.4: 1.2 binds)."""
    url, root = server
    page = open_page(browser, url)
    box = page.get_by_label("Max floor ratio")
    box.fill("0.5")
    box.press("Enter")
    page.wait_for_selector(".field-errors >> text=dsm.max_floor_ratio", timeout=20000)
    playwright.expect(page.locator(".run-dsm button")).to_be_disabled(timeout=10000)
    box.fill("1.2")
    box.press("Enter")
    playwright.expect(page.locator(".run-dsm button")).to_be_enabled(timeout=20000)
    page.locator(".run-dsm button").click()
    page.wait_for_selector(".run-status >> text=floor within 1.2 x the original's", timeout=120000)
    page.wait_for_selector(".table1-result >> text=kx", timeout=20000)
    # then the scalar fields
    for label, value in ((r"\bTs\b", 1), (r"\bEI\b", -5)):  # by their labels (they carry units now)
        box = page.get_by_label(re.compile(label)).first
        box.fill(str(value))
        box.press("Enter")
    page.wait_for_selector(".field-errors >> text=beam.EI", timeout=20000)
    page.wait_for_selector(".field-errors >> text=simulation.ts", timeout=20000)
    for css in (".f-EI", ".f-ts"):
        assert "solid" in page.locator(css).first.evaluate("e => getComputedStyle(e).outline"), css
    assert "solid" not in page.locator(".f-length").first.evaluate(
        "e => getComputedStyle(e).outline"
    )
    playwright.expect(page.locator(".run-solve button")).to_be_disabled(timeout=10000)
    set_input(page, ".f-ts", 1e-5)
    set_input(page, ".f-EI", 1.93e5)
    playwright.expect(page.locator(".run-solve button")).to_be_enabled(timeout=20000)
    # fixed fields lose their outline and their message (issue 31, defect 5)
    playwright.expect(page.locator(".field-errors").first).to_be_hidden(timeout=10000)
    for css in (".f-EI", ".f-ts"):
        assert "solid" not in outline(page, css), css
    # Omega's text: an unreadable one is outlined and blocks; a save then says why on the page;
    # its original text restored clears it
    omega = page.locator(".omega input").first
    original = omega.input_value()
    omega.fill("1e5, x")
    omega.press("Enter")
    page.wait_for_selector(".field-errors >> text=dsm.omega", timeout=20000)
    assert "solid" in outline(page, ".omega")
    playwright.expect(page.locator(".run-study button")).to_be_disabled(timeout=10000)
    set_input(page, ".session-name", "not-saved")
    page.locator(".session-save button").click()
    page.wait_for_selector(
        ".run-status >> text=Not saved: fix the fields marked in red first", timeout=20000
    )
    assert not (root / "not-saved").exists()
    omega.fill(original)
    omega.press("Enter")
    playwright.expect(page.locator(".run-study button")).to_be_enabled(timeout=20000)
    playwright.expect(page.locator(".field-errors").first).to_be_hidden(timeout=10000)
    assert "solid" not in outline(page, ".omega")
    # too many steps: the simulated time was edited, so it is the field outlined, not ts
    duration = value_of(page, ".f-duration")
    set_input(page, ".f-duration", 1e9)
    page.wait_for_selector(".field-errors >> text=simulation.duration", timeout=20000)
    assert "solid" in outline(page, ".f-duration") and "solid" not in outline(page, ".f-ts")
    set_input(page, ".f-duration", duration)
    playwright.expect(page.locator(".run-solve button")).to_be_enabled(timeout=20000)
    # the run settings' errors in the user's words, kept until the next action
    page.locator(".run-settings-toggle button").click()
    set_input(page, ".tradeoff-ratios", "none, x")
    page.locator(".run-tradeoff button").click()
    notice = page.locator(".run-notice").first
    playwright.expect(notice).to_contain_text("'x' is not a number", timeout=20000)
    time.sleep(1.0)  # the status line is rewritten twice a second; the notice stays
    assert "could not convert" not in notice.inner_text() and notice.is_visible()
    set_input(page, ".sw-vary", "frequency=30:40")
    page.locator(".run-sweep button").click()
    playwright.expect(notice).to_contain_text("is not NAME=LO:HI:N", timeout=20000)
    assert "--vary" not in notice.inner_text()
    set_input(page, ".tradeoff-ratios", "none, 4, 3, 2, 1.5")
    set_input(page, ".sw-vary", "frequency=30:40:3")
    page.locator(".run-settings-toggle button").click()
    # a shipped session's name is refused (issue 31, defect 8): the shipped one stays listed
    set_input(page, ".session-name", "paper-study")
    page.locator(".session-save button").click()
    page.wait_for_selector(".run-status >> text=shipped with the workbench", timeout=20000)
    assert not (root / "paper-study").exists()
    options = page.locator(".session-select select option").all_inner_texts()
    assert "paper-study (shipped)" in options, options
    page.locator(".outputs .choices__button").nth(2).click()  # drop xt ...
    box = page.locator(".outputs input.choices__input").first
    box.click()
    box.fill("y1")  # ... and impose y1 instead
    box.press("Enter")
    page.wait_for_selector(".field-errors >> text=Gamma_A is singular", timeout=20000)
    playwright.expect(page.locator(".run-solve button")).to_be_disabled(timeout=10000)
    assert "solid" in page.locator(".outputs").first.evaluate("e => getComputedStyle(e).outline")
    page.close()


def test_the_dashboard_saves_where_git_does_not_look():
    """Sessions saved from the page go to user-sessions/ (ignored by git), not into sessions/."""
    from workbench.app.dashboard import SHIPPED_SESSIONS, USER_SESSIONS

    assert (
        SHIPPED_SESSIONS == ROOT / "sessions"
        and (SHIPPED_SESSIONS / "paper-study" / "manifest.json").is_file()
    )
    if shutil.which("git") and (ROOT / ".git").exists():
        r = subprocess.run(
            ["git", "check-ignore", "-q", f"{USER_SESSIONS}/any/manifest.json"], cwd=ROOT
        )
        assert r.returncode == 0


def test_the_server_left_no_untracked_files(server, untracked_before):
    """Runs, saves, recordings and viewers of the tests above wrote nothing into the checkout."""
    assert untracked() == untracked_before
