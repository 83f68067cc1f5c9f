"""The dashboard in a real browser: Debian chromium driven by Playwright against the real server."""

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]

if CHROMIUM is None:
    if os.environ.get("CI"):
        raise RuntimeError("CI must provide Debian's chromium for the browser tests (.ci/run installs it)")
    pytest.skip("no chromium on this machine", allow_module_level=True)
playwright = pytest.importorskip("playwright.sync_api")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("sessions")
    port = free_port()
    log = open(root.parent / "server.log", "w")  # a file, not a pipe nobody reads (it would fill and block the server)
    proc = subprocess.Popen([sys.executable, "-m", "workbench", "serve", "--port", str(port), "--sessions-root", str(root),
                             "--model", str(ROOT / "models" / "paper-feeder.toml")], cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, text=True)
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
        pytest.fail("the dashboard server did not start: " + (root.parent / "server.log").read_text())
    yield url, root
    proc.terminate()
    proc.wait(10)
    log.close()
    print("\n--- server log (tail) ---\n" + "\n".join((root.parent / "server.log").read_text().splitlines()[-30:]))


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


def set_input(page, css, value):
    box = page.locator(f"{css} input").first
    box.fill(str(value))
    box.press("Enter")


def test_edit_run_study_save_reload_open(server, browser, tmp_path):
    url, root = server
    page = browser.new_page(viewport={"width": 1500, "height": 1000})
    t0 = time.monotonic()
    page.goto(url)
    page.wait_for_selector(".run-study", timeout=60000)
    load_s = time.monotonic() - t0
    page.wait_for_selector(".table2 >> text=Run the study", timeout=20000)
    # an impossible bound shows at its field and blocks the run
    set_input(page, ".t1-kx-upper", -2e5)
    page.wait_for_selector(".field-errors >> text=dsm.variables.kx", timeout=20000)
    assert page.locator(".run-study button").is_disabled()
    # a possible one: k_x may grow by 3e5 N/m at most (it ends on that bound)
    set_input(page, ".t1-kx-upper", 3e5)
    playwright.expect(page.locator(".run-study button")).to_be_enabled(timeout=20000)
    t1 = time.monotonic()
    page.locator(".run-study button").click()
    # the server stays responsive while the worker computes: another tab loads and edits
    other = browser.new_page()
    t2 = time.monotonic()
    other.goto(url)
    other.wait_for_selector(".run-study", timeout=30000)
    other_load_s = time.monotonic() - t2
    set_input(other, ".t1-ma1-upper", 4.0)
    playwright.expect(other.locator(".run-study button")).to_be_enabled(timeout=20000)
    other.close()
    page.wait_for_selector(".table2 >> text=max e_yni RMS", timeout=180000)
    run_s = time.monotonic() - t1
    assert other_load_s < 10
    page.wait_for_selector(".table1-result >> text=4.8e+05", timeout=5000)
    # the study ran the least-squares forces from rest beside the causal chain (the default)
    page.wait_for_selector(".table2 >> text=Table 2 with the least-squares forces from rest", timeout=5000)
    page.screenshot(path=str(tmp_path / "study.png"))
    # the embedded viser view: connected, and animating (two shots differ where the tray is)
    page.get_by_text("3D view", exact=True).click()
    frame_el = page.locator(".scene-frame iframe")
    playwright.expect(frame_el).to_be_visible(timeout=20000)
    frame = page.frame_locator(".scene-frame iframe")
    playwright.expect(frame.get_by_text("Connected")).to_be_visible(timeout=30000)
    time.sleep(2.0)
    a = frame_el.screenshot()
    time.sleep(0.8)
    b = frame_el.screenshot()
    assert differing_pixels(a, b) > 200
    # the time series in a local rerun web viewer, started on demand
    page.get_by_text("Time series (rerun)", exact=True).click()
    page.locator(".rerun-open button").click()
    page.wait_for_selector(".run-status >> text=rerun viewer at http://127.0.0.1", timeout=60000)
    rr_frame = page.locator(".rerun-frame iframe")
    playwright.expect(rr_frame).to_be_visible(timeout=20000)
    import urllib.request

    with urllib.request.urlopen(rr_frame.get_attribute("src"), timeout=20) as r:
        assert r.status == 200
    # leave the (software-rendered, CPU-hungry) viewers' tabs before going on
    page.get_by_text("Tables", exact=True).click()
    # save, reload the page (a new browser session), open the session again
    set_input(page, ".session-name", "browser-study")
    page.locator(".session-save button").click()
    page.wait_for_selector(".run-status >> text=Saved session browser-study", timeout=90000)
    assert (root / "browser-study" / "manifest.json").is_file()
    assert (root / "browser-study" / "recordings" / "run-0001.rrd").is_file()
    page.reload()
    page.wait_for_selector(".run-study", timeout=60000)
    page.wait_for_selector(".table2 >> text=Run the study", timeout=20000)
    page.locator(".session-select select").select_option("browser-study")
    page.locator(".session-open button").click()
    page.wait_for_selector(".table2 >> text=max e_yni RMS", timeout=90000)
    page.wait_for_selector(".table1-result >> text=4.8e+05", timeout=5000)
    page.wait_for_selector(".table2 >> text=Table 2 with the least-squares forces from rest", timeout=5000)
    print(f"\npage load {load_s:.2f} s, a second tab during the run {other_load_s:.2f} s, run-study click to Table 2 {run_s:.2f} s")
    page.close()


def test_the_floor_bound_is_edited_checked_and_used(server, browser):
    """The "Max floor ratio" field: a ratio below 1 is refused at the field, 1.2 reaches the DSM
    (with the soft-started reference the unbounded DSM's floor ratio is about 1.4: 1.2 binds)."""
    url, root = server
    page = browser.new_page(viewport={"width": 1500, "height": 1000})
    page.goto(url)
    page.wait_for_selector(".run-dsm", timeout=60000)
    box = page.get_by_label("Max floor ratio")
    box.fill("0.5")
    box.press("Enter")
    page.wait_for_selector(".field-errors >> text=dsm.max_floor_ratio", timeout=20000)
    assert page.locator(".run-dsm button").is_disabled()
    box.fill("1.2")
    box.press("Enter")
    playwright.expect(page.locator(".run-dsm button")).to_be_enabled(timeout=20000)
    page.locator(".run-dsm button").click()
    page.wait_for_selector(".run-status >> text=floor within 1.2 x the original's", timeout=120000)
    page.wait_for_selector(".table1-result >> text=kx", timeout=20000)
    page.close()
