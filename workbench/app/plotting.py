"""Bokeh primitives of the dashboard's figures: one palette, axes without exponents, decimation."""

from __future__ import annotations

import numpy as np
from bokeh.models import BasicTickFormatter, Legend
from bokeh.plotting import figure

__all__ = ["PALETTE", "DASH", "fig", "line", "pick"]

PALETTE = [
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#9467bd",
    "#ff7f0e",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
]
DASH = {"original": "solid", "design": "solid", "modified": "dashed"}


def pick(n: int, v=None, target: int = 2500) -> np.ndarray:
    """Indices of a decimated curve that keep its peak (so a figure's maximum is the run's)."""
    step = max(1, n // target)
    idx = np.arange(0, n, step)
    if step > 1 and v is not None and n:
        idx = np.union1d(idx, [int(np.argmax(np.abs(v)))])
    return idx


def fig(title, x_label, y_label, height=430, legend=True):
    """A figure that stretches to its pane, plain tick labels, and its legend beside it."""
    p = figure(
        title=title,
        x_axis_label=x_label,
        y_axis_label=y_label,
        height=height,
        sizing_mode="stretch_width",
        tools="pan,wheel_zoom,box_zoom,reset,save",
    )
    for ax in (p.xaxis, p.yaxis):
        ax.formatter = BasicTickFormatter(use_scientific=False)
    if legend:  # beside the plot, never over the data; a click hides a series
        p.add_layout(Legend(click_policy="hide", label_text_font_size="9pt"), "right")
    return p


def line(p, x, y, color, label, design, name=None):
    """A series of ``design``: solid for the original (or the only) design, dashed modified."""
    p.line(
        x,
        y,
        color=color,
        line_dash=DASH.get(design, "solid"),
        line_width=1.7,
        legend_label=label,
        name=name or label,
    )
