"""The floating-point path (workbench/fppath.py): importing the workbench leaves the kernels
alone, the path is described for the run records, and a solve on other OpenBLAS kernels gives
the same figures to round-off (the redefinition is a closed form)."""

import json
import os
import subprocess
import sys

import pytest

from workbench.fppath import describe

PROBE = (
    "import os\n"
    "before = {k: os.environ.get(k) for k in ('OPENBLAS_CORETYPE', 'NPY_DISABLE_CPU_FEATURES')}\n"
    "import workbench, workbench.cli\n"
    "after = {k: os.environ.get(k) for k in before}\n"
    "print(before == after)\n"
)


def test_importing_the_workbench_pins_no_kernels():
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
    r = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, check=True
    )
    assert r.stdout.strip() == "True"


def test_the_path_is_described():
    d = describe()
    assert "blas " in d and "numpy " in d and "?" not in d.split("blas ")[1].split(",")[0]


SOLVE = (
    "import json, sys\n"
    "from workbench.modelfile import load_model\n"
    "from workbench.solver.pipeline.solving import solve\n"
    "r = solve(load_model(sys.argv[1]))\n"
    "m = r.metrics\n"
    "print(json.dumps({'e': {k: m.errors[k]['rms'] for k in ('y1', 'y2', 'y3', 'y4', 'xt')},\n"
    "  'f': {k: v['rms'] for k, v in m.forces.items()}, 'yt': m.summary['max_e_yt'],\n"
    "  'S': r.redefinition.S_tilde.ravel().tolist()}))\n"
)


@pytest.mark.skipif(
    not os.uname().machine.startswith(("x86_64", "amd64")), reason="OpenBLAS x86 kernels"
)
def test_other_openblas_kernels_give_the_same_figures(paper_design):
    from pathlib import Path

    model = str(Path(__file__).resolve().parents[1] / "models" / "paper-feeder.toml")
    out = {}
    for core in ("Haswell", "Sandybridge", "Prescott"):
        env = {**os.environ, "OPENBLAS_CORETYPE": core, "OPENBLAS_NUM_THREADS": "1"}
        r = subprocess.run(
            [sys.executable, "-c", SOLVE, model], capture_output=True, text=True, env=env
        )
        assert r.returncode == 0, r.stderr[-2000:]
        out[core] = json.loads(r.stdout)
    ref = out["Haswell"]
    amp = paper_design.reference.amplitude
    for core, doc in out.items():
        # an error is a small difference of motions: to 1e-8 of the motion's amplitude
        for k, v in doc["e"].items():
            assert v == pytest.approx(ref["e"][k], rel=1e-6, abs=1e-8 * amp), (core, k)
        for k, v in doc["f"].items():
            assert v == pytest.approx(ref["f"][k], rel=1e-6), (core, k)
        assert doc["yt"] == pytest.approx(ref["yt"], rel=1e-6)
        assert doc["S"] == pytest.approx(ref["S"], rel=1e-6, abs=1e-9), core
