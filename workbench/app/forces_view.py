"""The forces (Fig. 5): one subplot per actuator, every design on it, zoomable to one period."""

from __future__ import annotations

import numpy as np
import panel as pn
from bokeh.models import Range1d

from .plotting import DASH, PALETTE, fig, pick

__all__ = ["forces_view", "ZOOMS"]

ZOOMS = ("whole run", "last period")


def forces_view(series, period: float, title: str, actuators=(), height=210):
    """Subplots f_1..f_n of ``series`` -- ``(design name, t [s], f [N] of shape (n_t, n))`` --
    sharing one time axis; the zoom buttons show the whole run or its last ``period`` (the
    steady period the export and the metrics read).  ``actuators``: their names, for titles."""
    series = [(name, np.asarray(t, float), np.asarray(f, float)) for name, t, f in series]
    series = [(name, t, f) for name, t, f in series if len(t) and f.ndim == 2 and len(f) == len(t)]
    if not series:
        return pn.pane.HTML("<p>No stored forces in this run.</p>", sizing_mode="stretch_width")
    t_lo = min(float(t[0]) for _, t, _ in series)
    t_hi = max(float(t[-1]) for _, t, _ in series)
    xr = Range1d(t_lo, t_hi)
    n = max(f.shape[1] for _, _, f in series)
    figs = []
    for i in range(n):
        who = f" ({actuators[i]})" if i < len(actuators) else ""
        p = fig(f"f{i + 1}{who}, {title} (Fig. 5)", "t [s]", f"f{i + 1} [kN]", height=height)
        p.x_range = xr
        for j, (name, t, f) in enumerate(series):
            if i >= f.shape[1]:
                continue
            k = pick(len(t), f[:, i])
            p.line(
                t[k],
                f[k, i] / 1e3,
                color=PALETTE[j % len(PALETTE)],
                line_dash=DASH.get(name, "solid"),
                line_width=1.7,
                legend_label=name,
                name=f"f{i + 1} {name}",
            )
        figs.append(p)
    zoom = pn.widgets.RadioButtonGroup(
        options=list(ZOOMS),
        value=ZOOMS[0],
        css_classes=["forces-zoom"],
        color="primary",
        variant="outline",
    )

    def rezoom(event):
        xr.start = max(t_lo, t_hi - period) if event.new == ZOOMS[1] else t_lo
        xr.end = t_hi

    zoom.param.watch(rezoom, "value")
    return pn.Column(
        zoom,
        *(pn.pane.Bokeh(p, sizing_mode="stretch_width") for p in figs),
        sizing_mode="stretch_width",
        css_classes=["forces-view"],
    )
