"""Feeder workbench: inverse dynamics and dynamic structural modification of linear vibratory
feeders."""

__version__ = "0.1.0"

from . import blas as _blas

_blas.apply()  # single-threaded BLAS for every entry point (workbench/blas.py)
