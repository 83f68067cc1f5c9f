"""Dashboard views of stored robustness and sweep runs (read from the run's summary and
arrays, never recomputed): the distributions of the Table-2 figures over the sampled plants,
original against modified on shared axes and bins, with the rank-correlation sensitivities;
and a sweep's figures against its first varied name."""

from __future__ import annotations

import html

import numpy as np
import panel as pn

from ..distributed import sensitivity_label
from ..format import eng_all, scaled
from ..glossary import axis_unit, label, unit, words
from ..runs import failed_runs
from .plotting import fig

__all__ = ["DESIGN_COLOURS", "robustness_tabs", "sweep_tabs"]

DESIGN_COLOURS = {
    "original": "#1f77b4",
    "modified": "#d62728",
    None: "#1f77b4",
}  # the same series, the same colour everywhere
KEYS = ("max_e_yt", "max_e_yni", "max_e_phi", "last_max_e_yt", "rms_e_eta")


def _fig(title, x_label, y_label, height=240):
    """The dashboard's figure (``plotting.fig``): its legend beside the plot, off the data."""
    return fig(title, x_label, y_label, height=height)


def robustness_tabs(summary: dict, arrays: dict) -> list:
    """[("Robustness", pane)]: a histogram per headline figure, both designs on shared bins,
    their nominal values as vertical lines, and the quantile and sensitivity table."""
    designs = [w for w in ("original", "modified") if f"{w}_figures" in arrays and w in summary]
    if not designs:
        return []
    plots = []
    for key in KEYS:
        cols = {
            w: list(summary[w]["nominal"]).index(key)
            for w in designs
            if key in summary[w]["nominal"]
        }
        vals = {w: np.asarray(arrays[f"{w}_figures"], float)[:, j] for w, j in cols.items()}
        vals = {w: v[np.isfinite(v)] for w, v in vals.items()}
        allv = np.concatenate([v for v in vals.values() if v.size] or [np.zeros(0)])
        if not allv.size:
            continue
        noms = [summary[w]["nominal"][key] for w in cols]
        # one SI prefix for the axis: the values drawn in it (µm, not 0.000705 m)
        k, _ = scaled(list(allv) + noms, unit(key))
        allv, noms = allv * k, [n * k for n in noms]
        vals = {w: v * k for w, v in vals.items()}
        lo, hi = min(allv.min(), *noms), max(allv.max(), *noms)
        edges = np.linspace(lo, hi if hi > lo else lo + abs(lo) * 1e-6 + 1e-30, 31)
        p = _fig(
            f"{words(key)} over {summary['samples']} sampled plants",
            label(key, list(allv / k)),
            "samples",
        )
        for (w, v), nom in zip(vals.items(), noms, strict=True):
            counts, _ = np.histogram(v, bins=edges)
            p.quad(
                left=edges[:-1],
                right=edges[1:],
                bottom=0,
                top=counts,
                fill_color=DESIGN_COLOURS[w],
                fill_alpha=0.45,
                line_color=DESIGN_COLOURS[w],
                legend_label=w,
            )
            p.line(
                [nom, nom],
                [0, max(1, counts.max())],
                color=DESIGN_COLOURS[w],
                line_dash="dashed",
                line_width=2,
                legend_label=f"{w} nominal",
            )
        plots.append(pn.pane.Bokeh(p, sizing_mode="stretch_width"))
    tol = ", ".join(
        f"{html.escape(n)} {v['tolerance'] * 100:g} %" for n, v in summary["tolerances"].items()
    )
    rows = ""
    for key in (
        *KEYS,
        *[k for k in summary[designs[0]]["metrics"] if k.startswith("rms_") and k != "rms_e_eta"][
            :3
        ],
    ):
        for w in designs:
            q = summary[w]["metrics"].get(key)
            if q is None:
                continue
            sens = ", ".join(sensitivity_label(s) for s in summary[w]["sensitivity"][key][:3])
            cells = eng_all(
                [summary[w]["nominal"][key]] + [q[c] for c in ("min", "p5", "p50", "p95", "max")],
                unit(key),
            )
            rows += (
                f"<tr><td title='{key}'>{html.escape(words(key))}</td>"
                f"<td style='color:{DESIGN_COLOURS[w]}'>{w}</td>"
                + "".join(f"<td>{c}</td>" for c in cells)
                + f"<td>{html.escape(sens)}</td></tr>"
            )
    failed = summary.get("failed", [])
    note = (
        f"<p class='robustness-failed'>{failed_runs(summary)}, e.g. sample "
        f"{failed[0]['sample']} "
        f"({failed[0]['design']}): {html.escape(failed[0]['reason'])}</p>"
        if failed
        else ""
    )
    table = pn.pane.HTML(
        f"<p>{summary['samples']} plants, {summary['distribution']} (seed {summary['seed']}); "
        f"tolerances: {tol}. "
        "Open loop: each plant driven by its nominal design's forces.</p>"
        "<table class='t2 "
        "robustness'><tr><th>figure</th><th>design</th><th>nominal</th><th>min</th><th>p5</th>"
        "<th>p50</th><th>p95</th><th>max</th><th>most sensitive to (rank correlation of d or "
        "|d|)</th></tr>"
        f"{rows}</table>{note}",
        sizing_mode="stretch_width",
        # a number and its unit on one line (the sensitivity column may wrap)
        stylesheets=["td:not(:last-child) {white-space: nowrap;}"],
    )
    return [("Robustness", pn.Column(table, *plots, sizing_mode="stretch_width"))]


def sweep_tabs(summary: dict, keys=("max_e_yt", "max_e_eta", "rms_e_eta", "avg_rms_f")) -> list:
    """[("Sweep", pane)]: each figure against the first varied name, one curve per value of
    the other names (for a study, original and modified in their colours)."""
    points = [p for p in summary.get("points", []) if p.get("success")]
    if not points:
        return []
    names = [v["name"] for v in summary["vary"]]
    x_unit = summary["vary"][0].get("unit", axis_unit(names[0]))
    x_scale, x_prefixed = scaled([q["values"][names[0]] for q in points], x_unit)
    x_label = f"{names[0]} [{x_prefixed}]" if x_unit else names[0]
    study = summary.get("run") == "study"
    groups = {}
    for p in points:
        groups.setdefault(tuple((n, p["values"][n]) for n in names[1:]), []).append(p)
    dashes = ["solid", "dashed", "dotted", "dashdot"]
    plots = []
    whiches = ("original", "modified") if study else (None,)
    for key in keys:
        got = [(q["summary"][w] if w else q["summary"]).get(key) for q in points for w in whiches]
        k, _ = scaled([y for y in got if y is not None], unit(key))
        p = _fig(
            f"{words(key)} against {names[0]}",
            x_label,
            label(key, [y for y in got if y is not None]),
        )
        drawn = False
        for gi, (g, pts) in enumerate(groups.items()):
            xs = [x_scale * q["values"][names[0]] for q in pts]
            for which in whiches:
                ys = [(q["summary"][which] if which else q["summary"]).get(key) for q in pts]
                if any(y is None for y in ys):
                    continue
                ys = [k * y for y in ys]
                legend = " ".join(
                    t for t in (which, ", ".join(f"{n}={v:.4g}" for n, v in g)) if t
                ) or words(key)
                p.line(
                    xs,
                    ys,
                    color=DESIGN_COLOURS[which],
                    line_dash=dashes[gi % 4],
                    legend_label=legend,
                )
                p.scatter(xs, ys, color=DESIGN_COLOURS[which], size=6, legend_label=legend)
                drawn = True
        if drawn:
            plots.append(pn.pane.Bokeh(p, sizing_mode="stretch_width"))
    return [("Sweep", pn.Column(*plots, sizing_mode="stretch_width"))] if plots else []
