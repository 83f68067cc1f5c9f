"""The BLAS thread policy (workbench/blas.py) reaches every way in: a plain import, numpy first."""

import os
import subprocess
import sys

import pytest

CODE = (
    "{pre}import workbench.solver.pipeline, numpy, scipy.linalg\n"
    "from threadpoolctl import threadpool_info\n"
    "print(','.join(str(i['num_threads']) for i in threadpool_info() if i['user_api'] == 'blas'))\n"
)


def _threads(pre="", **env):
    base = {
        k: v
        for k, v in os.environ.items()
        if not k.endswith("_NUM_THREADS") and k != "WORKBENCH_BLAS_THREADS"
    }
    r = subprocess.run(
        [sys.executable, "-c", CODE.format(pre=pre)],
        capture_output=True,
        text=True,
        env={**base, **env},
    )
    return r


@pytest.mark.parametrize("pre", ["", "import numpy, scipy.linalg\n"])
def test_import_gives_single_threaded_blas(pre):
    r = _threads(pre)
    assert r.returncode == 0, r.stderr
    counts = [int(c) for c in r.stdout.strip().split(",") if c]
    assert counts and all(c == 1 for c in counts)


def test_override_and_bad_value():
    r = _threads(WORKBENCH_BLAS_THREADS="2")
    assert r.returncode == 0 and set(r.stdout.strip().split(",")) == {"2"}, (r.stdout, r.stderr)
    r = _threads(WORKBENCH_BLAS_THREADS="many")
    assert r.returncode != 0 and "WORKBENCH_BLAS_THREADS" in r.stderr.strip().splitlines()[-1]
