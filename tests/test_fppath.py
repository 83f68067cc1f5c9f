"""The pinned floating-point path (workbench/fppath.py): set before numpy loads, inherited by
children, left alone on request or when numpy came first."""

import os
import subprocess
import sys

import pytest

from workbench.fppath import pinned_possible

PROBE = (
    "import {first}\n"
    "import os, numpy, scipy.linalg\n"
    "from threadpoolctl import threadpool_info\n"
    "from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__\n"
    "print(os.environ.get('OPENBLAS_CORETYPE'))\n"
    "print(sorted({{i.get('architecture') for i in threadpool_info() if i.get('architecture')}}))\n"
    "print(sorted(k for k in __cpu_dispatch__ if __cpu_features__.get(k)))\n"
)


def probe(first="workbench", **env):
    e = {
        k: v
        for k, v in os.environ.items()
        if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")
    }
    e.update(env)
    r = subprocess.run(
        [sys.executable, "-c", PROBE.format(first=first)],
        capture_output=True,
        text=True,
        env=e,
        check=True,
    )
    return r.stdout.splitlines()


@pytest.mark.skipif(not pinned_possible(), reason="not an x86-64 CPU with AVX2 and FMA")
def test_importing_workbench_first_pins_both_libraries_to_avx2():
    core, archs, dispatch = probe()
    assert core == "Haswell" and archs == "['Haswell']"
    assert "X86_V4" not in dispatch and not any("AVX512" in d for d in dispatch)


def test_native_and_numpy_first_leave_the_libraries_alone():
    assert probe(WORKBENCH_FP_PATH="native")[0] == "None"
    assert probe(first="numpy, workbench")[0] == "None"


def test_the_path_is_inherited_by_child_processes():
    code = (
        "import workbench, subprocess, sys\n"
        "child = 'import os; print(os.environ.get(\"OPENBLAS_CORETYPE\"))'\n"
        "r = subprocess.run([sys.executable, '-c', child], capture_output=True, text=True)\n"
        "print(r.stdout.strip())\n"
    )
    e = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=e, check=True
    ).stdout
    assert out.strip() == ("Haswell" if pinned_possible() else "None")


@pytest.mark.skipif(not pinned_possible(), reason="not an x86-64 CPU with AVX2 and FMA")
def test_the_test_processes_themselves_run_the_pinned_path():
    """conftest imports the workbench before numpy, so every figure the suite checks was
    computed on the pinned path (else a machine with AVX-512 would check other numbers)."""
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info

    if os.environ.get("WORKBENCH_FP_PATH", "").lower() == "native":
        pytest.skip("the native path was asked for")
    archs = {i.get("architecture") for i in threadpool_info() if i.get("architecture")}
    assert archs == {"Haswell"}
    from numpy._core._multiarray_umath import __cpu_features__

    # (a feature named in NPY_DISABLE_CPU_FEATURES reads as absent)
    assert not any(__cpu_features__.get(k) for k in ("X86_V4", "AVX512_ICL", "AVX512_SPR"))
