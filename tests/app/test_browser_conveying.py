"""Issue 19 in a real browser: a study run from the page shows its conveying rows in Table 2
and the speed along the tray in the Figures tab (Debian chromium driven by Playwright)."""

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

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


def test_a_study_shows_its_conveying_rows_and_plot(tmp_path):
    port = free_port()
    log = open(tmp_path / "server.log", "w")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "workbench",
            "serve",
            "--port",
            str(port),
            "--sessions-root",
            str(tmp_path / "sessions"),
            "--model",
            str(ROOT / "models" / "paper-feeder.toml"),
        ],
        cwd=ROOT,
        stdout=log,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=1):
                    break
            except OSError:
                time.sleep(0.2)
        else:
            pytest.fail(
                "the dashboard server did not start: " + (tmp_path / "server.log").read_text()
            )
        with playwright.sync_playwright() as p:
            b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
            try:
                page = b.new_page(viewport={"width": 1500, "height": 1000})
                page.goto(f"http://127.0.0.1:{port}/")
                page.wait_for_selector(".run-study", timeout=60000)
                page.locator(".study-optimal input").uncheck()  # the causal study alone: shorter
                page.locator(".run-study button").click()
                page.wait_for_selector(
                    ".table2 >> text=conveying speed spread [m/s]", timeout=180000
                )
                page.wait_for_selector(
                    ".table2 >> text=conveying speed, node 3 [m/s]", timeout=5000
                )
                page.get_by_text("Figures", exact=True).click()
                page.get_by_text("Conveying", exact=True).click()
                page.wait_for_selector(".conveying-table >> text=flight %", timeout=30000)
                playwright.expect(page.locator(".conveying-view canvas").first).to_be_visible(
                    timeout=30000
                )
                assert (
                    page.locator(".conveying-table tr").count() == 1 + 2 * 5
                )  # header, both designs x 5 nodes
                page.screenshot(path=str(tmp_path / "conveying.png"))
            finally:
                b.close()
    finally:
        proc.terminate()
        proc.wait(10)
        log.close()
