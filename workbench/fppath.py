"""The floating-point path a run was computed on: BLAS kernels and numpy's dispatch.

OpenBLAS and numpy pick their kernels by the CPU at run time (AVX-512 on one machine, AVX2 on
another), so the last bits of a result differ between machines.  Every result of the
workbench is a continuous function of the design (the redefinition is a closed form, Eqs.
8-9), so such a difference stays at round-off: a run records its path (:func:`describe`) and a
replay compares at a stated tolerance (``sessions.RTOL``) whatever the kernels.  Nothing here
changes the process.
"""

from __future__ import annotations

import platform

__all__ = ["describe"]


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
