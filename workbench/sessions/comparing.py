"""Comparing a saved run with its recomputation: figures, DSM parameters and arrays."""

from __future__ import annotations

import re

import numpy as np


def _numbers(doc, prefix=""):
    """Flatten a JSON summary into {dotted path: number} for comparison."""
    out = {}
    if isinstance(doc, dict):
        for k, v in doc.items():
            if k in ("timings", "seconds"):
                continue
            out.update(_numbers(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.update(_numbers(v, f"{prefix}[{i}]"))
    elif isinstance(doc, (int, float)) and not isinstance(doc, bool):
        out[prefix] = float(doc)
    return out


RTOL = 1e-6  # relative tolerance of the figures (costs, metrics, Table 2) and the arrays
ATOL = 1e-12  # absolute tolerance of the figures (a figure that is 0 up to round-off)
# a DSM parameter's tolerance, as a share of its variable's bound span: the v1-dsm fixture
# recomputed with three OpenBLAS kernels (Haswell, Sandybridge, Prescott) moves the actuator
# masses by up to 1.3e-3 of their span while every homotopy step's cost agrees to 1.3e-14
SPAN_TOL = 5e-3
VARIATION_ATOL = 1e-3  # a Table-2 variation [percentage points]: the residuals' own noise
SHIFT_ATOL = 1e-8  # a spillover's relative shift: 1e-12 is a pole that did not move
TOLERANCES = (
    f"figures and costs within rtol {RTOL:g} of the largest of their kind (atol {ATOL:g}; "
    f"Table 2 variations within {VARIATION_ATOL:g} pp); DSM parameters, and the figures at a "
    "homotopy's own optimum (its drive force, the selection's candidates), within "
    f"{SPAN_TOL:g} x each variable's bound span (upper - lower); arrays within rtol {RTOL:g} "
    "of their peak, on the saved and recomputed series' common time grid"
)
_PARAMETER = re.compile(
    r"(?:^|\.)(?:parameters\.([^.\[]+)\.(?:modified|change)|steps\[\d+\]\.p\.([^.\[]+))$"
)


def _spans(design) -> dict:
    """{DSM variable name: its bound span (upper - lower)} of ``design``."""
    if design is None or design.dsm is None:
        return {}
    return {v.name: float(v.upper) - float(v.lower) for v in design.dsm.variables}


def compare_summaries(
    old: dict,
    new: dict,
    rtol: float = RTOL,
    atol: float = ATOL,
    spans: dict | None = None,
    span_tol: float = SPAN_TOL,
) -> list[str]:
    """Differences beyond tolerance between two run summaries (paths and values).

    A DSM parameter (``parameters.<name>.modified`` or ``.change``, ``dsm.steps[i].p.<name>``)
    whose variable has a span in ``spans`` is compared within ``span_tol`` x that span: the
    homotopy's objective is nearly flat along some directions (the nodal masses, the actuator
    masses that the free strokes absorb), so another CPU's rounding (another BLAS kernel)
    moves the parameters along them while every step's cost agrees to 1e-14.  Everything else
    (costs, metrics, Table 2) within ``rtol`` (and ``atol``)."""
    a, b = _numbers(old), _numbers(new)
    spans = spans or {}
    diffs = []
    # a figure is compared at the scale of its kind (its key with the indices and numbers
    # dropped: every phi's error, every pole): a rotation the symmetry keeps at 1e-11 deg,
    # or a triple pole split by round-off, is noise at the scale of its kind
    group = {}
    for k, v in b.items():
        g = re.sub(r"\d+", "#", k)
        group[g] = max(group.get(g, 0.0), abs(v))
    for k in sorted(set(a) | set(b)):
        if k not in a:
            continue  # a figure newer than the saved run (e.g. its "conveying") is no difference
        if k not in b:
            diffs.append(f"{k}: only in the saved run")
            continue
        m = _PARAMETER.search(k)
        name = m and (m.group(1) or m.group(2))
        if name in spans:
            tol = span_tol * spans[name]
            if abs(a[k] - b[k]) > tol:
                diffs.append(
                    f"{k}: saved {a[k]:.9g}, recomputed {b[k]:.9g} (beyond {tol:.3g}, "
                    f"{span_tol:g} of its bound span)"
                )
        else:
            x, y = a[k], b[k]
            if _IMAG_PART.search(k):  # a conjugate pair's order is round-off
                x, y = abs(x), abs(y)
            tol = max(atol, rtol * group.get(re.sub(r"\d+", "#", k), 0.0))
            if k.endswith("variation_pct"):
                tol = max(tol, VARIATION_ATOL)
            elif ".comparison.forces.before" in k or k.startswith("selection.candidates["):
                # evaluated at a homotopy's own optimum (the chosen one, or a candidate the
                # selection measured), which moves along the flat directions as the DSM
                # parameters do (SPAN_TOL): compared at that share
                tol = max(tol, span_tol * abs(y))
            elif k.endswith("relative_shift"):
                tol = max(tol, SHIFT_ATOL)
            if not np.isclose(x, y, rtol=rtol, atol=tol):
                diffs.append(f"{k}: saved {a[k]:.9g}, recomputed {b[k]:.9g}")
    return diffs


# the imaginary part of a pole or zero ([re, im] in the documents)
_IMAG_PART = re.compile(r"(poles|zeros|exact|stabilized)(\[\d+\])?\[1\]$")


def _same_grid(old: dict, new: dict, a) -> bool:
    """False when ``a``'s time grid (a ``t`` or ``*_t`` series of its length) differs between
    the two runs (a column's peak decimated one sample apart), else True."""
    for tk in old:
        if (tk == "t" or tk.endswith("_t")) and tk in new and np.ndim(a) >= 1:
            ta, tb = np.asarray(old[tk], float), np.asarray(new[tk], float)
            if len(ta) == len(a) and ta.shape == tb.shape and not np.array_equal(ta, tb):
                return False
    return True


def _common_grid(old: dict, new: dict, a, b):
    """Indices into ``a`` and ``b`` at the times both series hold, when they were decimated
    on different grids (a peak one sample apart), else None."""
    if a.ndim == 0 or b.ndim == 0 or a.shape[1:] != b.shape[1:]:
        return None
    for tk in old:
        if (tk == "t" or tk.endswith("_t")) and tk in new:
            if len(old[tk]) == len(a) and len(new[tk]) == len(b):
                _, ia, ib = np.intersect1d(
                    np.asarray(old[tk], float), np.asarray(new[tk], float), return_indices=True
                )
                if len(ia) >= min(len(a), len(b)) // 2:
                    return ia, ib
    return None


def compare_arrays(
    old: dict,
    new: dict,
    rtol: float = RTOL,
    order: list | None = None,
    spans: dict | None = None,
    span_tol: float = SPAN_TOL,
) -> list[str]:
    """Differences between a saved run's arrays and a recomputation's (both as the run
    stores them: the same decimation).  ``p`` (the DSM changes, in the order of the variable
    names ``order``) within ``span_tol`` of each variable's span; labels equal; the rest
    within ``rtol`` of the recomputed peak."""
    diffs = []
    for k in sorted(set(old) | set(new)):
        if k not in old:
            continue  # an array newer than the saved run (e.g. the parts' motion)
        if k not in new:
            diffs.append(f"array {k}: only in the saved run")
            continue
        if np.asarray(new[k]).dtype.kind in "USO":  # labels (e.g. error_labels): equal or not
            sa, sb = [str(x) for x in np.ravel(old[k])], [str(x) for x in np.ravel(new[k])]
            if sa != sb:
                diffs.append(f"array {k}: saved {sa}, recomputed {sb}")
            continue
        a, b = np.asarray(old[k], float), np.asarray(new[k], float)
        if a.shape != b.shape or not _same_grid(old, new, a):
            idx = _common_grid(old, new, a, b)
            if idx is None:
                diffs.append(f"array {k}: saved shape {a.shape}, recomputed {b.shape}")
                continue
            a, b = a[idx[0]], b[idx[1]]
        if not a.size:
            continue
        if k == "p" and order and spans and len(order) == a.size:
            tol = np.array([span_tol * spans.get(n, np.inf) for n in order])
            bad = [n for n, d, t in zip(order, np.abs(a - b), tol, strict=True) if d > t]
            if bad:
                diffs.append(f"array p: {', '.join(bad)} beyond {span_tol:g} of the bound span")
        elif np.abs(a - b).max() > rtol * max(np.abs(b).max(), 1e-300) + 1e-12:
            diffs.append(
                f"array {k}: differs by {np.abs(a - b).max():.3g} (peak {np.abs(b).max():.3g})"
            )
    return diffs
