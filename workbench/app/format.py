"""Numbers as a person reads them: units, fixed significant figures, engineering notation.

``eng(1.71e-05, "m")`` gives ``"17.1 µm"``; a value within round-off of zero prints as ``0``
(a mass left at zero by the optimizer is ``4.7e-20`` kg in floating point, not a mass).
Units an SI prefix would make odd (kg, deg, %, 1/s, rad/s) keep their unit and get an
exponent that is a multiple of 3 outside [0.01, 1e4).  ``snap`` prints a value within
round-off of a bound as the bound.
"""

from __future__ import annotations

import math

__all__ = ["NOISE", "eng", "noise_free", "snap", "PREFIXED"]

# a figure below this share of the largest of its kind (every phi's error, say) is round-off:
# the rotation a symmetric tray keeps at 1e-12 deg prints as 0
NOISE = 1e-9

PREFIXED = ("m", "N", "s", "N/m", "N m^2", "N m²", "Hz")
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
