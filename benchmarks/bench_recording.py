"""Logging speed of a run into a rerun recording (issue 8): 30,000 samples x 20 series.

.venv/bin/python benchmarks/bench_recording.py [--repeat N]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from workbench.app.recording import write_recording


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    t = np.arange(30000) * 1e-5
    series = {f"bench/s{i}": (t, np.sin((i + 1) * 100 * t)) for i in range(20)}
    with tempfile.TemporaryDirectory() as d:
        write_recording(Path(d) / "warm.rrd", {"w": (t[:10], t[:10])})  # loads the SDK once
        times = []
        for k in range(args.repeat):
            t0 = time.perf_counter()
            write_recording(Path(d) / f"b{k}.rrd", series)
            times.append(time.perf_counter() - t0)
        size = (Path(d) / "b0.rrd").stat().st_size
    print(
        f"30,000 samples x 20 series with send_columns, saved to .rrd: best {min(times) * 1e3:.1f} "
        "ms, "
        f"median {np.median(times) * 1e3:.1f} ms (target 200 ms); file {size / 2**20:.1f} MiB"
    )


if __name__ == "__main__":
    main()
