"""Numbers as a person reads them: units, fixed significant figures, engineering notation.

``eng(1.71e-05, "m")`` gives ``"17.1 µm"``; a value within round-off of zero prints as ``0``
(a mass left at zero by the optimizer is ``4.7e-20`` kg in floating point, not a mass).
Units an SI prefix would make odd (kg, deg, %, 1/s, rad/s) keep their unit and get an exponent
that is a multiple of 3 outside [0.01, 1e4); a mass below 10 g reads in grams. ``snap`` prints
a value within round-off of a bound as the bound. ``scaled`` picks one prefix for a set of
values (an axis, a plot's series), ``eng_all`` prints a set with the noise below :data:`NOISE`
of its largest as 0.  The CLI, the dashboard and the recordings print through here.
"""

from __future__ import annotations

import math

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
    "times",
]

# a figure below this share of the largest of its kind (every phi's error, say) is round-off:
# the rotation a symmetric tray keeps at 1e-12 deg prints as 0
NOISE = 1e-9
# a DSM optimum this share of its bound span from a bound is that bound: the optimizer's
# tolerance, not a design (a 0-3 kg nodal mass left at 9e-7 kg)
SPAN_NOISE = 1e-6

PREFIXED = ("m", "N", "s", "N/m", "N m^2", "N m²", "Hz", "W", "g")
_PREFIX = {-12: "p", -9: "n", -6: "µ", -3: "m", 0: "", 3: "k", 6: "M", 9: "G"}


def _mantissa(x: float, sig: int) -> tuple[float, int]:
    """x = m * 10**e3 with e3 a multiple of 3 and 1 <= |m| < 1000 (after rounding to ``sig``)."""
    e = math.floor(math.log10(abs(x)))
    r = round(x, sig - 1 - e)  # rounding may carry to the next decade (999.7 -> 1000)
    e = math.floor(math.log10(abs(r)))
    e3 = 3 * math.floor(e / 3)
    return r / 10.0**e3, e3


def _digits(m: float, sig: int) -> str:
    lead = math.floor(math.log10(abs(m))) + 1 if m else 1
    return f"{m:.{max(sig - lead, 0)}f}"


def eng(x, unit: str = "", sig: int = 3, zero: float = 1e-15) -> str:
    """``x`` with ``sig`` significant figures, an SI prefix (or an engineering exponent) and its
    unit.

    ``zero``: |x| below it prints as ``0`` (round-off, not a value).
    """
    if x is None:
        return "-"
    x = float(x)
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return ("-" if x < 0 else "") + "inf" + (f" {unit}" if unit else "")
    if abs(x) < zero:
        return "0" + (f" {unit}" if unit else "")
    if unit == "kg" and abs(x) < 1e-2:  # a few grams read as grams, not as 7.03e-3 kg
        return eng(1e3 * x, "g", sig, 1e3 * zero)
    m, e3 = _mantissa(x, sig)
    if unit in PREFIXED and e3 in _PREFIX:
        return f"{_digits(m, sig)} {_PREFIX[e3]}{unit}"
    if 1e-2 <= abs(x) < 1e4:
        e = math.floor(math.log10(abs(x)))
        text = f"{round(x, sig - 1 - e):.{max(sig - 1 - e, 0)}f}"
    else:
        text = f"{_digits(m, sig)}e{e3}"
    return text + (f" {unit}" if unit else "")


def noise_free(values, share: float = NOISE) -> list:
    """``values`` with those below ``share`` of their largest |value| set to 0."""
    vals = [float(v) for v in values]
    top = max((abs(v) for v in vals if math.isfinite(v)), default=0.0)
    return [0.0 if math.isfinite(v) and abs(v) < share * top else v for v in vals]


def snap(value: float, *bounds: float, rtol: float = 1e-9) -> float:
    """``value``, or the bound it lies within round-off of (``rtol`` of the bounds' scale)."""
    scale = max([abs(b) for b in bounds if b is not None] + [abs(value), 1e-300])
    for b in bounds:
        if b is not None and abs(value - b) <= rtol * scale:
            return float(b)
    return float(value)


def eng_all(values, unit: str = "", sig: int = 3, share: float = NOISE) -> list[str]:
    """``eng`` of each of ``values``, those below ``share`` of their largest |value| as 0
    (figures of one kind: a symmetric tray's rotation at 1e-15 deg beside 0.04 deg)."""
    return [eng(v, unit, sig) for v in noise_free(values, share)]


def scaled(values, unit: str) -> tuple[float, str]:
    """(factor, prefixed unit) that puts the largest finite |value| of ``values`` in
    [1, 1000): ``scaled([7e-4, 2e-4], "m")`` is ``(1e6, "µm")``.  Units without prefixes
    (deg, %, kg) keep factor 1."""
    top = max((abs(float(v)) for v in values if math.isfinite(float(v))), default=0.0)
    if unit not in PREFIXED or top == 0.0:
        return 1.0, unit
    e3 = 3 * math.floor(math.log10(top) / 3)
    e3 = min(max(e3, min(_PREFIX)), max(_PREFIX))
    return 10.0 ** (-e3), f"{_PREFIX[e3]}{unit}"


def dsm_value(row: dict) -> float:
    """A Table-1 row's modified value as shown: within round-off of a bound or of the original
    (``snap``), or within :data:`SPAN_NOISE` of the bound span from a bound, that value."""
    lo, hi = row.get("lower"), row.get("upper")
    mod = snap(row["modified"], lo, hi, row.get("original"))
    if lo is None or hi is None or not abs(hi - lo):
        return mod
    near = min((lo, hi), key=lambda b: abs(mod - b))
    return float(near) if abs(mod - near) <= SPAN_NOISE * abs(hi - lo) else mod


def times(ratio) -> str:
    """A floor ratio (the modified design's over the original's) as ``x1.42``; None: the
    original design has no floor (0) to be a multiple of."""
    return "no floor" if ratio is None else f"x{ratio:.2f}"
