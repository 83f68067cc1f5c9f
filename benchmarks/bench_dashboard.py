"""Dashboard, click to result, in a real browser: solve, study, trade-off, robustness, sweep.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_dashboard.py [--repeat N]
        [--samples 1000]

Starts the dashboard on a free loopback port (sessions in a temporary folder), drives
Debian's chromium with Playwright and times each click on a run button until the status
line says that run is done (the result tables are filled in the same update).  In order:

1. solve with a fresh worker (its start and imports included: the first click of a session);
2. solve after a one-parameter edit (EI + 1 %: warm worker, a design not seen);
3. solve of a design seen (EI back: the worker's cache);
4. study (warm worker; the original design is in the cache, the modified one is not), then
   the same study again (both in the cache); with ``--repeat``, each later round's study and
   trade-off on a design of its own (EI + 0.3 % a round, solved first);
5. trade-off over the dashboard's default bounds (none, 4, 3, 2, 1.5: every bounded DSM
   computed, the cache holding the unbounded one from the study), then again;
6. robustness of ``--samples`` samples (the page's default tolerances, both designs);
7. sweep over the page's default grid (frequency 30:40:3, a solve at each point).

Prints each figure with the load average and the browser's CPU over it (all chromium
processes, from /proc: in a browser without a GPU, an animation on the page takes a core
from the worker), then the five kinds' figures against the limits in ``LIMITS`` (the
slowest each may be on a quiet machine) with their ratios.  The figures depend on the
machine's load (2 cores shared here).
"""

from __future__ import annotations

import argparse
import os
import re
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


# the slowest click to result each kind may take on a quiet machine [s]
LIMITS = {"solve": 0.65, "study": 1.4, "tradeoff": 1.9, "robustness": 19.5, "sweep": 1.9}


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def load():
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def browser_cpu() -> float:
    """CPU seconds used so far by every chromium process (from /proc; 0 elsewhere)."""
    total = 0.0
    tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    for pid in os.listdir("/proc") if os.path.isdir("/proc") else []:
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/comm") as fh:
                if "chrom" not in fh.read():
                    continue
            with open(f"/proc/{pid}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / tick
        except (OSError, IndexError, ValueError):
            continue
    return total


# arms window.__benchResult: a promise of the status text once it has changed and says
# "<kind> done" or "failed", from MutationObservers on the status pane and its shadow roots,
# so the page is not polled (a look every 50 ms from here, each a deep query of the page,
# took CPU from the worker; a user's browser only waits)
ARM_RESULT = """([el, kind, timeout]) => {
  const walk = n => (n.shadowRoot ? walk(n.shadowRoot) : '') +
    Array.from(n.childNodes).map(c => c.nodeType === 3 ? c.textContent :
      (c.tagName === 'STYLE' ? '' : walk(c))).join('');
  window.__benchResult = new Promise(resolve => {
    const seen = new Set(), observers = [];
    let changed = false, last = walk(el);
    const roots = () => {
      const out = [el], stack = [el];
      while (stack.length) {
        const x = stack.pop();
        if (x.shadowRoot) { out.push(x.shadowRoot); stack.push(x.shadowRoot); }
        for (const c of x.children || []) stack.push(c);
      }
      return out;
    };
    const done = text => { observers.forEach(o => o.disconnect()); resolve(text); };
    const watch = () => {
      for (const r of roots()) if (!seen.has(r)) {
        seen.add(r);
        const o = new MutationObserver(check);
        o.observe(r, {subtree: true, childList: true, characterData: true});
        observers.push(o);
      }
    };
    function check() {
      const text = walk(el);
      changed = changed || text !== last;
      last = text;
      if (changed && (text.includes(kind + ' done') || text.includes(kind + ' failed'))) done(text);
      else watch();  // a re-rendered pane brings new shadow roots
    }
    watch();
    setTimeout(() => done('timeout: ' + walk(el)), timeout);
  });
}"""


def click_to_result(page, kind, timeout=600.0):
    """Seconds from the click on ``Run kind`` to the status line's "<kind> done", and the
    server's own figure on that line (from the job's start to its result handed to the page,
    before the browser draws it)."""
    status = page.locator(".run-status").first.element_handle()
    page.evaluate(ARM_RESULT, [status, kind, timeout * 1000])  # before the click
    t0 = time.perf_counter()
    page.locator(f".run-{kind} button").click()
    text = page.evaluate("() => window.__benchResult")  # awaits the promise
    sec = time.perf_counter() - t0
    if text.startswith("timeout: "):
        raise TimeoutError(f"{kind}: no result within {timeout:g} s ({text!r})")
    if f"{kind} failed" in text:
        raise RuntimeError(text)
    server = re.search(rf"{kind} done in ([0-9.]+) s", text)
    return sec, float(server.group(1)) if server else float("nan")


def set_input(page, css, value):
    box = page.locator(f"{css} input").first
    box.fill(str(value))
    box.press("Enter")
    time.sleep(0.5)  # the field's change reaches the server before the click


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=1, help="rounds of the edit/study/trade-off")
    ap.add_argument("--samples", type=int, default=1000, help="the robustness run's samples")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    tmp = Path(tempfile.mkdtemp(prefix="feeder-bench-dashboard-"))
    port = free_port()
    log = open(tmp / "server.log", "w")
    # no redefinition store (workbench.store): the first solve is a fresh worker's cold one
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    env["WORKBENCH_CACHE_DIR"] = ""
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
        env=env,
    )
    rows = []

    cpu_mark = [0.0]

    def note(what, timed, kind=None):
        sec, server = timed
        target = LIMITS.get(kind)
        tail = f"  (<= {target:g} s: {'met' if sec <= target else 'NOT met'})" if target else ""
        rows.append((what, sec, kind, load()))
        used = browser_cpu() - cpu_mark[0]  # since the click (``clicked``), the render included
        print(
            f"  {what:<58s} {sec:7.2f} s (server {server:5.2f})   load {load()}   browser "
            f"{used / sec:.2f} core{tail}",
            flush=True,
        )

    def clicked(kind):
        cpu_mark[0] = browser_cpu()
        return click_to_result(page, kind)

    try:
        for _ in range(300):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.2)
        print(f"load average before: {load()} ({os.cpu_count()} cores)")
        with sync_playwright() as p:
            b = p.chromium.launch(
                executable_path=shutil.which("chromium"), args=ARGS, headless=True
            )
            page = b.new_page(viewport={"width": 1600, "height": 1000})
            page.goto(f"http://127.0.0.1:{port}/")
            page.wait_for_selector(".run-study", timeout=120000)
            time.sleep(2.0)
            c0 = browser_cpu()
            time.sleep(3.0)
            print(f"  browser idle: {(browser_cpu() - c0) / 3.0:.3f} core", flush=True)
            note("solve, fresh worker (first click)", clicked("solve"))
            for r in range(args.repeat):
                ei = 1.93e5 * (1.01 + 0.01 * r)
                set_input(page, ".f-EI", f"{ei:.6g}")
                note(
                    f"solve after an edit (EI = {ei:.4g}), warm worker",
                    clicked("solve"),
                    "solve",
                )
                set_input(page, ".f-EI", "1.93e5")
                note("solve of a design seen (cache)", clicked("solve"), "solve")
                if r:  # a design of its own for the round's study and trade-off (cold DSMs)
                    ei = 1.93e5 * (1 + 0.003 * r)
                    set_input(page, ".f-EI", f"{ei:.6g}")
                    note(f"solve of the round's design (EI = {ei:.4g})", clicked("solve"))
                note("study, warm worker", clicked("study"), "study")
                note("the same study again (cache)", clicked("study"), "study")
                note("trade-off (bounds none, 4, 3, 2, 1.5)", clicked("tradeoff"), "tradeoff")
                note("the same trade-off again (cache)", clicked("tradeoff"))
            page.locator(".run-settings-toggle button").click()  # folded by default
            set_input(page, ".rb-samples", args.samples)
            for _ in range(args.repeat):
                note(
                    f"robustness, {args.samples} samples (stiffness 5 %, both designs)",
                    clicked("robustness"),
                    "robustness",
                )
                note("sweep (frequency 30:40:3, a solve each)", clicked("sweep"), "sweep")
            b.close()
    finally:
        server.terminate()
        server.wait(20)
        log.close()
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"load average after: {load()}")
    print("click to result against the limits (the kind's slowest on a quiet machine):")
    for kind, limit in LIMITS.items():
        for what, sec, k, at in rows:
            if k == kind:
                print(f"  {what:<58s} {sec:6.2f} / {limit:5.2f} s = {sec / limit:4.2f}   load {at}")


if __name__ == "__main__":
    main()
