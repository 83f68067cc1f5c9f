"""One floating-point path on every x86-64 machine: the same numbers from the same model file.

The output redefinition (Eqs. 8-9) is a multi-start, penalized, nonconvex search; which local
solution each start reaches depends on rounding at the last bit.  OpenBLAS and numpy pick
their kernels by the CPU at run time (AVX-512 kernels on one machine, AVX2 on another), and
measured on the paper's feeder that alone moved Table 2's max e_yt variation from -46.3 % to
-41.2 % and the replay of a saved session by up to 10 % (an AMD EPYC without AVX-512, with
OpenBLAS's Haswell kernels, against the machine the session was saved on).  A change of a
leaf spring by 1e-8 of itself moves it as much (-38 % to -49 % over eight such changes,
docs/findings.md): the search is that sensitive, so the kernels must be the same for a saved
run to replay.

When the ``workbench`` package is imported before numpy (the CLI, the dashboard and its
worker, the Dask workers it starts, the tests), this module pins both libraries to their
AVX2 + FMA code (OpenBLAS ``Haswell`` kernels, numpy's ``X86_V3`` dispatch, AVX-512 off) on
any x86-64 CPU that has AVX2 and FMA; child processes inherit it.  Where numpy was imported
first, or on another architecture, nothing is changed and :func:`describe` says which path
is in effect, so a run records it and a replay can tell a different path from a different
result.  ``WORKBENCH_FP_PATH=native`` keeps the libraries' own choice.
"""

from __future__ import annotations

import os
import platform
import sys

__all__ = ["ENV", "apply", "describe", "pinned_possible"]

ENV = "WORKBENCH_FP_PATH"
OPENBLAS_CORE = "Haswell"
NUMPY_OFF = ("X86_V4", "AVX512_ICL", "AVX512_SPR")  # numpy 2.4's dispatch targets above AVX2


def _cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def pinned_possible() -> bool:
    """Whether this machine can run the pinned path (x86-64 with AVX2 and FMA)."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    return {"avx2", "fma"} <= _cpu_flags()


def apply() -> bool:
    """Pin the path for this process and its children; True when it took effect."""
    if os.environ.get(ENV, "").strip().lower() == "native":
        return False
    if "numpy" in sys.modules or not pinned_possible():
        return False
    os.environ["OPENBLAS_CORETYPE"] = OPENBLAS_CORE
    off = os.environ.get("NPY_DISABLE_CPU_FEATURES", "").replace(",", " ").split()
    os.environ["NPY_DISABLE_CPU_FEATURES"] = " ".join(dict.fromkeys([*off, *NUMPY_OFF]))
    return True


def describe() -> str:
    """The floating-point path in effect: BLAS kernels and numpy's dispatch (for run records)."""
    parts = []
    try:
        import numpy  # noqa: F401  (its BLAS and scipy's are loaded to be described)
        import scipy.linalg  # noqa: F401
        from threadpoolctl import threadpool_info

        archs = sorted(
            {str(i.get("architecture")) for i in threadpool_info() if i.get("architecture")}
        )
        parts.append("blas " + "/".join(archs) if archs else "blas ?")
    except Exception:  # noqa: BLE001 (a description, never a failure)
        parts.append("blas ?")
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

        on = [k for k in __cpu_dispatch__ if __cpu_features__.get(k)]
        parts.append("numpy " + ("/".join(on) if on else "baseline"))
    except Exception:  # noqa: BLE001
        parts.append("numpy ?")
    return f"{platform.machine()} " + ", ".join(parts)
