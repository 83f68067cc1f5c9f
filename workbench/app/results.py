"""What is on show: each result's tables and figures, which run it is from, and whether stale."""

from __future__ import annotations

import panel as pn

from ..modelfile import loads_model
from ..runs import RunRecord
from .conveying_view import conveying_tabs
from .figure_tabs import FigureTabs
from .figures import harmonics_plot, series_tabs
from .tables import TABLE_CSS, actuators_html, search_note, solve_html, table1_html, table2_html
from .tradeoff_view import tradeoff_html, tradeoff_plot

__all__ = ["ResultsView"]

NO_STUDY = "<p>Run the study to compare the original and the modified design.</p>"


class ResultsView:
    """The results of the runs on show for ``state``'s page: Table 2 (or a solve's table),
    Table 1, the trade-off, the figure tabs; ``outputs`` (``RunOutputs``) gets the latest
    result with series."""

    def __init__(self, state, outputs, seen=lambda: True):
        self.state, self.outputs = state, outputs
        self.shown_from = {}  # kind -> (label, record): which run each result on show is from
        self.shown_text = None  # the model text the results on show were computed with
        self.figures = FigureTabs(seen)
        self.stale = pn.pane.Alert(
            "",
            alert_type="warning",
            visible=False,
            css_classes=["stale"],
            sizing_mode="stretch_width",
        )
        self.provenance = pn.pane.Markdown(
            "",
            css_classes=["run-provenance"],
            sizing_mode="stretch_width",
            visible=False,
            stylesheets=[":host p {margin: 0 0 4px 0; font-size: 90%;}"],
        )
        self.table2 = pn.pane.HTML(
            NO_STUDY,
            css_classes=["table2"],
            sizing_mode="stretch_width",
            stylesheets=[TABLE_CSS],
        )
        self.table1_result = pn.pane.HTML(
            "", css_classes=["table1-result"], sizing_mode="stretch_width", stylesheets=[TABLE_CSS]
        )
        self.tradeoff_pane = pn.Column(css_classes=["tradeoff"], sizing_mode="stretch_width")
        self.figures.set([("Harmonics (Fig. 3b)", self.harmonics)])

    def harmonics(self):
        """Fig. 3b of the sidebar's design (the loaded one while a field is bad)."""
        st = self.state
        return harmonics_plot(st.to_design() if st.valid else st._base)

    def forget(self):
        """Nothing on show (a session opened: its runs are shown next)."""
        self.shown_text = None
        self.shown_from = {}

    def show(self, kind, record: RunRecord, model_text=None, label=None):
        """Show a run's record; ``model_text`` is the model it was computed with (the state's
        when not given), ``label`` says which run it is (shown beside the results)."""
        summary, arrays = record.summary, record.arrays
        if model_text is None:
            model_text = self.state.model_text()
        design = loads_model(model_text, "shown run")
        tabs = [("Harmonics (Fig. 3b)", lambda: harmonics_plot(design))]
        if model_text != self.shown_text:  # nothing of another design's runs stays beside this one
            self.shown_from = {}
            self.table2.object = NO_STUDY
            self.table1_result.object = ""
            self.tradeoff_pane.objects = []
            self.figures.set(tabs)
            self.outputs.clear()
        self.shown_from[kind] = (label or f"a {kind} run", record)
        self.show_provenance()
        if kind == "study" and summary.get("table2"):
            html = table2_html(summary["table2"])
            if summary.get("optimal_table2"):
                html += (
                    "<h4 class='t2-optimal'>Table 2 with the least-squares forces from rest "
                    "(optimal, at the NMP floor)</h4>"
                    f"<p>{summary['optimal_original'].get('message', '')}</p>"
                    + table2_html(summary["optimal_table2"])
                )
            both = {"original": summary["original"], "modified": summary["modified"]}
            html += search_note(both) + actuators_html(both)
            self.table2.object = html
            self.table1_result.object = table1_html(summary["parameters"], design)
            docs = [
                ("original", summary["original"], "original_"),
                ("modified", summary["modified"], "modified_"),
            ]
        elif kind == "solve" and "errors" in summary:
            docs = [("design", summary, "")]
            self.table2.object = solve_html(summary)
        elif kind == "dsm":
            self.table1_result.object = table1_html(summary["parameters"], design)
            docs = []
        elif kind == "tradeoff" and summary.get("tradeoff"):
            # beside the study's Table 2, never in its place
            self.tradeoff_pane.objects = [
                pn.pane.HTML(
                    tradeoff_html(summary["tradeoff"]),
                    sizing_mode="stretch_width",
                    stylesheets=[TABLE_CSS],
                ),
                tradeoff_plot(summary["tradeoff"]),
            ]
            docs = []
        elif kind in (
            "robustness",
            "sweep",
        ):  # stored distributions and curves, beside the figures on show
            from .distributions import robustness_tabs, sweep_tabs

            extra = (
                robustness_tabs(summary, arrays) if kind == "robustness" else sweep_tabs(summary)
            )
            keep = [(n, obj) for n, obj in self.figures.items() if n not in {n for n, _ in extra}]
            self.figures.set(extra + keep)
            self.shown_text = (
                model_text  # the design these runs belong to: a next run of it keeps them
            )
            return
        else:
            docs = []
        self.shown_text = model_text
        self.mark_stale()
        if docs:
            tabs = series_tabs(docs, arrays, design) + tabs
            if any(doc.get("conveying") for _, doc, _ in docs):  # (built when opened)
                tabs.append(("Conveying", lambda: conveying_tabs(docs, design)[0][1]))
            self.outputs.set_latest(kind, arrays, design, [d[0] for d in docs])
            self.figures.set(tabs)

    def show_provenance(self):
        """Which run each result on show belongs to."""
        self.provenance.object = "**On show:** " + "; ".join(
            f"{kind} from {label}" for kind, (label, _) in self.shown_from.items()
        )
        self.provenance.visible = bool(self.shown_from)

    def mark_stale(self, *_):
        """The stale banner: on while the sidebar's design is not the one on show."""
        if self.shown_text is None:
            return
        try:
            same = self.state.valid and self.state.model_text() == self.shown_text
        except Exception:  # an edit the model file cannot hold yet
            same = False
        self.stale.object = (
            "**Stale:** the design was edited after these results were computed; they show the "
            "design as it was "
            "run. Run again to update them."
        )
        self.stale.visible = not same
