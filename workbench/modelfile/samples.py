"""Measured plant samples (CSV) read with limits, and written back."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from ..solver.model.design import FeederDesign
from ..solver.model.schema import DesignError
from .limits import MAX_SAMPLES_BYTES, MAX_SAMPLES_ROWS, read_limited


def read_samples_csv(
    path: Path, field: str = "reference.samples_file"
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Read one closed period of a shape from a CSV with columns ``t,h``.

    The samples must be uniformly spaced from t = 0, and the last row must close the period
    (t = T with h equal to the first row).  Returns (t, h) without the closing row.
    """
    try:
        text = read_limited(path, MAX_SAMPLES_BYTES)
    except (OSError, UnicodeDecodeError) as exc:
        raise DesignError(field, f"cannot read {path}: {exc}") from None
    rows = []
    header_allowed = True
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        first, header_allowed = header_allowed, False
        if len(row) < 2:
            raise DesignError(field, f"{path} line {lineno}: expected two columns t,h")
        try:
            rows.append((float(row[0]), float(row[1]), lineno))
        except ValueError:
            if first:
                continue  # a header row
            raise DesignError(
                field, f"{path} line {lineno}: not a number: {','.join(row)}"
            ) from None
        if not (math.isfinite(rows[-1][0]) and math.isfinite(rows[-1][1])):
            raise DesignError(field, f"{path} line {lineno}: not a finite number: {','.join(row)}")
        if len(rows) > MAX_SAMPLES_ROWS:
            raise DesignError(field, f"{path}: more than {MAX_SAMPLES_ROWS} rows")
    if len(rows) < 5:
        raise DesignError(
            field, f"{path}: needs at least 5 rows (one closed period), got {len(rows)}"
        )
    t = [r[0] for r in rows]
    h = [r[1] for r in rows]
    if abs(t[0]) > 1e-12:
        raise DesignError(field, f"{path} line {rows[0][2]}: the first sample must be at t = 0")
    dt = (t[-1] - t[0]) / (len(t) - 1)
    if dt <= 0:
        raise DesignError(field, f"{path}: times must increase")
    for (ti, _, ln), k in zip(rows, range(len(rows)), strict=False):
        if abs(ti - k * dt) > 1e-6 * dt + 1e-12:
            raise DesignError(
                field,
                f"{path} line {ln}: samples must be uniformly spaced (expected t = {k * dt:.9g})",
            )
    span = max(h) - min(h)
    if abs(h[-1] - h[0]) > 1e-6 * max(span, 1e-30):
        raise DesignError(
            field,
            f"{path} line {rows[-1][2]}: not periodic: the last row (t = T) must repeat the "
            f"first value ({h[0]:g}), got {h[-1]:g}",
        )
    return tuple(t[:-1]), tuple(h[:-1])


# the multi-start search's settings, which the closed-form redefinition has no use for: a file
# that still sets them loads (they are read and dropped)


def samples_csv(design: FeederDesign) -> str:
    """The CSV of a sampled reference (one closed period), for ``dumps_model``."""
    r = design.reference
    t = list(r.samples_t)
    T = 1.0 / r.frequency_hz
    rows = (
        ["t,h"]
        + [f"{ti!r},{hi!r}" for ti, hi in zip(t, r.samples_h, strict=True)]
        + [f"{T!r},{r.samples_h[0]!r}"]
    )
    return "\n".join(rows) + "\n"
