"""Screenshots of every tab of the dashboard at two window sizes, and the rerun viewer's CPU.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/dashboard_screens.py \
        [--out docs] [--sizes 1366x768,1920x1080] [--cpu-seconds 10]

Starts the dashboard on a free loopback port (sessions in a temporary folder), drives Debian's
chromium with Playwright through a solve, a study, a trade-off, a robustness run and a sweep,
compares the solve with the study, and writes ``dashboard-WxH-TAB.png`` for every main tab,
every figure tab and the sidebar's feeder fields, at each size (the README's and method.md's
``dashboard-study.png``, ``dashboard-figures.png`` and ``dashboard-3d.png`` are the first
size's).  With ``--cpu-seconds`` above 0 it then samples the CPU time of the dashboard server
(its children included: workers, and any rerun process) and of the browser: with the page on
the rerun tab, then on another tab (the iframe is then not in the page).  Prints the
figures; they depend on the machine's load.
"""

from __future__ import annotations

import argparse
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_share(procs, seconds):
    """CPU time of ``procs`` (and their children) over ``seconds`` of wall time, as a share of
    one core."""
    import psutil

    def total():
        t = 0.0
        for p in procs:
            for q in [p, *p.children(recursive=True)]:
                try:
                    c = q.cpu_times()
                    t += c.user + c.system
                except psutil.NoSuchProcess:
                    pass
        return t

    a = total()
    time.sleep(seconds)
    return (total() - a) / seconds


FIGURE_TABS = (
    ("Forces (Fig. 5)", "figures"),
    ("Imposed (Fig. 6)", "figures-imposed"),
    ("Non-imposed (Fig. 7)", "figures-nonimposed"),
    ("Poles (Fig. 4)", "figures-poles"),
    ("Tray nodes (Fig. 8)", "figures-nodes"),
    ("Rotations (Fig. 9)", "figures-rotations"),
    ("RMS (Fig. 10)", "figures-rms"),
    ("Forces, optimal", "figures-optimal"),
    ("Harmonics (Fig. 3b)", "figures-harmonics"),
    ("Conveying", "figures-conveying"),
    ("Robustness", "figures-robustness"),
    ("Sweep", "figures-sweep"),
)


def tab_of(page, name):
    """The tab (main or figure) called ``name``, not a button of that name."""
    return page.locator(f".bk-tab:text-is('{name}')").first


def done(page, kind, timeout=300000):
    page.wait_for_selector(f".run-status >> text={kind} done", timeout=timeout)


def runs(page):
    """Every job kind once, and the solve compared with the study."""
    for kind in ("solve", "study"):
        page.locator(f".run-{kind} button").click()
        done(page, kind)
    page.locator(".run-settings-toggle button").click()
    box = page.locator(".tradeoff-ratios input").first
    box.fill("none, 3")
    box.press("Enter")
    time.sleep(0.5)
    for kind in ("tradeoff", "robustness", "sweep"):
        page.locator(f".run-{kind} button").click()
        done(page, kind)
    page.locator(".run-settings-toggle button").click()
    tab_of(page, "Compare runs").click()
    page.locator(".compare-a select").select_option(label="unsaved 1 solve")
    page.locator(".compare-b select").select_option(label="unsaved 2 study")
    page.locator(".compare button").click()
    page.wait_for_selector(".compare-figures canvas", timeout=60000)


def shoot_all(page, out, size):
    """One screenshot per main tab, per figure tab and of the sidebar's feeder fields."""

    def shot(name):
        page.screenshot(path=str(out / f"dashboard-{size}-{name}.png"))

    tab_of(page, "Tables").click()
    time.sleep(1)
    shot("study")
    page.locator(".tradeoff").first.scroll_into_view_if_needed()
    time.sleep(1)
    shot("tradeoff")
    tab_of(page, "Figures").click()
    for tab, name in FIGURE_TABS:
        tab_of(page, tab).click()
        time.sleep(2)
        shot(name)
    tab_of(page, "Compare runs").click()
    time.sleep(2)
    shot("compare")
    tab_of(page, "Export forces").click()
    time.sleep(1)
    shot("export")
    tab_of(page, "3D view").click()
    page.frame_locator(".scene-frame iframe").get_by_text("Connected").wait_for(timeout=60000)
    time.sleep(4)
    shot("3d")
    tab_of(page, "Time series (rerun)").click()
    if page.locator(".rerun-frame iframe").count() == 0:
        page.locator(".rerun-open button").click()
        page.wait_for_selector(
            ".run-status >> text=rerun viewer at http://127.0.0.1", timeout=90000
        )
    time.sleep(10)
    shot("rerun")
    tab_of(page, "Tables").click()
    cards = (("act-card", "Actuators"), ("sup-card", "Supports"), ("nm-card", "Nodal masses"))
    for css, title in cards:
        page.locator(f".{css}").get_by_text(title).first.click()
    # a card's fields arrive once it is opened
    page.wait_for_selector(".act-a1-mass input", timeout=30000)
    page.wait_for_selector(".nm-1 input", timeout=30000)
    page.locator(".act-card").first.scroll_into_view_if_needed()
    time.sleep(1)
    shot("sidebar-feeder")
    for css, title in cards:
        page.locator(f".{css}").get_by_text(title).first.click()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "docs"))
    ap.add_argument("--sizes", default="1366x768,1920x1080")
    ap.add_argument("--cpu-seconds", type=float, default=10.0)
    args = ap.parse_args()
    import psutil
    from playwright.sync_api import sync_playwright

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="feeder-screens-"))
    port = free_port()
    log = open(tmp / "server.log", "w")
    server = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "workbench",
            "serve",
            "--port",
            str(port),
            "--sessions-root",
            str(tmp / "sessions"),
        ],
        cwd=ROOT,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        for _ in range(300):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.2)
        with sync_playwright() as p:
            b = p.chromium.launch(
                executable_path=shutil.which("chromium"), args=ARGS, headless=True
            )
            sizes = [tuple(int(x) for x in wh.split("x")) for wh in args.sizes.split(",")]
            page = b.new_page(viewport={"width": sizes[0][0], "height": sizes[0][1]})
            page.goto(f"http://127.0.0.1:{port}/")
            page.wait_for_selector(".run-study", timeout=60000)
            runs(page)
            for w, h in sizes:
                page.set_viewport_size({"width": w, "height": h})
                time.sleep(1)
                shoot_all(page, out, f"{w}x{h}")
            first = f"{sizes[0][0]}x{sizes[0][1]}"
            for tab in ("study", "figures", "3d"):
                shutil.copy(out / f"dashboard-{first}-{tab}.png", out / f"dashboard-{tab}.png")
            if args.cpu_seconds <= 0:
                b.close()
                return
            tab_of(page, "Time series (rerun)").click()
            time.sleep(8)
            server_ps = psutil.Process(server.pid)
            rerun_ps = [
                c for c in server_ps.children(recursive=True) if "rerun" in " ".join(c.cmdline())
            ]
            browser_ps = [
                q
                for q in psutil.process_iter(["name"])
                if (q.info["name"] or "").startswith("chrom")
            ]
            shown_v, shown_b = (
                cpu_share([server_ps], args.cpu_seconds),
                cpu_share(browser_ps, args.cpu_seconds),
            )
            tab_of(page, "Tables").click()
            time.sleep(2)
            hidden_v, hidden_b = (
                cpu_share([server_ps], args.cpu_seconds),
                cpu_share(browser_ps, args.cpu_seconds),
            )
            print(f"rerun processes running beside the server: {len(rerun_ps)}")
            print(
                f"dashboard server (with its workers, serving the viewer): {100 * shown_v:.1f} % "
                "of a core with the rerun tab shown, "
                f"{100 * hidden_v:.1f} % with another tab"
            )
            print(
                f"chromium (all its processes): {100 * shown_b:.1f} % of a core with the rerun tab "
                f"shown, {100 * hidden_b:.1f} % with another tab"
            )
            print(f"load average during the measurement: {psutil.getloadavg()}")
            b.close()
    finally:
        server.terminate()
        server.wait(20)
        log.close()
        shutil.rmtree(tmp, ignore_errors=True)
    print("screenshots in", out)


if __name__ == "__main__":
    main()
