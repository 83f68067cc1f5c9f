"""A run's actuation forces (Eq. 10) as a drive signal: CSV at a chosen sample rate.

The inversion gives the forces f(t) [N] on the simulation grid (step Ts).  A drive needs them
at its own rate: ``resample_forces`` interpolates them linearly (exact for the first-order
hold the simulation applies between steps) onto ``t_k = k / rate`` over the whole run, or
over the last full period of the reference (the steady drive, ``span="period"``, its time
starting at 0, every sample before the period closes: it repeats without a seam when
``rate * T_F`` is a whole number, e.g. 35 Hz at 7 kHz or 14 kHz).  ``forces_csv`` writes
``t [s], f1 [N], ...`` with 9 significant figures.  ``stored_forces`` picks the forces of a
stored run (``runs.SERIES_KEYS``): the last period at the run's own step for ``"period"``.
"""

from __future__ import annotations

import io
import math

import numpy as np

__all__ = ["resample_forces", "forces_csv", "stored_forces", "SPANS"]

SPANS = ("period", "run")


def resample_forces(t, f, rate_hz: float, span: str = "period", period_s: float | None = None):
    """(t_k [s], f(t_k) [N], shape len(t_k) x N_A) at ``rate_hz`` over ``span``.

    Raises ValueError naming the setting when the rate or the span cannot give a signal.
    """
    t = np.asarray(t, float)
    f = np.asarray(f, float)
    if f.ndim == 1:
        f = f[:, None]
    if (
        isinstance(rate_hz, bool)
        or not isinstance(rate_hz, (int, float))
        or not math.isfinite(rate_hz)
        or rate_hz <= 0
    ):
        raise ValueError(f"rate: must be a positive number of samples per second, got {rate_hz!r}")
    if span not in SPANS:
        raise ValueError(f"span: one of {', '.join(SPANS)}, got {span!r}")
    if t.ndim != 1 or f.ndim != 2 or len(t) < 2 or f.shape[0] != len(t):
        raise ValueError(
            f"forces: the run holds no force history (bad array shapes: t {list(t.shape)}, f "
            f"{list(f.shape)})"
        )
    if span == "run":
        n = int(math.floor((t[-1] - t[0]) * rate_hz + 1e-9)) + 1
        tk = t[0] + np.arange(n) / rate_hz
        rel = tk - t[0]
    else:
        if period_s is None or not period_s > 0:
            raise ValueError("span: one steady period needs the reference's period")
        if t[-1] - t[0] < period_s * (1 - 1e-9):
            raise ValueError(
                f"span: the run ({t[-1] - t[0]:.4g} s) is shorter than one period ({period_s:.4g} "
                "s)"
            )
        n = int(math.ceil(period_s * rate_hz - 1e-9))
        if n < 2:
            raise ValueError(
                f"rate: {rate_hz:g} Hz gives fewer than 2 samples per period of {period_s:.6g} s"
            )
        rel = np.arange(n) / rate_hz
        tk = t[-1] - period_s + rel
    out = np.column_stack([np.interp(tk, t, f[:, i]) for i in range(f.shape[1])])
    return rel, out


def stored_forces(arrays, prefix: str = "", span: str = "period"):
    """(t [s], f [N]) of a run's stored series (``runs.SERIES_KEYS``, design ``prefix``) for
    ``span``: the last period at the run's own step (``period_t``, ``period_f``) when the run
    holds it, else the series ``t``, ``f`` (a session's: at the views' resolution)."""
    if span == "period" and prefix + "period_f" in arrays:
        return arrays[prefix + "period_t"], arrays[prefix + "period_f"]
    if prefix + "f" not in arrays:
        raise ValueError(
            f"forces: the run holds no forces for {prefix.rstrip('_') or 'its design'}"
        )
    return arrays[prefix + "t"], arrays[prefix + "f"]


def forces_csv(t, f, names) -> str:
    """CSV text: a header ``t [s],f1 [N],...`` and one row per sample."""
    buf = io.StringIO()
    buf.write(",".join(["t [s]"] + [f"{n} [N]" for n in names]) + "\n")
    np.savetxt(buf, np.column_stack([t, f]), delimiter=",", fmt="%.9g")
    return buf.getvalue()
