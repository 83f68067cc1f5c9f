"""The design dashboard (Panel): thin views over a DesignState and a TaskRunner.

``create_app(model_path, sessions_root)`` builds one page per browser session, each with its
own state and its own worker process (closed when the session ends).  Views: the design
parameters, Table 1 (bounds and weights, editable), run buttons with progress and cancel,
Table 2 (original against modified), the trade-off table and curve, the force histories
(Fig. 5), the imposed and non-imposed tracking errors (Figs. 6, 7), the pole maps (Fig. 4),
the Cartesian displacements (Fig. 8), the nodal rotations (Fig. 9), the RMS histories
(Fig. 10), the reference harmonics (Fig. 3b); sessions are saved and opened from the page,
and a run's forces are exported as a drive signal (CSV).

What the page shows is read from the stored run (``runs.SERIES_KEYS``: the errors and
histories Table 2 was computed from), for the design that run was computed with; an edit
after it marks the results stale.  Numbers carry units, in engineering notation
(``app.format``); the two designs share axes, with one colour per series.
"""

from __future__ import annotations

import io
import time
from pathlib import Path

import numpy as np
import panel as pn
import param
from bokeh.models import BasicTickFormatter, ColumnDataSource, LabelSet, Legend, Span
from bokeh.plotting import figure

from ..drive import forces_csv, resample_forces, stored_forces
from ..modelfile import load_model, loads_model
from ..runs import METHODS, RunRecord
from ..runs import RUN_KINDS as _KINDS
from ..sessions import (
    SHIPPED_SESSIONS,
    USER_SESSIONS,
    SessionError,
    append_runs,
    delete_run,
    list_sessions,
    load_session,
    session_path,
)
from ..solver import Reference
from .format import eng, noise_free, snap
from .runner import TaskRunner, start_fork_server
from .state import _EDITABLE, FIELD_ATTRS, SIDEBAR, STATE_FIELDS, DesignState, field_label

__all__ = ["create_app", "serve", "check_port", "PortInUse", "SHIPPED_SESSIONS", "USER_SESSIONS"]

# the sidebar's fields: those their definitions mark ui="sidebar" (design.setting), in order
SCALARS = SIDEBAR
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
TABLE_CSS = (
    # a table wider than its pane scrolls sideways instead of losing its last columns
    ":host {overflow-x: auto; max-width: 100%;} "
    "table {border-collapse: collapse; font-variant-numeric: tabular-nums;} th, td "
    "{white-space: nowrap; padding: 2px 7px;} "
    "td:not(:first-child) {text-align: right;} tr:nth-child(even) td {background: #f4f6f8;} th "
    "{text-align: center;}"
)
KIND_UNIT = {
    "actuator_mass": "kg",
    "nodal_mass": "kg",
    "actuator_stiffness": "N/m",
    "support_stiffness": "N/m",
    "EI": "N m^2",
    "rhoA": "kg/m",
}
RUN_KINDS = tuple(k for k, v in _KINDS.items() if v.button)  # a Run button each


def _sidebar_widget(p: param.Parameter, name: str) -> dict:
    """The sidebar widget of a setting: its label with unit and its help come from the
    parameter (``app.state``, from the field's definition).  Numbers are typed in, unclamped:
    a value out of bounds is kept and named at its field by the design's check."""
    kw = {"css_classes": [f"f-{name}"]}
    if isinstance(p, param.Integer):
        kw.update(type=pn.widgets.IntInput, start=None, end=None)
    elif isinstance(p, param.Number):
        kw.update(type=pn.widgets.FloatInput, start=None, end=None)
    return kw


def _pick(n: int, v=None, target: int = 2500) -> np.ndarray:
    """Indices of a decimated curve that keep its peak (so a figure's maximum is the run's)."""
    step = max(1, n // target)
    idx = np.arange(0, n, step)
    if step > 1 and v is not None and n:
        idx = np.union1d(idx, [int(np.argmax(np.abs(v)))])
    return idx


def _fig(title, x_label, y_label, height=430, legend=True):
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


def _line(p, x, y, color, label, design, name=None):
    p.line(
        x,
        y,
        color=color,
        line_dash=DASH.get(design, "solid"),
        line_width=1.7,
        legend_label=label,
        name=name or label,
    )


def _ratios(text: str):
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


def _in_words(exc: Exception) -> str:
    """A controls' parse error without the command line's option names (the page has none)."""
    import re

    return re.sub(r"--(vary|tolerance)\b:?\s*", "", str(exc))


def _offline_design():
    """Panel's Fast design without its web font (Google Fonts): nothing on the page may come
    from the internet (the machine may be offline); the system's sans-serif is used instead."""
    from panel.theme.fast import Fast

    global _OFFLINE
    if _OFFLINE is None:
        _OFFLINE = type(
            "Fast",
            (Fast,),
            {
                "_resources": {k: v for k, v in Fast._resources.items() if k != "font"},
                "__module__": Fast.__module__,
            },
        )  # same name: its bundled files resolve
    return _OFFLINE


_OFFLINE = None


def _search_note(docs: dict) -> str:
    """How each shown run's fictitious output (Eqs. 8-9) was made, from its stored document:
    the zeros assigned in closed form (kept, moved, infinite), or the fallback and why."""
    from html import escape

    parts = []
    for name, doc in docs.items():
        rd = (doc or {}).get("internal_dynamics", {}).get("redefinition", {})
        if "zeros" not in rd:  # a document from before these were recorded: nothing to say
            continue
        if rd.get("fallback"):
            how = f"the collocated fallback, after {rd['fallback']}"
        elif rd["zeros"]:
            kinds = [z["kind"] for z in rd["zeros"]]
            how = (
                f"zeros assigned in closed form ({kinds.count('kept')} kept, "
                f"{kinds.count('moved')} moved, {kinds.count('infinite')} infinite)"
            )
        else:
            how = "the exact output (no redefinition needed)"
        if rd.get("cached"):
            how += ", from the cache: the same result"
        parts.append(f"{name}: {escape(how)}")
    if not parts:
        return ""
    return "<p class='search-note'>Fictitious output: " + "; ".join(parts) + ".</p>"


class DashboardSession:
    """Everything one browser session owns."""

    def __init__(self, model_path, sessions_root, shipped_root=None):
        self.model_path = Path(model_path)
        self.sessions_root = Path(sessions_root)
        self.shipped_root = Path(shipped_root) if shipped_root is not None else None
        self.base = load_model(self.model_path)
        self.state = DesignState(self.base)
        self.runner = TaskRunner()
        # (RunRecord, model text it was computed with) of every run since the last save, in order
        self.pending = []
        self.opened = None  # (root, name) of the session this page opened or saved
        self.shown_from = {}  # kind -> (label, record): which run each result on show is from
        self.session = None
        self.scene = None
        self.viewer = None
        self.latest = None  # (kind, arrays, design) of the result on show
        self.shown_text = None  # the model text the results on show were computed with
        self._submitted = None  # the model text of the running job
        self._tmp = None
        self._build()

    # --------------------------------------------------------------- widgets
    def _build(self):
        st = self.state
        self.params = pn.Param(
            st,
            parameters=SCALARS,
            show_name=False,
            sizing_mode="stretch_width",
            widgets={n: _sidebar_widget(st.param[n], n) for n in SCALARS},
        )
        labels = list(self.base.labels)
        self.outputs_w = pn.widgets.MultiChoice(
            label="Imposed outputs (Eq. 5)",
            options=labels,
            value=list(st.outputs),
            css_classes=["outputs"],
        )
        self.outputs_w.param.watch(lambda e: setattr(st, "outputs", list(e.new)), "value")
        self.omega_w = pn.widgets.TextInput(
            label=field_label(next(f for t, f in STATE_FIELDS if t == "dsm" and f.name == "omega")),
            value=self._omega_text(),
            css_classes=["omega"],
        )
        self.omega_w.param.watch(self._edit_omega, "value")
        self.table1 = pn.Column(name="Table 1")
        self._build_table1()
        self.errors = pn.pane.Alert(
            "", alert_type="danger", visible=False, css_classes=["field-errors"]
        )
        self.status = pn.pane.Markdown(
            "Ready: the paper's feeder is loaded.",
            css_classes=["run-status"],
            sizing_mode="stretch_width",
        )
        # a refused click's reason: kept until the user's next action (the status line is the
        # running job's, rewritten twice a second)
        self.notice = pn.pane.Alert(
            "", alert_type="warning", visible=False, css_classes=["run-notice"]
        )
        self.stale = pn.pane.Alert(
            "",
            alert_type="warning",
            visible=False,
            css_classes=["stale"],
            sizing_mode="stretch_width",
        )
        self.progress = pn.indicators.Progress(
            value=0, max=100, sizing_mode="stretch_width", bar_color="primary", active=False
        )
        self.buttons = {
            k: pn.widgets.Button(label=f"Run {k}", color="primary", css_classes=[f"run-{k}"])
            for k in RUN_KINDS
        }
        for k, b in self.buttons.items():
            b.on_click(lambda e, k=k: self.run(k))
        self.solve_method = pn.widgets.Select(
            label="Solve method",
            options=list(METHODS),
            value="causal",
            css_classes=["solve-method"],
            width=160,
        )
        self.study_optimal = pn.widgets.Checkbox(
            label="Study also with the least-squares forces from rest (optimal)",
            value=True,
            css_classes=["study-optimal"],
        )
        self.tradeoff_ratios = pn.widgets.TextInput(
            label="Trade-off: bounds on the floor [x original]",
            value="none, 4, 3, 2, 1.5",
            css_classes=["tradeoff-ratios"],
            width=260,
        )
        self.cancel_btn = pn.widgets.Button(
            label="Cancel", color="default", css_classes=["run-cancel"], disabled=True
        )
        self.cancel_btn.on_click(lambda e: self.cancel())
        self.session_name = pn.widgets.TextInput(
            label="Session name", value="my-study", css_classes=["session-name"], width=210
        )
        self.save_btn = pn.widgets.Button(label="Save session", css_classes=["session-save"])
        self.save_btn.on_click(lambda e: self.save())
        self.open_select = pn.widgets.Select(
            label="Saved sessions",
            options=self._session_options(),
            css_classes=["session-select"],
            width=230,
        )
        self.open_btn = pn.widgets.Button(label="Open session", css_classes=["session-open"])
        self.open_btn.on_click(lambda e: self.open())
        self.runs_select = pn.widgets.Select(
            label="Runs of the open session", options={}, css_classes=["session-runs"], width=300
        )
        self.delete_run_btn = pn.widgets.Button(
            label="Delete run", css_classes=["session-delete-run"], disabled=True
        )
        self.delete_run_btn.on_click(lambda e: self.delete_run())
        self.provenance = pn.pane.Markdown(
            "", css_classes=["run-provenance"], sizing_mode="stretch_width", visible=False
        )
        self.table2 = pn.pane.HTML(
            "<p>Run the study to compare the original and the modified design.</p>",
            css_classes=["table2"],
            sizing_mode="stretch_width",
            stylesheets=[TABLE_CSS],
        )
        self.table1_result = pn.pane.HTML(
            "", css_classes=["table1-result"], sizing_mode="stretch_width", stylesheets=[TABLE_CSS]
        )
        self.tradeoff_pane = pn.Column(css_classes=["tradeoff"], sizing_mode="stretch_width")
        self.plots = pn.Tabs(
            dynamic=False,
            sizing_mode="stretch_width",
            tabs_location="left",
            css_classes=["figure-tabs"],
        )
        self._last_progress = 0.0  # when the progress was last shown (``poll``)
        self._builders = {}  # id(placeholder column) -> builder of a tab not yet opened
        self.main_tabs = None  # the page's tabs (``layout``); None headless
        self.plots.param.watch(self._build_shown, "active")
        self._set_plots([("Harmonics (Fig. 3b)", self._harmonics_plot)])
        self.rerun_btn = pn.widgets.Button(
            label="Open the time series in rerun", css_classes=["rerun-open"], disabled=True
        )
        self.rerun_btn.on_click(lambda e: self.open_rerun())
        self.rerun_pane = pn.pane.HTML(
            "<p>Run a solve or a study, then open its forces and errors in rerun's viewer.</p>",
            css_classes=["rerun-frame"],
            sizing_mode="stretch_width",
            height=760,
        )
        self.scene_pane = pn.pane.HTML(
            "<p>The 3D view appears after a solve or a study.</p>",
            css_classes=["scene-frame"],
            sizing_mode="stretch_width",
            height=640,
        )
        # the forces of the run on show as a drive signal (CSV)
        self.export_design = pn.widgets.Select(
            label="Forces of", options=[], width=120, css_classes=["export-design"]
        )
        self.export_span = pn.widgets.Select(
            label="Span",
            options={"one steady period": "period", "the whole run": "run"},
            width=150,
            css_classes=["export-span"],
        )
        self.export_rate = pn.widgets.FloatInput(
            label="Sample rate [Hz]",
            value=14000.0,
            start=1.0,
            width=130,
            css_classes=["export-rate"],
        )
        self.export_btn = pn.widgets.FileDownload(
            callback=self._export_csv,
            filename="forces.csv",
            label="Download forces (CSV)",
            color="default",
            css_classes=["export-forces"],
            disabled=True,
            embed=False,
        )
        for w in (self.export_design, self.export_span, self.export_rate):
            w.param.watch(self._export_name, "value")
        self._build_robustness()
        st.param.watch(self._show_errors, ["errors"])
        st.param.watch(self._mark_stale, list(_EDITABLE))
        st.param.watch(lambda *_: self._notify(""), list(_EDITABLE))  # an edit is an action
        self._show_errors()

    def _build_robustness(self):
        """The robustness run's controls: samples, tolerances (``NAME=PCT, ...``), seed."""
        self.rb_samples = pn.widgets.IntInput(
            label="Samples", value=200, start=1, width=100, css_classes=["rb-samples"]
        )
        self.rb_tolerances = pn.widgets.TextInput(
            label="Tolerances (NAME=PCT, ...)",
            value="stiffness=5%",
            css_classes=["rb-tolerances"],
            width=360,
            description="a parameter (kx, ka2, ma1, EI, ...) or a group (stiffness, "
            "mass, damping) = percent: the standard deviation of a normal",
        )
        self.rb_seed = pn.widgets.IntInput(label="Seed", value=0, width=90, css_classes=["rb-seed"])
        self.rb_button = pn.widgets.Button(
            label="Run robustness", color="primary", css_classes=["run-robustness"]
        )
        self.rb_button.on_click(lambda e: self.run_robustness())
        self.robustness_row = pn.FlexBox(
            self.rb_button,
            self.rb_samples,
            self.rb_tolerances,
            self.rb_seed,
            flex_wrap="wrap",
            align_items="end",
        )
        self.sw_vary = pn.widgets.TextInput(
            label="Sweep (NAME=LO:HI:N, ...)",
            value="frequency=30:40:3",
            css_classes=["sw-vary"],
            width=360,
            description="a setting (frequency, amplitude, section.field) or a physical parameter "
            "(kx, ka2, EI, ...: absolute values); several make a grid",
        )
        self.sw_run = pn.widgets.Select(
            label="Sweep runs",
            options=["solve", "study"],
            value="solve",
            css_classes=["sw-run"],
            width=120,
        )
        self.sw_button = pn.widgets.Button(
            label="Run sweep", color="primary", css_classes=["run-sweep"]
        )
        self.sw_button.on_click(lambda e: self.run_sweep())
        # every job kind's button follows the one runner (and the fields' validity)
        self.job_buttons = {**self.buttons, "robustness": self.rb_button, "sweep": self.sw_button}
        self.robustness_row = pn.Column(
            self.robustness_row,
            pn.FlexBox(
                self.sw_button, self.sw_vary, self.sw_run, flex_wrap="wrap", align_items="end"
            ),
            sizing_mode="stretch_width",
        )

    def sweep_settings(self) -> dict:
        """The sweep's settings from its controls; a bad entry raises ValueError naming it."""
        from ..cli import CliError, _parse_vary
        from ..solver.analysis.sweeps import SweepProblem, sweep_grid

        try:
            vary = _parse_vary(
                [t for t in self.sw_vary.value.replace(";", ",").split(",") if t.strip()]
            )
        except CliError as exc:
            raise ValueError(_in_words(exc)) from None
        problem = SweepProblem(
            design=self.state.to_design(),
            points=tuple(sweep_grid(vary)),
            run=self.sw_run.value,
            method=self.solve_method.value,
        )
        for i in range(len(problem.points)):
            problem.design_at(i)  # every point checked before the worker starts
        return {
            "vary": [list(v) for v in vary],
            "run": self.sw_run.value,
            "method": self.solve_method.value,
        }

    def run_sweep(self):
        """The solve (with the chosen method) or the study at every point of the grid, in the
        worker."""
        if self._busy():
            return
        try:
            settings = self.sweep_settings()
        except ValueError as exc:
            self._notify(f"Sweep: {exc}")
            return
        self._submit("sweep", settings)

    def robustness_settings(self) -> dict:
        """The robustness run's settings from its controls; a bad entry raises ValueError naming
        it."""
        from ..cli import CliError, _parse_tolerances
        from ..solver.analysis.perturbation import expand_tolerances

        try:
            tol = _parse_tolerances(
                [t for t in self.rb_tolerances.value.replace(";", ",").split(",") if t.strip()]
            )
        except CliError as exc:
            raise ValueError(_in_words(exc)) from None
        expand_tolerances(
            [self.state.to_design()], tol
        )  # DesignError (a ValueError) names the field
        return {
            "samples": int(self.rb_samples.value),
            "tolerances": tol,
            "seed": int(self.rb_seed.value),
            "distribution": "normal",
            "designs": ["original", "modified"],
        }

    def run_robustness(self):
        """The open-loop Monte Carlo of the study's two designs, in the worker (progress per
        batch)."""
        if self._busy():
            return
        try:
            settings = self.robustness_settings()
        except ValueError as exc:
            self._notify(f"Robustness: {exc}")
            return
        self._submit("robustness", settings)

    def _omega_text(self):
        return ", ".join(f"{w:g}" for w in self.state.omega)

    def _build_table1(self):
        """The sidebar's Table 1: bounds as changes from the original value, and Lambda."""
        self.table1_inputs = []
        rows = [
            pn.pane.HTML(
                "<p class='t1-note'>Bounds are <b>changes from the original</b> value (its unit "
                "beside the name); "
                "the results' Table 1 shows absolute values.</p>",
                sizing_mode="stretch_width",
            ),
            pn.Row(
                pn.pane.HTML("<b>variable</b>", width=92),
                pn.pane.HTML("<b>lower change</b>", width=110),
                pn.pane.HTML("<b>upper change</b>", width=110),
                pn.pane.HTML("<b>Lambda [-]</b>", width=90),
            ),
        ]
        for i, v in enumerate(self.state.dsm_table):
            lo = pn.widgets.FloatInput(
                value=float(v["lower"]), width=110, css_classes=[f"t1-{v['name']}-lower"], label=""
            )
            hi = pn.widgets.FloatInput(
                value=float(v["upper"]), width=110, css_classes=[f"t1-{v['name']}-upper"], label=""
            )
            w = pn.widgets.FloatInput(
                value=float(v["weight"]), width=90, css_classes=[f"t1-{v['name']}-weight"], label=""
            )
            for col, wid in (("lower", lo), ("upper", hi), ("weight", w)):
                wid.param.watch(lambda e, i=i, col=col: self._edit_row(i, col, e.new), "value")
            self.table1_inputs.append((lo, hi, w))
            rows.append(
                pn.Row(
                    pn.pane.HTML(
                        f"{v['name']} <small>[{KIND_UNIT.get(v['kind'], '')}]</small>", width=92
                    ),
                    lo,
                    hi,
                    w,
                )
            )
        self.table1.objects = rows

    def _sync_widgets(self):
        """Show the state's values in the widgets that are not ``pn.Param``'s (after a load)."""
        st = self.state
        self.outputs_w.options = list(st._base.labels)
        self.outputs_w.value = list(st.outputs)
        self.omega_w.value = self._omega_text()
        if [r["name"] for r in st.dsm_table] != [
            lo.css_classes[0][3:-6] for lo, _, _ in self.table1_inputs
        ]:
            self._build_table1()
        for v, (lo, hi, w) in zip(st.dsm_table, self.table1_inputs, strict=True):
            lo.value, hi.value, w.value = float(v["lower"]), float(v["upper"]), float(v["weight"])

    def _session_options(self):
        """Label -> (root, name): the user's sessions, then the shipped ones not shadowed."""
        opts = {
            r["name"]: (str(self.sessions_root), r["name"])
            for r in list_sessions(self.sessions_root)
            if r.get("ok")
        }
        if (
            self.shipped_root is not None
            and self.shipped_root.resolve() != self.sessions_root.resolve()
        ):
            for r in list_sessions(self.shipped_root):
                if r.get("ok") and r["name"] not in opts:
                    opts[f"{r['name']} (shipped)"] = (str(self.shipped_root), r["name"])
        return opts

    def _edit_omega(self, event):
        try:
            values = [float(x) for x in event.new.replace(";", ",").split(",") if x.strip()]
        except ValueError:
            self.state.set_input_error(
                "dsm.omega", f"{event.new!r} is not a list of numbers separated by commas"
            )
            return
        # validated even when the values are the ones before the error (no change event then)
        self.state.set_input_error("dsm.omega", None)
        self.state.omega = values

    def _edit_row(self, i, col, value):
        rows = [dict(r) for r in self.state.dsm_table]
        if rows[i][col] == value:
            return
        rows[i][col] = value
        self.state.dsm_table = rows

    def _show_errors(self, *_):
        errs = self.state.errors
        self.errors.object = "<br>".join(
            # the field's label, then its key in the model file (where a TOML edit goes)
            f"<b>{self.state.describe(k)}</b> <small>({k})</small>: {v}"
            for k, v in errs.items()
        )
        self.errors.visible = bool(errs)
        bad_attrs = {
            FIELD_ATTRS.get(k, "omega" if k.startswith("dsm.omega") else None) for k in errs
        }
        outline = {"outline": "2px solid #d62728", "outline-offset": "1px"}
        # cleared by explicit values: an emptied style may leave the old one on the element
        clear = {"outline": "none", "outline-offset": "0px"}
        for n in SCALARS:
            wid = self.params._widgets.get(n)
            if wid is not None:
                wid.styles = outline if n in bad_attrs else clear
        self.outputs_w.styles = outline if "outputs" in bad_attrs else clear
        self.omega_w.styles = outline if "omega" in bad_attrs else clear
        for v, (lo, hi, w) in zip(self.state.dsm_table, self.table1_inputs, strict=False):
            for col, wid in (("lower", lo), ("upper", hi), ("weight", w)):
                wid.styles = outline if f"dsm.variables.{v['name']}.{col}" in errs else clear
        self._refresh_buttons()

    def _refresh_buttons(self):
        """Run buttons: off while a job runs or a field is bad; Cancel: on only while a job runs."""
        running = self.runner.status == "running"
        for b in self.job_buttons.values():
            b.disabled = running or bool(self.state.errors)
        self.cancel_btn.disabled = not running
        self.cancel_btn.color = "warning" if running else "default"

    def _mark_stale(self, *_):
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

    # ------------------------------------------------------------------- runs
    def run_settings(self, kind) -> dict | None:
        """The run settings the controls choose: the solve's method, the study's extra method,
        the trade-off's bounds."""
        if kind == "solve" and self.solve_method.value != "causal":
            return {"method": self.solve_method.value}
        if kind == "study" and self.study_optimal.value:
            return {"methods": ["causal", "optimal"]}
        if kind == "tradeoff":
            return {"ratios": _ratios(self.tradeoff_ratios.value)}
        return None

    def _notify(self, text: str) -> None:
        """Show (or with "" clear) the reason a click was refused."""
        if self.notice.object != text:
            self.notice.object = text
        self.notice.visible = bool(text)

    def _busy(self) -> bool:
        """A new click is a new action: the last refusal goes; refused while a job runs."""
        self._notify("")
        if self.runner.status == "running":
            self._notify(
                f"A {self.runner.kind} is running: wait for it to finish or cancel it first."
            )
            return True
        return False

    def _submit(self, kind, settings) -> bool:
        """Send ``kind`` to the worker with the edited design, or say why not."""
        text = self.state.model_text() if self.state.validate() else None
        if not self.state.submit(self.runner, kind, settings):
            self._notify("Fix the fields marked in red first.")
            return False
        self._submitted = text
        pid = self.runner.worker_pid
        self.status.object = f"Running {kind} in the worker process (pid {pid}) ..."
        self.progress.value = 0
        self._refresh_buttons()
        return True

    def run(self, kind):
        if self._busy():
            return
        try:
            settings = self.run_settings(kind)
        except ValueError as exc:
            self._notify(f"Trade-off bounds: {exc}")
            return
        self._submit(kind, settings)

    def cancel(self):
        self._notify("")
        self.runner.cancel()
        self.status.object = self.runner.message
        self.progress.value = 0
        self._refresh_buttons()

    def poll(self):
        was = self.runner.status == "running"
        running = self.runner.poll()
        if running:
            now = time.monotonic()
            if now - self._last_progress < 0.5:
                return  # twice a second is enough to read; each update costs the browser a layout
            self._last_progress = now
            frac, msg, kind = self.runner.progress, self.runner.message, self.runner.kind
            if kind == "study" and frac >= 0.5 - 1e-9:  # no intermediate events from here
                msg = (
                    f"DSM done ({msg}); inverting and simulating the original and the "
                    "modified design"
                )
            # never the indeterminate (animated) bar: in a browser without a GPU its animation
            # took most of a core from the worker (measured: 0.9 core during a run, 0.13 idle)
            value = int(100 * frac)
            if self.progress.value != value:
                self.progress.value = value
            text = f"{kind} (worker pid {self.runner.worker_pid}): {msg}"
            if self.status.object != text:
                self.status.object = text
        elif was:
            self.progress.value = 100 if self.runner.status == "done" else 0
            if self.runner.result is not None:
                self.pending.append((self.runner.result, self._submitted))
                self.show(
                    self.runner.kind,
                    self.runner.result,
                    model_text=self._submitted,
                    label=f"unsaved run {len(self.pending)} of this page",
                )
            self.status.object = f"{self.runner.kind} {self.runner.status}: {self.runner.message}"
            self._refresh_buttons()

    # ------------------------------------------------------------------ views
    def show(self, kind, record: RunRecord, model_text=None, label=None):
        """Show a run's record; ``model_text`` is the model it was computed with (the state's
        when not given), ``label`` says which run it is (shown beside the results)."""
        summary, arrays = record.summary, record.arrays
        if model_text is None:
            model_text = self.state.model_text()
        design = loads_model(model_text, "shown run")
        tabs = [("Harmonics (Fig. 3b)", lambda: self._harmonics_plot(design))]
        if model_text != self.shown_text:  # nothing of another design's runs stays beside this one
            self.shown_from = {}
            self.table2.object = (
                "<p>Run the study to compare the original and the modified design.</p>"
            )
            self.table1_result.object = ""
            self.tradeoff_pane.objects = []
            self._set_plots(tabs)
            self.latest = None
            self.rerun_btn.disabled = self.export_btn.disabled = True
        self.shown_from[kind] = (label or f"a {kind} run", record)
        self._show_provenance()
        if kind == "study" and summary.get("table2"):
            html = self._table2_html(summary["table2"])
            if summary.get("optimal_table2"):
                html += (
                    "<h4 class='t2-optimal'>Table 2 with the least-squares forces from rest "
                    "(optimal, at the NMP floor)</h4>"
                    f"<p>{summary['optimal_original'].get('message', '')}</p>"
                    + self._table2_html(summary["optimal_table2"])
                )
            html += _search_note({"original": summary["original"], "modified": summary["modified"]})
            self.table2.object = html
            self.table1_result.object = self._table1_html(summary["parameters"], design)
            docs = [
                ("original", summary["original"], "original_"),
                ("modified", summary["modified"], "modified_"),
            ]
        elif kind == "solve" and "errors" in summary:
            docs = [("design", summary, "")]
            self.table2.object = self._solve_html(summary)
        elif kind == "dsm":
            self.table1_result.object = self._table1_html(summary["parameters"], design)
            docs = []
        elif kind == "tradeoff" and summary.get("tradeoff"):
            # beside the study's Table 2, never in its place
            self.tradeoff_pane.objects = [
                pn.pane.HTML(
                    self._tradeoff_html(summary["tradeoff"]),
                    sizing_mode="stretch_width",
                    stylesheets=[TABLE_CSS],
                ),
                self._tradeoff_plot(summary["tradeoff"]),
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
            keep = [
                (name, obj)
                for name, obj in zip(self.plots._names, self.plots.objects, strict=False)
                if name not in {n for n, _ in extra}
            ]
            self._set_plots(extra + keep)
            self.shown_text = (
                model_text  # the design these runs belong to: a next run of it keeps them
            )
            return
        else:
            docs = []
        self.shown_text = model_text
        self._mark_stale()
        if docs:
            tabs = self._series_tabs(docs, arrays, design) + tabs
            if any(doc.get("conveying") for _, doc, _ in docs):  # issue 19 (built when opened)
                tabs.append(("Conveying", lambda: conveying_tabs(docs, design)[0][1]))
            self._show_scene(kind, arrays, design)
            self.latest = (kind, arrays, design)
            self.rerun_btn.disabled = False
            self.export_design.options = [d[0] for d in docs]
            self.export_design.value = docs[-1][
                0
            ]  # the modified design of a study, the design of a solve
            self.export_btn.disabled = False
            self._export_name()
            self._set_plots(tabs)

    def _show_provenance(self):
        """Which run each result on show belongs to."""
        self.provenance.object = "**On show:** " + "; ".join(
            f"{kind} from {label}" for kind, (label, _) in self.shown_from.items()
        )
        self.provenance.visible = bool(self.shown_from)

    def _set_plots(self, tabs):
        """Put ``tabs`` -- ``(name, pane)`` or ``(name, builder)`` -- in the figure tabs.  A
        builder's tab holds an empty column until it is first opened (and the Figures tab is on
        show): only then are its Bokeh figures built and sent to the page."""
        items = []
        builders = {}
        for name, obj in tabs:
            if callable(obj) and not isinstance(obj, pn.viewable.Viewable):
                holder = pn.Column(sizing_mode="stretch_width", css_classes=["lazy-figure"])
                builders[id(holder)] = obj
                obj = holder
            elif id(obj) in self._builders:  # a tab kept from before, still unbuilt
                builders[id(obj)] = self._builders[id(obj)]
            items.append((name, obj))
        self._builders = builders
        self.plots[:] = items
        if self.plots.active >= len(items):
            self.plots.active = 0
        self._build_shown()

    def _build_shown(self, *_):
        """Build the figure tab on show, if it is still a placeholder (``_set_plots``)."""
        if self.main_tabs is not None and self.main_tabs.active != 1:
            return  # the Figures tab is not open: nothing of it is seen
        if not self.plots.objects:
            return
        self._fill_tab(self.plots.objects[min(self.plots.active, len(self.plots.objects) - 1)])

    def _fill_tab(self, holder) -> None:
        """Fill a placeholder tab with its figures; a builder that fails leaves a one-line
        message in the tab (and is tried again when the tab is next opened)."""
        builder = self._builders.get(id(holder))
        if builder is None:
            return
        try:
            holder.objects = [builder()]
        except Exception as exc:  # noqa: BLE001 (a figure that cannot be drawn says so)
            holder.objects = [
                pn.pane.HTML(
                    f"<p class='figure-error'>This figure could not be drawn from the stored "
                    f"run: {type(exc).__name__}: {exc}</p>",
                    sizing_mode="stretch_width",
                )
            ]
            return
        self._builders.pop(id(holder), None)

    def build_all_figures(self):
        """Build every figure tab now (headless use: exports, tests)."""
        for holder in list(self.plots.objects):
            self._fill_tab(holder)

    def _export_name(self, *_):
        self.export_btn.filename = (
            f"forces-{self.export_design.value}-{self.export_span.value}-"
            f"{self.export_rate.value:g}Hz.csv"
        )

    def _export_csv(self):
        """The forces of the run on show, resampled (``drive.resample_forces``), as CSV."""
        if self.latest is None:
            return io.StringIO("")
        kind, arrays, design = self.latest
        pre = _KINDS[kind].design_names().get(self.export_design.value, "")
        try:
            t, f = resample_forces(
                *stored_forces(arrays, pre, self.export_span.value),
                float(self.export_rate.value or 0),
                self.export_span.value,
                1.0 / design.reference.frequency_hz,
            )
        except (ValueError, KeyError) as exc:
            self.status.object = f"Forces not exported: {exc}"
            return io.StringIO("")
        self.status.object = (
            f"Exported {len(t)} samples of {f.shape[1]} forces ({self.export_span.value}, "
            f"{self.export_rate.value:g} Hz)."
        )
        return io.StringIO(forces_csv(t, f, [f"f{i + 1}" for i in range(f.shape[1])]))

    def open_rerun(self):
        """Record the latest result and serve it with a local rerun web viewer (127.0.0.1)."""
        import tempfile
        from types import SimpleNamespace

        from .recording import run_series, write_recording
        from .rerun_page import RecordingPage

        if self.latest is None:
            return
        kind, arrays, design = self.latest
        if self._tmp is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="feeder-rerun-")
        series = run_series(SimpleNamespace(kind=kind, arrays=arrays), design)
        path = write_recording(Path(self._tmp.name) / f"{kind}.rrd", series)
        # the viewer's files and the recording from this process: no idle rerun process,
        # nothing from outside
        try:
            if self.viewer is None:
                self.viewer = RecordingPage()
            url = self.viewer.show(path)
        except (RuntimeError, TimeoutError, OSError) as exc:
            self.status.object = f"rerun viewer: {exc}"
            return
        self.rerun_pane.object = (
            f'<p><a href="{url}" target="_blank">open in a new tab</a></p>'
            f'<iframe src="{url}" style="width:100%;height:720px;border:0" title="rerun"></iframe>'
        )
        self.status.object = f"rerun viewer at {url}"

    def _show_scene(self, kind, arrays, design):
        """The deformed tray of the latest result in the session's own viser server."""
        from .scene import TrayScene, run_entries, scene_parts

        entries = run_entries(kind, arrays, design)
        if not entries:
            return
        if self.scene is None:
            self.scene = TrayScene(host="127.0.0.1", port=8080)
        self.scene.show(entries)
        self.scene.show_parts(scene_parts(kind, arrays))  # issue 19: the conveyed parts
        self.scene_pane.object = (
            f'<iframe src="{self.scene.url}" style="width:100%;height:620px;border:0" '
            'title="3D view of the tray"></iframe>'
        )

    def close(self):
        self.runner.close()
        if self.scene is not None:
            self.scene.stop()
        if self.viewer is not None:
            self.viewer.stop()
        if self._tmp is not None:
            self._tmp.cleanup()

    # ----------------------------------------------------------------- tables
    def _table2_html(self, rows):
        def pct(x):
            return "-" if x is None else f"{x:+.1f} %"

        body = "".join(
            f"<tr><td>{r['label']}</td><td>{eng(r['original'], r.get('unit', ''))}</td><td>"
            f"{eng(r['modified'], r.get('unit', ''))}</td>"
            f"<td>{pct(r['variation_pct'])}</td><td>"
            f"{eng(r['paper_original'], r.get('unit', ''))}</td>"
            f"<td>{eng(r['paper_modified'], r.get('unit', ''))}</td></tr>"
            for r in rows
        )
        return (
            "<table class='t2'><tr><th>Table "
            "2</th><th>original</th><th>modified</th><th>variation</th><th>paper original</th>"
            f"<th>paper modified</th></tr>{body}</table>"
        )

    def _solve_html(self, doc):
        """One run's figures: errors per coordinate, the Fig. 10 maxima, forces, the NMP floor."""
        outs = set(doc["outputs"])

        def unit(lab):
            return "deg" if "phi" in lab else "m"

        # each kind's round-off as 0 (a symmetric tray's phi3 at 1e-12 deg)
        shown = {lab: dict(v) for lab, v in doc["errors"].items()}
        for u in ("m", "deg"):
            labs = [lab for lab in shown if unit(lab) == u]
            for k in ("rms", "max"):
                for lab, x in zip(labs, noise_free([shown[lab][k] for lab in labs]), strict=True):
                    shown[lab][k] = x
        body = "".join(
            f"<tr><td>e_{lab}{' (imposed)' if lab in outs else ''}</td><td>"
            f"{eng(v['rms'], unit(lab))}</td>"
            f"<td>{eng(v['max'], unit(lab))}</td></tr>"
            for lab, v in shown.items()
        )
        body += "".join(
            f"<tr><td>{k.replace('_', ' ', 1).replace('_e_', ' e_')}</td><td></td><td>"
            f"{eng(v, unit(k))}</td></tr>"
            for k, v in doc["summary"].items()
        )
        body += "".join(
            f"<tr><td>{f}</td><td>{eng(v['rms'], 'N')}</td><td>{eng(v['max'], 'N')}</td></tr>"
            for f, v in doc["forces"].items()
        )
        floor = doc.get("nmp_floor")
        note = ""
        if floor and floor["zeros"]:
            note = (
                "<p class='floor'>non-minimum-phase floor: e_eta RMS &ge; "
                f"{eng(floor['rms'], 'm')} for any causal forces from rest "
                f"(RHP zero {eng(floor['zeros'][0][0], '1/s')}, alignment "
                f"{floor['alignment'][0]:.3g}); this run "
                f"{eng(floor['achieved_rms'], 'm')}</p>"
            )
        return (
            f"<table class='t2'><tr><th>{doc.get('method', 'causal')} "
            f"solve</th><th>RMS</th><th>MAX</th></tr>{body}</table>{note}"
            + _search_note({"design": doc})
        )

    def _tradeoff_html(self, rows):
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
        for r in rows:
            bound = "none" if r["max_floor_ratio"] is None else f"x{r['max_floor_ratio']:g}"
            if not r["success"]:
                body += (
                    f"<tr><td>{bound}</td><td colspan='{8 + len(outs)}'>failed: "
                    f"{r.get('message', '')}</td></tr>"
                )
                continue
            v = r["variation_pct"]
            body += (
                f"<tr><td>{bound}</td><td>x{r['floor_ratio']:.2f}</td>"
                + "".join(f"<td>{v[k]:+.1f} %</td>" for k in keys)
                + "".join(f"<td>{eng(r['imposed_rms'][o], 'm')}</td>" for o in outs)
                + "</tr>"
            )
        return (
            "<p>Trade-off: the study for each bound on the modified design's non-minimum-phase "
            "floor "
            "(variations of the modified design against the original; imposed errors of the "
            "modified design).</p>"
            f"<table class='t2 tradeoff-table' style='white-space:nowrap'>{head}{body}</table>"
        )

    def _tradeoff_plot(self, rows):
        """The trade-off curve: the tray's non-uniformity (last period) against the imposed
        error."""
        ok = [r for r in rows if r["success"]]
        p = _fig(
            "Trade-off: uniformity against imposed error",
            "imposed error RMS of the modified design [µm]",
            "variation of max e_yt [%]",
            height=380,
        )
        if ok:
            x = [
                1e6 * float(np.sqrt(np.mean(np.square(list(r["imposed_rms"].values())))))
                for r in ok
            ]
            lab = [
                "none" if r["max_floor_ratio"] is None else f"x{r['max_floor_ratio']:g}" for r in ok
            ]
            o = np.argsort(x)
            for key, color, name in (
                ("last_max_e_yt", PALETTE[0], "last period"),
                ("max_e_yt", PALETTE[1], "whole run"),
            ):
                y = [r["variation_pct"][key] for r in ok]
                src = ColumnDataSource(
                    {"x": [x[i] for i in o], "y": [y[i] for i in o], "label": [lab[i] for i in o]}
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

    def _table1_html(self, params, design=None):
        kinds = {v.name: v.kind for v in design.dsm.variables} if design is not None else {}
        body = ""
        for n, r in params.items():
            u = KIND_UNIT.get(kinds.get(n, ""), "")
            # the DSM's optimum within 1e-6 of the bound span of a bound is that bound (the
            # optimizer's tolerance, not a design: 9.3e-7 kg of a 0-3 kg nodal mass)
            span = abs(r["upper"] - r["lower"]) if None not in (r["upper"], r["lower"]) else 0.0
            mod = snap(r["modified"], r["lower"], r["upper"], r["original"])
            if span and min(abs(mod - b) for b in (r["lower"], r["upper"])) <= 1e-6 * span:
                mod = min((r["lower"], r["upper"]), key=lambda b: abs(mod - b))
            at = r.get("active")
            body += (
                f"<tr><td>{n}</td><td>{eng(r['original'], u, 4)}</td><td>"
                f"{eng(r['lower'], u, 4)}</td><td>{eng(r['upper'], u, 4)}</td>"
                f"<td>{eng(mod, u, 4)}{' <small>(at ' + at + ')</small>' if at else ''}</td><td>"
                f"{eng(r['paper_modified'], u, 4)}</td></tr>"
            )
        return (
            "<table class='t1'><tr><th>Table 1 (absolute values)</th><th>original</th><th>lower "
            "bound</th><th>upper bound</th>"
            f"<th>modified</th><th>paper</th></tr>{body}</table>"
        )

    # ---------------------------------------------------------------- figures
    def _series_tabs(self, docs, arrays, design):
        """The figure tabs of a run, from its stored series (``runs.SERIES_KEYS``), both designs
        on the same axes (original solid, modified dashed), one colour per series.

        Each tab is ``(name, builder)``: ``_set_plots`` builds a tab's Bokeh figures when it is
        first opened (issue 14: building all of them took most of a result's display time)."""
        labels = list(design.labels)
        ys = [lab for lab in labels if lab.startswith("y")]
        phis = [lab for lab in labels if lab.startswith("phi")]
        outputs = list(design.outputs)
        nonimp = [lab for lab in ys if lab not in outputs]
        runs = []  # (name, doc, pre, t) of the designs with stored series
        for name, doc, pre in docs:
            if arrays.get(pre + "t") is not None:
                runs.append((name, doc, pre, np.asarray(arrays[pre + "t"], float)))
        title = " and ".join(r[0] for r in runs)
        missing = [name for name, _, pre, _ in runs if pre + "errors" not in arrays]
        note = ""
        if missing:
            note = (
                f"<p class='series-missing'>The {' and '.join(missing)} run was stored before "
                "runs kept their error series: "
                "its error figures are not shown (they are never recomputed here). Run it again, "
                "or recompute the session with "
                "<code>workbench replay --recompute</code>.</p>"
            )

        def pane(*figs):
            items = [pn.pane.Bokeh(p, sizing_mode="stretch_width") for p in figs]
            if note:
                items.insert(0, pn.pane.HTML(note, sizing_mode="stretch_width"))
            return pn.Column(*items, sizing_mode="stretch_width")

        def forces():
            p = _fig(f"Forces, {title} (Fig. 5)", "t [s]", "f [kN]")
            for name, _, pre, t in runs:
                f = np.asarray(arrays[pre + "f"], float)
                for i in range(f.shape[1]):
                    k = _pick(len(t), f[:, i])
                    _line(p, t[k], f[k, i] / 1e3, PALETTE[i % 10], f"f{i + 1} {name}", name)
            return pane(p)

        def errors(group, head, fig_no, y_label):
            p = _fig(f"{head}, {title} ({fig_no})", "t [s]", y_label)
            for name, _, pre, t in runs:
                if pre + "errors" not in arrays:
                    continue
                elabels = [str(x) for x in arrays[pre + "error_labels"]]
                E = np.asarray(arrays[pre + "errors"], float)
                for i, lab in enumerate(group):
                    e = E[:, elabels.index(lab)] * (1.0 if lab.startswith("phi") else 1e3)
                    k = _pick(len(t), e)
                    _line(p, t[k], e[k], PALETTE[i % 10], f"e_{lab} {name}", name)
            return pane(p)

        def rms():
            p = _fig(f"RMS error histories, {title} (Fig. 10)", "t [s]", "RMS [mm]")
            q = _fig(
                f"RMS of the nodal rotations e_phi(t), {title} (Fig. 10)",
                "t [s]",
                "e_phi [deg]",
                height=300,
            )
            for name, _, pre, t in runs:
                if pre + "errors" not in arrays:
                    continue
                for j, h in enumerate(("e_yt", "e_yni", "e_eta")):
                    v = np.asarray(arrays[pre + h], float) * 1e3
                    k = _pick(len(t), v)
                    _line(p, t[k], v[k], PALETTE[j], f"{h} {name}", name)
                v = np.asarray(arrays[pre + "e_phi"], float)
                k = _pick(len(t), v)
                _line(q, t[k], v[k], PALETTE[3], f"e_phi {name}", name)
            return pane(p, q)

        def poles():
            slow_map = _fig(
                f"Poles of the internal dynamics near the imaginary axis, {title} (Fig. 4)",
                "Re [1/s]",
                "Im [rad/s]",
            )
            all_map = _fig(f"All finite poles, {title}", "Re [1/s]", "Im [rad/s]", height=320)
            pole_re, pole_im, beyond = [], [], 0
            for name, doc, _, _ in runs:
                self._poles(slow_map, doc, name, design)
                self._poles(all_map, doc, name, design)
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
                p.add_layout(
                    Span(location=0, dimension="height", line_color="#999999", line_width=1)
                )
            if pole_re:  # the upper map shows the slow poles; the lower one every pole
                from bokeh.models import Range1d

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

        def cartesian():
            p = _fig(
                f"Cartesian displacements of the tray nodes, {title} (Fig. 8)", "x [mm]", "y [mm]"
            )
            for name, _, pre, t in runs:
                z = np.asarray(arrays[pre + "z"], float)
                xt = z[:, labels.index("xt")] * 1e3
                k = _pick(len(t))
                for i, lab in enumerate(ys):
                    y = z[k, labels.index(lab)] * 1e3
                    _line(p, xt[k], y, PALETTE[i % 10], f"{lab} {name}", name)
            return pane(p)

        def rotations():
            p = _fig(f"Nodal rotations, {title} (Fig. 9)", "t [s]", "phi [deg]")
            for name, _, pre, t in runs:
                z = np.asarray(arrays[pre + "z"], float)
                for i, lab in enumerate(phis):
                    r = np.degrees(z[:, labels.index(lab)])
                    k = _pick(len(t), r)
                    _line(p, t[k], r[k], PALETTE[i % 10], f"{lab} {name}", name)
            return pane(p)

        def method_forces(m, t0):
            p = _fig(f"Forces, {m}: original and modified", "t [s]", "f [kN]")
            for which in ("original", "modified"):
                f = arrays.get(f"{m}_{which}_f")
                if f is None or len(f) != len(t0):
                    continue
                f = np.asarray(f, float)
                for i in range(f.shape[1]):
                    k = _pick(len(t0), f[:, i])
                    lab = f"f{i + 1} {which}"
                    _line(p, np.asarray(t0)[k], f[k, i] / 1e3, PALETTE[i % 10], lab, which)
            return pn.pane.Bokeh(p, sizing_mode="stretch_width")

        ylab = "e [mm]" + (" | [deg]" if any("phi" in o for o in outputs) else "")
        tabs = [
            ("Forces (Fig. 5)", forces),
            ("Imposed (Fig. 6)", lambda: errors(outputs, "Imposed errors", "Fig. 6", ylab)),
            (
                "Non-imposed (Fig. 7)",
                lambda: errors(nonimp, "Non-imposed errors", "Fig. 7", "e [mm]"),
            ),
            ("Poles (Fig. 4)", poles),
            ("Tray nodes (Fig. 8)", cartesian),
            ("Rotations (Fig. 9)", rotations),
            ("RMS (Fig. 10)", rms),
        ]
        t0 = arrays.get(docs[0][2] + "t") if docs else None
        for m in [k[: -len("_original_f")] for k in arrays if k.endswith("_original_f")]:
            if t0 is None:
                break
            tabs.append((f"Forces, {m}", lambda m=m: method_forces(m, t0)))
        return tabs

    @staticmethod
    def _poles(p, doc, name, design):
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
                        x_offset=14,
                        y_offset=8 if not filled else -22,
                        text_font_size="10pt",
                    )
                )
                src.data["t"] = [f"{name}: {x}" for x in src.data["t"]]

    def _harmonics_plot(self, design=None):
        d = design or (self.state.to_design() if self.state.valid else self.base)
        ref = Reference(d.reference)
        k = np.arange(1, 16)
        amp = 2 * np.abs(ref.shape_coefficients(15)[1:]) * abs(ref.gains([d.outputs[0]])[0]) * 1e3
        p = _fig(
            "Harmonics of the reference (Fig. 3b)",
            "f [Hz]",
            f"amplitude of {d.outputs[0]} [mm]",
            legend=False,
        )
        p.vbar(x=k * ref.frequency_hz, top=amp, width=ref.frequency_hz * 0.6, color=PALETTE[0])
        return pn.pane.Bokeh(p, sizing_mode="stretch_width")

    # --------------------------------------------------------------- sessions
    def save(self):
        self._notify("")
        name = self.session_name.value.strip()
        if self._shadows_shipped(name):
            self.status.object = (
                f"Not saved: {name!r} is the name of a session shipped with the workbench, "
                f"and a session of yours by that name would hide it; choose another name, "
                f"e.g. {name}-mine."
            )
            return
        if not self.state.validate():  # the session's model is the sidebar's: it must build
            bad = "; ".join(f"{k}: {v}" for k, v in self.state.errors.items())
            self.status.object = f"Not saved: fix the fields marked in red first ({bad})."
            return
        try:
            path = session_path(self.sessions_root, name)
            text = self.state.model_text()
            # under the session's lock: re-read, append, save; the runs stay here until saved
            self.sessions_root.mkdir(parents=True, exist_ok=True)
            added, sess = append_runs(
                self.sessions_root,
                name,
                text,
                "dashboard",
                [r for r, _ in self.pending],  # each record keeps its settings (replay needs them)
                models=[m for _, m in self.pending],  # and the design it was computed with
                replace_model=self.opened == (str(self.sessions_root), name),
            )
            saved = {id(r): run.id for (r, _), run in zip(self.pending, added, strict=True)}
            self.pending = []
            for kind, (_, rec) in list(self.shown_from.items()):
                if id(rec) in saved:
                    self.shown_from[kind] = (f"{saved[id(rec)]} of session {name}", rec)
            self._show_provenance()
            from .recording import record_session

            record_session(path)  # the .rrd beside the session (regenerable output)
        except (SessionError, OSError) as exc:
            self.status.object = f"Not saved: {exc}"
            return
        self.opened = (str(self.sessions_root), name)
        self._list_runs(sess)
        self.open_select.options = self._session_options()
        self.open_select.value = (str(self.sessions_root), name)  # the session just saved
        self.status.object = (
            f"Saved session {name} in {self.sessions_root} (revision {sess.revision}, "
            f"{len(sess.runs)} run(s))."
        )

    def open(self):
        self._notify("")
        if not self.open_select.value:
            self.status.object = "No saved session to open."
            return
        root, name = self.open_select.value
        try:
            sess = load_session(session_path(root, name))
            design = loads_model(sess.model_text, f"session {name}")
            texts = {r.id: self._canonical(r.model_text) for r in sess.runs}
        except (SessionError, ValueError) as exc:
            self.status.object = f"Cannot open: {exc}"
            return
        self.state.load(design)
        self._sync_widgets()
        self._show_errors()
        self.shown_text = None
        self.shown_from = {}
        for run in sess.runs:  # each run with its own design: a later design's runs replace
            self.show(run.kind, run.record, model_text=texts[run.id], label=run.id)
        self._mark_stale()
        self.opened = (str(root), name)
        self._list_runs(sess)
        # a shipped session's name is not the user's to save under (it would hide it)
        self.session_name.value = f"{name}-mine" if self._read_only() else name
        self.status.object = (
            f"Opened session {name}: {len(sess.runs)} run(s), revision {sess.revision}."
        )

    @staticmethod
    def _canonical(text: str) -> str:
        """A model text as the page writes it (a run saved by the CLI or an older schema holds
        the model file's own text): equal designs then compare equal as texts."""
        from ..modelfile import dumps_model

        d = loads_model(text, "saved run")
        return dumps_model(d, samples_file=d.reference.samples_file or None)

    def _list_runs(self, sess):
        self.runs_select.options = {
            f"{r.id} {r.kind} {r.status} {r.created}": r.id for r in reversed(sess.runs)
        }
        self.delete_run_btn.disabled = not sess.runs or self._read_only()

    def _shadows_shipped(self, name: str) -> bool:
        """Whether saving ``name`` in the user's folder would hide a shipped session."""
        if self.shipped_root is None or self.shipped_root.resolve() == self.sessions_root.resolve():
            return False
        return any(r["name"] == name for r in list_sessions(self.shipped_root))

    def _read_only(self) -> bool:
        return (
            self.opened is not None
            and self.shipped_root is not None
            and Path(self.opened[0]).resolve() == self.shipped_root.resolve()
            and self.shipped_root.resolve() != self.sessions_root.resolve()
        )

    def delete_run(self):
        """Delete the chosen run of the open session on purpose, then show what is left."""
        if self.opened is None or not self.runs_select.value:
            self.status.object = "Open a session and choose one of its runs first."
            return
        if self._read_only():
            self.status.object = "Shipped sessions are read-only: save it under your own name."
            return
        root, name = self.opened
        rid = self.runs_select.value
        try:
            delete_run(root, name, rid)
        except SessionError as exc:
            self.status.object = f"Not deleted: {exc}"
            return
        self.open_select.options = self._session_options()
        self.open_select.value = (root, name)
        self.open()
        self.status.object = f"Deleted {rid} from session {name}. " + self.status.object

    # ----------------------------------------------------------------- layout
    def layout(self):
        export = pn.Row(
            self.export_design,
            self.export_span,
            self.export_rate,
            self.export_btn,
            sizing_mode="stretch_width",
        )
        # rows that wrap on a narrow window instead of running off its edge, and the robustness
        # and sweep controls folded away until wanted: the results' tabs start higher up
        controls = pn.Column(
            pn.Row(*self.buttons.values(), self.cancel_btn),
            pn.FlexBox(
                self.solve_method,
                self.study_optimal,
                self.tradeoff_ratios,
                flex_wrap="wrap",
                align_items="end",
            ),
            pn.Card(
                self.robustness_row,
                title="Robustness (Monte Carlo) and sweeps",
                collapsed=True,
                sizing_mode="stretch_width",
                css_classes=["distributions-card"],
            ),
            self.progress,
            self.status,
            self.notice,
            self.errors,
            self.stale,
            self.provenance,
            pn.FlexBox(
                self.session_name,
                self.save_btn,
                self.open_select,
                self.open_btn,
                self.runs_select,
                self.delete_run_btn,
                flex_wrap="wrap",
                align_items="end",
            ),
            sizing_mode="stretch_width",
        )
        tables = pn.Column(
            self.table2, self.table1_result, self.tradeoff_pane, sizing_mode="stretch_width"
        )
        self.main_tabs = pn.Tabs(
            ("Tables", tables),
            ("Figures", self.plots),
            ("3D view", self.scene_pane),
            (
                "Time series (rerun)",
                pn.Column(self.rerun_btn, self.rerun_pane, sizing_mode="stretch_width"),
            ),
            (
                "Export forces",
                pn.Column(
                    pn.pane.Markdown(
                        "The forces of the run on show as a drive signal: one steady period "
                        "(the last full "
                        "period, seamless when rate x period is whole, e.g. 14 kHz at 35 Hz) "
                        "or the whole "
                        "run, linearly interpolated at the chosen rate. CLI: `workbench "
                        "export-forces`."
                    ),
                    export,
                    sizing_mode="stretch_width",
                ),
            ),
            # only the active tab is in the page: a hidden 3D or rerun view (WebGL) would
            # keep rendering and take the CPU the server and the worker need
            dynamic=True,
            sizing_mode="stretch_width",
        )
        self.main_tabs.param.watch(self._build_shown, "active")
        main = pn.Column(controls, self.main_tabs, sizing_mode="stretch_width")
        sidebar = pn.Column(
            pn.pane.Markdown("### Design"),
            self.outputs_w,
            self.params,
            pn.pane.Markdown("### Table 1: DSM bounds and weights"),
            self.omega_w,
            self.table1,
        )
        # no web font: the page must work offline (the template would fetch Open Sans from Google)
        return pn.template.FastListTemplate(
            title="Feeder workbench",
            sidebar=[sidebar],
            main=[main],
            sidebar_width=460,
            font_url="",
            # the run's own progress bar says what is being done; the template's spinner, shown
            # while any callback runs (the 200 ms poll too), only kept a browser without a GPU
            # repainting
            busy_indicator=None,
            font='system-ui, "DejaVu Sans", sans-serif',
            design=_offline_design(),
        )


def conveying_tabs(docs, design) -> list:
    """The "Conveying" tab (issue 19): the parts' mean speed along the tray for every design
    on shared axes (the same colour per design as elsewhere), and each node's phase shares
    and largest hop, read from the runs' stored ``conveying`` documents (never recomputed)."""
    docs = [(name, doc["conveying"]) for name, doc, _ in docs if doc.get("conveying")]
    if not docs:
        return []
    spacing = design.beam.length / design.beam.elements
    p = _fig(
        "Conveying speed along the tray (a part at each node, steady periods)",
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
            legend_label=f"{name}: mean {c['mean_speed']:.3g} m/s, spread {c['spread']:.3g} m/s",
        )
        p.scatter(x, v, color=color, size=8)
        for n in nodes:
            d = c["nodes"][f"node{n}"]
            sh = d["shares"]
            rows += (
                f"<tr><td>{name}</td><td>{n}</td><td>{d['speed']:.3g}</td><td>"
                f"{100 * sh['stuck']:.1f}</td>"
                f"<td>{100 * sh['forward']:.1f}</td><td>{100 * sh['backward']:.1f}</td><td>"
                f"{100 * sh['flight']:.1f}</td>"
                f"<td>{1e3 * d['max_flight_height']:.3g}</td></tr>"
            )
    p.legend.location = "top_left"
    c0 = docs[0][1]
    head = (
        f"<p>mu_s {c0['mu_s']:g}, mu_k {c0['mu_k']:g}, inclination {c0['inclination_deg']:g} deg, "
        "restitution "
        f"{c0['restitution']:g}; conveying towards {c0['direction']}; over the last "
        f"{c0['steady_periods']} periods.</p>"
    )
    table = (
        "<table class='t2 conveying-table'><tr><th>design</th><th>node</th><th>speed "
        "[m/s]</th><th>stuck %</th><th>forward %</th>"
        f"<th>back %</th><th>flight %</th><th>max hop [mm]</th></tr>{rows}</table>"
    )
    view = pn.Column(
        pn.pane.Bokeh(p, sizing_mode="stretch_width"),
        pn.pane.HTML(head + table, sizing_mode="stretch_width"),
        css_classes=["conveying-view"],
        sizing_mode="stretch_width",
    )
    return [("Conveying", view)]


def create_app(model_path, sessions_root=USER_SESSIONS, shipped_root=SHIPPED_SESSIONS):
    """A page factory for ``pn.serve``: one DashboardSession per browser session."""

    from panel.io.callbacks import PeriodicCallback

    def page():
        ds = DashboardSession(model_path, sessions_root, shipped_root)
        # the worker's events, 10 times a second: not a "busy" event of the page (that
        # bookkeeping cost more than the poll) and not logged (10 log records a second)
        cb = PeriodicCallback(callback=ds.poll, period=100, background=True, log=False)
        cb.start()
        pn.state.on_session_destroyed(lambda ctx: (cb.stop(), ds.close()))
        return ds.layout()

    return page


class PortInUse(RuntimeError):
    """The server's port is taken; the message says which and how to choose another."""


def check_port(address: str, port: int) -> None:
    """Refuse a port another process listens on, before anything is started or announced."""
    import errno
    import socket

    if not port:
        return
    try:
        infos = socket.getaddrinfo(address, port, type=socket.SOCK_STREAM)
    except OSError:
        return  # an address that does not resolve: the server's own error says so
    family, _, _, _, sockaddr = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds
        try:
            s.bind(sockaddr)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise PortInUse(
                    f"port {port} on {address} is in use (another workbench?); start this one "
                    f"on another port, e.g. --port {port + 1 if port < 65535 else 5007}"
                ) from None
            raise


def serve(
    model_path,
    sessions_root=USER_SESSIONS,
    port=5006,
    address="127.0.0.1",
    show=False,
    password=None,
    shipped_root=SHIPPED_SESSIONS,
):
    """Start the Panel server (binds ``address``, 127.0.0.1 by default); with ``password``
    every page asks for it first (Panel's basic auth, cookies signed with a fresh secret).
    Sessions are saved in ``sessions_root``; the shipped ones (``shipped_root``) are listed
    beside them."""
    import secrets
    import signal
    import socket
    import sys

    check_port(address, port)
    # a terminated server runs its exit handlers (they stop the rerun viewers it started)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    pn.extension(notifications=False)
    start_fork_server()  # the workers' fork server imports the solver while the page loads
    origins = [f"{address}:{port}", f"localhost:{port}", f"127.0.0.1:{port}"]
    auth = {}
    if password is not None:
        from .login import install

        install(password)  # checked as a password (never a file name), failures rate-limited
        auth = {"basic_auth": password, "cookie_secret": secrets.token_urlsafe(32)}
        hosts = {socket.gethostname(), socket.getfqdn()}
        try:
            hosts.update(socket.gethostbyname_ex(socket.gethostname())[2])
        except OSError:
            pass
        origins += [
            f"{h}:{port}" for h in sorted(hosts)
        ]  # the page reached by this machine's name or address
    print(f"feeder workbench at http://{address}:{port}", flush=True)
    pn.serve(
        {"/": create_app(model_path, sessions_root, shipped_root)},
        port=port,
        address=address,
        websocket_origin=origins,
        show=show,
        title="Feeder workbench",
        threaded=False,
        **auth,
    )
