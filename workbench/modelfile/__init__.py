"""Feeder model files (TOML): read into :class:`~workbench.solver.model.design.FeederDesign`.

Every field of the file is checked against a schema: a missing required field, an unknown
field or a wrong type raises :class:`ModelFileError` whose message names the field and, when
it can be found, the line of the file.  Value checks (negative mass, node out of range,
bounds) come from the design's own validation and get the same treatment.
"""

from __future__ import annotations

from .limits import (
    MAX_MODEL_BYTES,
    MAX_TOML_DEPTH,
    MAX_TOML_KEYS,
    ModelFileError,
    check_toml_shape,
    read_limited,
    toml_shape,
)
from .loading import load_model, loads_model
from .samples import read_samples_csv, samples_csv
from .schema import SCHEMA
from .writing import dumps_model, reference_markdown

__all__ = [
    "ModelFileError",
    "load_model",
    "loads_model",
    "dumps_model",
    "samples_csv",
    "read_samples_csv",
    "read_limited",
    "reference_markdown",
    "SCHEMA",
    "MAX_MODEL_BYTES",
    "MAX_TOML_DEPTH",
    "MAX_TOML_KEYS",
    "check_toml_shape",
    "toml_shape",
]
