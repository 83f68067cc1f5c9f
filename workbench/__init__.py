"""Feeder workbench: inverse dynamics and dynamic structural modification of linear vibratory
feeders."""

__version__ = "0.1.0"

from . import fppath as _fppath

_fppath.apply()  # one set of kernels on every x86-64 machine, before numpy loads (fppath.py)

from . import blas as _blas  # noqa: E402

_blas.apply()  # single-threaded BLAS for every entry point (workbench/blas.py)
