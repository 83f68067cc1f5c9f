"""The Conveying tab: the parts' speed along the tray and each node's phases, from the runs."""

from __future__ import annotations

import panel as pn

from ..format import eng
from .plotting import PALETTE, fig
from .tables import TABLE_CSS

__all__ = ["conveying_tabs"]


def conveying_tabs(docs, design) -> list:
    """The "Conveying" tab: the parts' mean speed along the tray for every design
    on shared axes (the same colour per design as elsewhere), and each node's phase shares
    and largest hop, read from the runs' stored ``conveying`` documents (never recomputed)."""
    docs = [(name, doc["conveying"]) for name, doc, _ in docs if doc.get("conveying")]
    if not docs:
        return []
    spacing = design.beam.length / design.beam.elements
    p = fig(
        "Conveying speed along the tray (steady periods)",
        "position along the tray [m]",
        "mean speed [m/s]",
        height=320,
    )
    rows = ""
    for j, (name, c) in enumerate(docs):
        nodes = [int(k[len("node") :]) for k in c["nodes"]]
        x = [(n - 1) * spacing for n in nodes]
        v = [c["nodes"][f"node{n}"]["speed"] for n in nodes]
        color = PALETTE[j % len(PALETTE)]
        p.line(
            x,
            v,
            color=color,
            line_width=2,
            legend_label=name,
        )
        p.scatter(x, v, color=color, size=8)
        for n in nodes:
            d = c["nodes"][f"node{n}"]
            sh = d["shares"]
            rows += (
                f"<tr><td>{name}</td><td>{n}</td><td>{eng(d['speed'], 'm/s')}</td><td>"
                f"{100 * sh['stuck']:.1f}</td>"
                f"<td>{100 * sh['forward']:.1f}</td><td>{100 * sh['backward']:.1f}</td><td>"
                f"{100 * sh['flight']:.1f}</td>"
                f"<td>{eng(d['max_flight_height'], 'm')}</td>"
                f"<td>{eng(d.get('throw_number'))}</td></tr>"
            )
    c0 = docs[0][1]
    means = "; ".join(
        f"{name}: mean {eng(c['mean_speed'], 'm/s')}, spread {eng(c['spread'], 'm/s')}"
        for name, c in docs
    )
    head = (
        f"<p>{means}.</p><p>mu_s {c0['mu_s']:g}, mu_k {c0['mu_k']:g}, "
        f"inclination {c0['inclination_deg']:g} deg, "
        "restitution "
        f"{c0['restitution']:g}; conveying towards {c0['direction']}; over the last "
        f"{c0['steady_periods']} periods.</p>"
    )
    table = (
        "<table class='t2 conveying-table'><tr><th>design</th><th>node</th><th>speed</th>"
        "<th>stuck %</th><th>forward %</th>"
        f"<th>back %</th><th>flight %</th><th>max hop</th>"
        "<th title='the tray's downward normal acceleration over the normal share of gravity: "
        "above 1 a part lifts off'>throw number Gamma</th></tr>"
        f"{rows}</table>"
    )
    view = pn.Column(
        pn.pane.Bokeh(p, sizing_mode="stretch_width"),
        pn.pane.HTML(head + table, sizing_mode="stretch_width", stylesheets=[TABLE_CSS]),
        css_classes=["conveying-view"],
        sizing_mode="stretch_width",
    )
    return [("Conveying", view)]
