"""Two runs side by side: their stored figures with the difference, and their curves overlaid.

Every number is read from the two stored runs (Table 2 and Table 1 of a study or a DSM, a
solve's errors and forces); nothing is recomputed.  The difference is B - A, with its share
of |A|; a difference within round-off of the two values prints as 0.
"""

from __future__ import annotations

from html import escape

import numpy as np
import panel as pn

from ..format import NOISE, eng
from ..modelfile import loads_model
from ..runs import RUN_KINDS
from .forces_view import forces_view
from .plotting import PALETTE, fig, pick
from .tables import KIND_UNIT, TABLE_CSS

__all__ = ["figures_of", "compare_html", "ComparePanel"]


def _doc_rows(doc: dict, name: str) -> list:
    """A solved design's errors (RMS, MAX, the Fig. 10 maxima) and forces."""
    out = []
    for lab, v in doc.get("errors", {}).items():
        u = "deg" if "phi" in lab else "m"
        out += [(f"errors, {name}", f"e_{lab} {k.upper()}", u, v[k]) for k in ("rms", "max")]
    out += [
        (f"errors, {name}", k.replace("_", " "), "deg" if "phi" in k else "m", v)
        for k, v in doc.get("summary", {}).items()
    ]
    for f, v in doc.get("forces", {}).items():
        out += [(f"forces, {name}", f"{f} {k.upper()}", "N", v[k]) for k in ("rms", "max")]
    return out


def figures_of(kind: str, summary: dict, design, solved_as: str = "design") -> list:
    """``(group, quantity, unit, value)`` of every figure a stored run of ``kind`` holds; a
    solve's design is called ``solved_as`` (``"original"`` beside a study: the design as
    edited, which a study modifies)."""
    out = []
    if kind == "study" and summary.get("table2"):
        for which in ("original", "modified"):
            out += [
                (f"Table 2, {which}", r["label"], r.get("unit", ""), r[which])
                for r in summary["table2"]
            ]
    if kind in ("study", "dsm") and summary.get("parameters"):
        kinds = {v.name: v.kind for v in design.dsm.variables}
        out += [
            ("Table 1, modified", n, KIND_UNIT.get(kinds.get(n, ""), ""), r["modified"])
            for n, r in summary["parameters"].items()
        ]
    if kind == "study":
        for which in ("original", "modified"):
            out += _doc_rows(summary.get(which) or {}, which)
    if kind == "solve" and "errors" in summary:
        out += _doc_rows(summary, solved_as)
    return out


def _diff(a, b):
    """B - A and its share of |A| [%]; round-off of the two values as 0."""
    if a is None or b is None:
        return None, None
    d = float(b) - float(a)
    if abs(d) <= NOISE * max(abs(float(a)), abs(float(b))):
        d = 0.0
    return d, (100.0 * d / abs(float(a)) if a else None)


def compare_html(label_a: str, rows_a: list, label_b: str, rows_b: list) -> str:
    """The two runs' figures, row by row, with the difference column."""
    b_of = {(g, q): v for g, q, _, v in rows_b}
    keys = [(g, q, u) for g, q, u, _ in rows_a] + [
        (g, q, u) for g, q, u, _ in rows_b if (g, q) not in {(x, y) for x, y, _, _ in rows_a}
    ]
    a_of = {(g, q): v for g, q, _, v in rows_a}
    body, group = "", None
    for g, q, u in keys:
        if g != group:
            body += f"<tr class='cmp-group'><th colspan='5'>{escape(g)}</th></tr>"
            group = g
        a, b = a_of.get((g, q)), b_of.get((g, q))
        d, pct = _diff(a, b)
        body += (
            f"<tr><td>{escape(q)}</td><td>{eng(a, u)}</td><td>{eng(b, u)}</td>"
            f"<td>{eng(d, u) if d is not None else '-'}</td>"
            f"<td>{'-' if pct is None else f'{pct:+.1f} %'}</td></tr>"
        )
    return (
        f"<table class='t2 compare-table'><tr><th>quantity</th><th>A: {escape(label_a)}</th>"
        f"<th>B: {escape(label_b)}</th><th>difference B - A</th><th>change</th></tr>"
        f"{body}</table>"
    )


def _series(tag, kind, record):
    """``(name, prefix)`` of a run's designs with stored series."""
    names = RUN_KINDS[kind].design_names() if kind in RUN_KINDS else {}
    return [
        (f"{tag} {name}", pre)
        for name, pre in names.items()
        if record.arrays.get(pre + "t") is not None
    ]


def compare_figures(runs, design) -> pn.Column:
    """The two runs' forces (a subplot per actuator) and RMS histories on shared axes;
    ``runs``: ``(tag, kind, record)``."""
    series = [
        (name, rec.arrays[pre + "t"], rec.arrays[pre + "f"])
        for tag, kind, rec in runs
        for name, pre in _series(tag, kind, rec)
        if rec.arrays.get(pre + "f") is not None
    ]
    if not series:
        return pn.Column(
            pn.pane.HTML("<p>Neither run holds time series (a solve or a study does).</p>")
        )
    items = [forces_view(series, 1.0 / design.reference.frequency_hz, "A and B")]
    for h, head in (("e_yt", "max e_yt(t)"), ("e_eta", "imposed e_eta(t)")):
        p = fig(f"RMS history {head}, A and B (Fig. 10)", "t [s]", f"{h} [mm]", height=260)
        j = 0
        for tag, kind, rec in runs:
            for name, pre in _series(tag, kind, rec):
                v, t = rec.arrays.get(pre + h), rec.arrays[pre + "t"]
                if v is None:
                    continue
                v, t = 1e3 * np.asarray(v, float), np.asarray(t, float)
                k = pick(len(t), v)
                dash = "dashed" if tag.startswith("B") else "solid"
                p.line(
                    t[k],
                    v[k],
                    color=PALETTE[j % 10],
                    line_dash=dash,
                    line_width=1.7,
                    legend_label=name,
                    name=f"{h} {name}",
                )
                j += 1
        items.append(pn.pane.Bokeh(p, sizing_mode="stretch_width"))
    return pn.Column(*items, sizing_mode="stretch_width")


class ComparePanel:
    """Choose runs A and B (``runs()``: label -> (kind, record, model text)), compare them."""

    def __init__(self, runs):
        self.runs = runs
        self.a = pn.widgets.Select(label="Run A", options=[], width=260, css_classes=["compare-a"])
        self.b = pn.widgets.Select(label="Run B", options=[], width=260, css_classes=["compare-b"])
        self.button = pn.widgets.Button(label="Compare", color="primary", css_classes=["compare"])
        self.button.on_click(lambda e: self.compare())
        self.table = pn.pane.HTML(
            "<p>Choose two runs of this page or of the open session, then Compare.</p>",
            css_classes=["compare-result"],
            sizing_mode="stretch_width",
            stylesheets=[TABLE_CSS],
        )
        self.figures = pn.Column(sizing_mode="stretch_width", css_classes=["compare-figures"])
        self.refresh()

    def refresh(self):
        """The runs to choose from, in order; a new run becomes B (and the last B, A)."""
        labels = list(self.runs())
        a, b = self.a.value, self.b.value
        new = [x for x in labels if x not in self.a.options]
        self.a.options, self.b.options = labels, labels
        if new:
            a, b = (b if b in labels and b != new[-1] else None), new[-1]
        self.b.value = b if b in labels else (labels[-1] if labels else None)
        fallback = [x for x in labels if x != self.b.value]
        self.a.value = a if a in labels else (fallback[-1] if fallback else self.b.value)

    def panel(self):
        """The chooser, the table and the figures."""
        return pn.Column(
            pn.FlexBox(self.a, self.b, self.button, flex_wrap="wrap", align_items="end"),
            self.table,
            self.figures,
            sizing_mode="stretch_width",
        )

    def compare(self):
        """Table and figures of runs A and B, from their stored results."""
        runs = self.runs()
        if self.a.value not in runs or self.b.value not in runs:
            self.table.object = "<p>Choose two runs first.</p>"
            return
        (ka, ra, ta), (kb, rb, tb) = runs[self.a.value], runs[self.b.value]
        da, db = loads_model(ta, "run A"), loads_model(tb, "run B")
        mixed = {ka, kb} == {"solve", "study"}  # a solve lines up with the study's original
        named = "original" if mixed else "design"
        rows_a = figures_of(ka, ra.summary, da, named)
        rows_b = figures_of(kb, rb.summary, db, named)
        if not rows_a and not rows_b:
            self.table.object = (
                "<p>Neither run holds a table to compare (a solve, a DSM or a study does).</p>"
            )
        else:
            self.table.object = compare_html(self.a.value, rows_a, self.b.value, rows_b)
        self.figures.objects = [compare_figures([("A", ka, ra), ("B", kb, rb)], db)]
