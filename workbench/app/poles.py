"""The pole maps (Fig. 4): the internal dynamics' poles before and after the redefinition."""

from __future__ import annotations

import numpy as np
import panel as pn
from bokeh.models import ColumnDataSource, LabelSet, Range1d, Span

from ..format import eng
from .plotting import fig

__all__ = ["pole_view", "mark_poles"]


def pole_view(runs, design):
    """The pole maps of Fig. 4 (the slow poles, then every finite pole) of ``runs`` -- ``(name,
    doc, prefix, t)`` -- with -sigma marked."""
    slow_map = fig(
        "Internal dynamics near the imaginary axis (Fig. 4)",
        "Re [1/s]",
        "Im [rad/s]",
    )
    all_map = fig("All finite poles of the internal dynamics", "Re [1/s]", "Im [rad/s]", height=320)
    pole_re, pole_im, beyond = [], [], 0
    for name, doc, _, _ in runs:
        mark_poles(slow_map, doc, name, design)
        mark_poles(all_map, doc, name, design)
        idyn = doc.get("internal_dynamics", {})
        for key in ("exact_poles", "stabilized_poles"):
            pts = np.array(idyn.get(key, []), float).reshape(-1, 2)
            if pts.size:
                slow = np.abs(pts[:, 0]) < 2000
                pole_re.extend(pts[slow, 0])
                pole_im.extend(pts[slow, 1])
                beyond += int((~slow).sum())
    sigma = design.redefinition.sigma
    for p in (slow_map, all_map):
        p.add_layout(
            Span(
                location=-sigma,
                dimension="height",
                line_color="#555555",
                line_dash="dotted",
                line_width=2,
            )
        )
        p.add_layout(Span(location=0, dimension="height", line_color="#999999", line_width=1))
    if pole_re:  # the upper map shows the slow poles; the lower one every pole
        lo, hi = min(min(pole_re), -2 * sigma), max(max(pole_re), 0.0)
        pad = 0.08 * (hi - lo)
        slow_map.x_range = Range1d(lo - pad, hi + 3 * pad)
        ymax = max(np.abs(pole_im).max(), 1.0) * 1.1
        slow_map.y_range = Range1d(-ymax, ymax)
    return pn.Column(
        pn.pane.HTML(
            "<p>x exact poles of Eq. 7, o after the output redefinition; the dotted "
            f"line is -sigma = {eng(-sigma, '1/s')}; "
            "a pole right of 0 (unstable) is ringed and labelled.</p>",
            sizing_mode="stretch_width",
        ),
        pn.pane.Bokeh(slow_map, sizing_mode="stretch_width"),
        pn.pane.HTML(
            f"<p class='poles-beyond'>{beyond} pole(s) with |Re| &ge; 2000 1/s lie "
            "outside the map above; "
            "all of them are in the map below.</p>"
            if beyond
            else "",
            sizing_mode="stretch_width",
        ),
        pn.pane.Bokeh(all_map, sizing_mode="stretch_width"),
        sizing_mode="stretch_width",
    )


def mark_poles(p, doc, name, design):
    """Every finite pole of a design on the map; an unstable one ringed and labelled."""
    idyn = doc.get("internal_dynamics", {})
    filled = name == "modified"
    for key, color, mark in (
        ("exact_poles", "#d62728", "x"),
        ("stabilized_poles", "#1f77b4", "circle"),
    ):
        pts = np.array(idyn.get(key, []), float).reshape(-1, 2)
        if not pts.size:
            continue
        marker = {
            "x": "x" if not filled else "cross",
            "circle": "circle" if not filled else "triangle",
        }[mark]
        p.scatter(
            pts[:, 0],
            pts[:, 1],
            marker=marker,
            size=10,
            color=color,
            fill_alpha=0.0 if not filled else 0.5,
            line_width=2,
            legend_label=f"{key.split('_')[0]} poles, {name}",
            name=f"{key} {name}",
        )
        bad = pts[pts[:, 0] > 0]
        if bad.size:
            p.scatter(
                bad[:, 0],
                bad[:, 1],
                marker="circle",
                size=22,
                fill_alpha=0.0,
                line_color="#000000",
                line_width=2,
                legend_label=f"unstable, {name}",
                name=f"unstable {key} {name}",
            )
            src = ColumnDataSource(
                {
                    "x": bad[:, 0],
                    "y": bad[:, 1],
                    "t": [f"unstable {eng(v, '1/s')}" for v in bad[:, 0]],
                }
            )
            p.add_layout(
                LabelSet(
                    x="x",
                    y="y",
                    text="t",
                    source=src,
                    # leftwards, into the map: an unstable pole sits at its right edge
                    x_offset=-14,
                    y_offset=8 if not filled else -22,
                    text_align="right",
                    text_font_size="10pt",
                    background_fill_color="white",
                    background_fill_alpha=0.8,
                )
            )
            src.data["t"] = [f"{name}: {x}" for x in src.data["t"]]
