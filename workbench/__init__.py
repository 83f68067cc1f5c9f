"""Feeder workbench: inverse dynamics and dynamic structural modification of linear vibratory
feeders."""

__version__ = "0.1.0"
