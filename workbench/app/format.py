"""Numbers as a person reads them on the page: the project's one format (``workbench.format``)."""

from ..format import (
    NOISE,
    PREFIXED,
    SPAN_NOISE,
    dsm_value,
    eng,
    eng_all,
    noise_free,
    scaled,
    snap,
)

__all__ = [
    "NOISE",
    "PREFIXED",
    "SPAN_NOISE",
    "dsm_value",
    "eng",
    "eng_all",
    "noise_free",
    "scaled",
    "snap",
]
