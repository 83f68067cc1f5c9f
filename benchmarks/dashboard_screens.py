"""Screenshots of the dashboard's tabs (docs/dashboard-*.png) and the rerun viewer's CPU.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/dashboard_screens.py \
        [--out docs] [--cpu-seconds 10]

Starts the dashboard on a free loopback port (sessions in a temporary folder), drives Debian's
chromium with Playwright through a solve and a study, and writes one screenshot per tab.  With
the rerun tab open it then samples the CPU time of the dashboard server (its children
included: workers, and any rerun process) and of the browser for ``--cpu-seconds``: with the
page on the rerun tab, then with the page on another tab (the iframe is then not in the page).
Prints the figures; they depend on the machine's load.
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "docs"))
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
            page = b.new_page(viewport={"width": 1600, "height": 1000})
            page.goto(f"http://127.0.0.1:{port}/")
            page.wait_for_selector(".run-study", timeout=60000)
            page.locator(".run-solve button").click()
            page.wait_for_selector(".run-status >> text=solve done", timeout=180000)
            time.sleep(1)
            page.screenshot(path=str(out / "dashboard-solve.png"))
            page.locator(".run-study button").click()
            page.wait_for_selector(".table2 >> text=max e_yni RMS", timeout=180000)
            time.sleep(1)
            page.screenshot(path=str(out / "dashboard-study.png"))
            page.get_by_text("Figures", exact=True).click()
            for tab, name in (
                ("Forces (Fig. 5)", "figures"),
                ("Non-imposed (Fig. 7)", "figures-nonimposed"),
                ("Poles (Fig. 4)", "figures-poles"),
                ("RMS (Fig. 10)", "figures-rms"),
            ):
                page.get_by_text(tab, exact=True).click()
                time.sleep(2)
                page.screenshot(path=str(out / f"dashboard-{name}.png"))
            page.get_by_text("3D view", exact=True).click()
            frame = page.frame_locator(".scene-frame iframe")
            frame.get_by_text("Connected").wait_for(timeout=60000)
            time.sleep(4)
            page.screenshot(path=str(out / "dashboard-3d.png"))
            page.get_by_text("Export forces", exact=True).click()
            time.sleep(1)
            page.screenshot(path=str(out / "dashboard-export.png"))
            page.get_by_text("Time series (rerun)", exact=True).click()
            page.locator(".rerun-open button").click()
            page.wait_for_selector(
                ".run-status >> text=rerun viewer at http://127.0.0.1", timeout=90000
            )
            time.sleep(12)
            page.screenshot(path=str(out / "dashboard-rerun.png"))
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
            page.get_by_text("Tables", exact=True).click()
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
