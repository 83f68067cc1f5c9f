"""The allocator policy (workbench/allocator.py): with it, a run's fresh large arrays reuse
the freed memory instead of faulting new pages in; an entry point applies it."""

import subprocess
import sys

import pytest

CYCLES = (
    "import resource, numpy as np\n"
    "def cycle():\n"
    "    a = np.empty((30001, 14)); a.fill(1.0); b = np.empty((30001, 14)); b.fill(2.0)\n"
    "    return float(a[-1, -1] + b[-1, -1])\n"
    "cycle()\n"
    "f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt\n"
    "for _ in range(10):\n"
    "    cycle()\n"
    "print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)\n"
)


def _faults(prefix: str) -> int:
    out = subprocess.run([sys.executable, "-c", prefix + CYCLES], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return int(out.stdout.split()[-1])


def test_fresh_large_arrays_reuse_the_freed_pages_under_the_policy():
    from workbench import allocator

    if not allocator.apply():
        pytest.skip("not glibc: the policy leaves the allocator alone")
    # 10 cycles of two 3.4 MB arrays: about 8 thousand pages faulted in again without it
    without = _faults("")
    with_policy = _faults("from workbench import allocator; assert allocator.apply()\n")
    via_entry = _faults("from workbench import blas; blas.apply()\n")
    assert without > 2000, without
    assert with_policy < 0.05 * without and via_entry < 0.05 * without, (with_policy, via_entry)
