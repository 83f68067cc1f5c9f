"""The BLAS thread policy (workbench/blas.py): importing the package changes nothing in the
process; the entry points (the CLI, a dashboard worker, a Dask worker) apply it, numpy loaded
before or after."""

import os
import subprocess
import sys

import pytest

THREADS = (
    "from threadpoolctl import threadpool_info\n"
    "print(','.join(str(i['num_threads']) for i in threadpool_info() if i['user_api'] == 'blas'))\n"
)


def _run(code, **env):
    base = {
        k: v
        for k, v in os.environ.items()
        if not k.endswith("_NUM_THREADS") and k != "WORKBENCH_BLAS_THREADS"
    }
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={**base, **env}
    )


def test_importing_the_workbench_leaves_the_environment_unchanged():
    code = (
        "import os\n"
        "before = dict(os.environ)\n"
        "import workbench, workbench.solver, workbench.solver.pipeline.solving\n"
        "import workbench.solver.dsm.study, workbench.cli, workbench.runs, workbench.store\n"
        "import workbench.distributed, workbench.app.runner\n"
        "print(dict(os.environ) == before)\n"
    )
    r = _run(code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "True"


@pytest.mark.parametrize("pre", ["", "import numpy, scipy.linalg\n"])
def test_the_cli_entry_point_gives_single_threaded_blas_here_and_to_its_children(pre):
    code = (
        f"{pre}import os, workbench.cli\n"
        "workbench.cli.main(['--help'])\n"
        "import numpy, scipy.linalg\n"
        "print(os.environ['OPENBLAS_NUM_THREADS'], end=' ')\n" + THREADS
    )
    r = _run(code)
    assert r.returncode == 0, r.stderr
    env, counts = r.stdout.strip().splitlines()[-1].split(" ")
    assert env == "1"  # what a spawned worker or Dask process inherits
    assert counts and all(int(c) == 1 for c in counts.split(","))


@pytest.mark.parametrize(
    "entry", ["workbench.distributed.clusters._warm()", "workbench.blas.apply()"]
)
def test_a_worker_setup_gives_single_threaded_blas(entry):
    code = f"import numpy, workbench.blas, workbench.distributed.clusters\n{entry}\n" + THREADS
    r = _run(code)
    assert r.returncode == 0, r.stderr
    counts = [int(c) for c in r.stdout.strip().split(",") if c]
    assert counts and all(c == 1 for c in counts)


def test_the_dashboard_worker_applies_the_policy_at_its_start():
    import inspect

    from workbench.app import runner

    source = inspect.getsource(runner._worker_main)
    assert "blas.apply()" in source.split("from workbench.runs import")[0]


def test_override_and_bad_value():
    code = "import workbench.blas, numpy\nworkbench.blas.apply()\n" + THREADS
    r = _run(code, WORKBENCH_BLAS_THREADS="2")
    assert r.returncode == 0 and set(r.stdout.strip().split(",")) == {"2"}, (r.stdout, r.stderr)
    r = _run(code, WORKBENCH_BLAS_THREADS="many")
    assert r.returncode != 0 and "WORKBENCH_BLAS_THREADS" in r.stderr.strip().splitlines()[-1]
    r = _run("import workbench.cli\nworkbench.cli.main(['--help'])\n", WORKBENCH_BLAS_THREADS="0")
    assert r.returncode != 0 and "WORKBENCH_BLAS_THREADS" in r.stderr.strip().splitlines()[-1]
