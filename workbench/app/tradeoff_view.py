"""The trade-off's views: its floor bounds parsed from the page, its table and its curve."""

from __future__ import annotations

import numpy as np
import panel as pn
from bokeh.models import ColumnDataSource, LabelSet

from ..format import eng, times
from .plotting import PALETTE, fig

__all__ = ["inactive", "ratios", "tradeoff_html", "tradeoff_plot"]


def ratios(text: str):
    """The trade-off's floor bounds from the text field: 'none, 4, 2' -> [None, 4.0, 2.0]."""
    out = []
    for part in text.replace(";", ",").split(","):
        part = part.strip().lower()
        if not part:
            continue
        if part in ("none", "-", "inf"):
            out.append(None)
            continue
        try:
            v = float(part)
        except ValueError:
            raise ValueError(f"{part!r} is not a number (give 'none' or numbers >= 1)") from None
        if not v >= 1:
            raise ValueError(f"{part}: a bound is at least 1 (x the original's floor)")
        out.append(v)
    if not out:
        raise ValueError("give at least one bound")
    return out


def tradeoff_html(rows):
    """Uniformity against imposed error, one row per bound on the modified design's NMP
    floor."""
    keys = (
        "max_e_yt",
        "max_e_yni",
        "max_e_phi",
        "last_max_e_yt",
        "last_max_e_yni",
        "last_max_e_phi",
    )
    outs = list(next((r["imposed_rms"] for r in rows if r["success"]), {}))
    head = (
        "<tr><th>floor "
        "bound</th><th>floor</th><th>e_yt</th><th>e_yni</th><th>e_phi</th><th>e_yt (last "
        "period)</th>"
        "<th>e_yni (last)</th><th>e_phi (last)</th>"
        + "".join(f"<th>e_{o} RMS</th>" for o in outs)
        + "</tr>"
    )
    body = ""
    idle = inactive(rows)
    for r in rows:
        bound = "none" if r["max_floor_ratio"] is None else f"x{r['max_floor_ratio']:g}"
        if bound in idle:
            bound += " (inactive)"
        if not r["success"]:
            body += (
                f"<tr><td>{bound}</td><td colspan='{8 + len(outs)}'>failed: "
                f"{r.get('message', '')}</td></tr>"
            )
            continue
        v = r["variation_pct"]
        body += (
            f"<tr><td>{bound}</td><td>{times(r['floor_ratio'])}</td>"
            + "".join(f"<td>{v[k]:+.1f} %</td>" for k in keys)
            + "".join(f"<td>{eng(r['imposed_rms'][o], 'm')}</td>" for o in outs)
            + "</tr>"
        )
    note = (
        f"<p class='tradeoff-inactive'>Inactive: {', '.join(idle)}. The DSM's floor without a "
        "bound is already below them, so their rows repeat the unbounded one.</p>"
        if idle
        else ""
    )
    return (
        "<p>Trade-off: the study for each bound on the modified design's non-minimum-phase "
        "floor "
        "(variations of the modified design against the original; imposed errors of the "
        "modified design).</p>"
        f"<table class='t2 tradeoff-table' style='white-space:nowrap'>{head}{body}</table>" + note
    )


def inactive(rows, rtol: float = 1e-6) -> list[str]:
    """The bounds (as labelled, ``x4``) that did not bind: the DSM's floor ratio is below them
    (within ``rtol``), or the original has no floor to bound against, so the bounded study is
    the unbounded one."""
    return [
        f"x{r['max_floor_ratio']:g}"
        for r in rows
        if r["success"]
        and r["max_floor_ratio"] is not None
        and (r["floor_ratio"] is None or r["floor_ratio"] < r["max_floor_ratio"] * (1 - rtol))
    ]


def tradeoff_plot(rows):
    """The trade-off curve: the tray's non-uniformity (last period) against the imposed
    error."""
    ok = [r for r in rows if r["success"]]
    p = fig(
        "Trade-off: uniformity against imposed error",
        "imposed error RMS of the modified design [µm]",
        "variation of max e_yt [%]",
        height=380,
    )
    # room around the points for their labels (the outermost ones were cut at the frame)
    p.x_range.range_padding, p.y_range.range_padding = 0.15, 0.25
    if ok:
        x = [1e6 * float(np.sqrt(np.mean(np.square(list(r["imposed_rms"].values()))))) for r in ok]
        lab = ["none" if r["max_floor_ratio"] is None else f"x{r['max_floor_ratio']:g}" for r in ok]
        o = np.argsort(x, kind="stable")
        for key, color, name in (
            ("last_max_e_yt", PALETTE[0], "last period"),
            ("max_e_yt", PALETTE[1], "whole run"),
        ):
            y = [r["variation_pct"][key] for r in ok]
            src = ColumnDataSource(
                _one_label_per_point([x[i] for i in o], [y[i] for i in o], [lab[i] for i in o])
            )
            p.line(
                "x",
                "y",
                source=src,
                color=color,
                line_width=2,
                legend_label=name,
                name=f"tradeoff {name}",
            )
            p.scatter("x", "y", source=src, color=color, size=8, legend_label=name)
            p.add_layout(
                LabelSet(
                    x="x",
                    y="y",
                    text="label",
                    source=src,
                    x_offset=6,
                    y_offset=4,
                    text_font_size="9pt",
                )
            )
    return pn.pane.Bokeh(p, sizing_mode="stretch_width", css_classes=["tradeoff-plot"])


def _one_label_per_point(x, y, labels, rtol: float = 1e-6) -> dict:
    """The curve's points with the labels of points that coincide (bounds that did not bind)
    joined on the first of them, the others unlabelled: no labels drawn over each other."""
    out = {"x": list(x), "y": list(y), "label": list(labels)}
    tx = rtol * max((abs(v) for v in x), default=1.0)
    ty = rtol * max((abs(v) for v in y), default=1.0)
    for i in range(len(x)):
        if not out["label"][i]:
            continue
        same = [
            j for j in range(i + 1, len(x)) if abs(x[j] - x[i]) <= tx and abs(y[j] - y[i]) <= ty
        ]
        out["label"][i] = ", ".join(
            [out["label"][i]] + [out["label"][j] for j in same if out["label"][j]]
        )
        for j in same:
            out["label"][j] = ""
    return out
