"""The design dashboard (Panel): thin views over a DesignState and a TaskRunner.

``create_app(model_path, sessions_root)`` builds one page per browser session, each with its
own state and its own worker process (closed when the session ends).  Views: the design
parameters, Table 1 (bounds and weights, editable), run buttons with progress and cancel,
Table 2 (original against modified), the force histories (Fig. 5), the imposed and
non-imposed tracking errors (Figs. 6, 7), the pole maps (Fig. 4), the Cartesian displacements
(Fig. 8), the nodal rotations (Fig. 9), the RMS histories (Fig. 10), the reference harmonics
(Fig. 3b); sessions are saved and opened from the page.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import panel as pn
import param
from bokeh.plotting import figure

from ..modelfile import load_model, loads_model
from ..sessions import SessionError, append_runs, list_sessions, load_session, session_path
from ..solver import Reference
from ..solver.pipeline import METHODS
from .runner import TaskRunner
from .state import DesignState

__all__ = ["create_app", "serve"]

SCALARS = ["elements", "length", "EI", "rhoA", "alpha", "beta", "frequency_hz", "rise_fraction", "amplitude", "ref_throw_angle_deg",
           "ref_static", "soft_start_periods", "n_harmonics", "red_mode", "sigma", "max_pole", "min_damping", "red_harmonics", "duration", "ts", "integrator", "hold",
           "max_floor_ratio", "force_bound"]
PALETTE = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2"]


def _decimate(n: int, target: int = 2500) -> slice:
    return slice(None, None, max(1, n // target))


def _fig(title, x_label, y_label, height=260):
    return figure(title=title, x_axis_label=x_label, y_axis_label=y_label, height=height, sizing_mode="stretch_width",
                  tools="pan,wheel_zoom,box_zoom,reset,save")


class DashboardSession:
    """Everything one browser session owns."""

    def __init__(self, model_path, sessions_root):
        self.model_path = Path(model_path)
        self.sessions_root = Path(sessions_root)
        self.base = load_model(self.model_path)
        self.state = DesignState(self.base)
        self.runner = TaskRunner()
        self.last = {}  # kind -> (status, message, timings, summary, arrays)
        self.session = None
        self.scene = None
        self.viewer = None
        self.latest = None  # (kind, arrays) of the result on show
        self._tmp = None
        self._build()

    # --------------------------------------------------------------- widgets
    def _build(self):
        st = self.state
        self.params = pn.Param(st, parameters=SCALARS, show_name=False, sizing_mode="stretch_width")
        labels = list(self.base.labels)
        self.outputs_w = pn.widgets.MultiChoice(label="Imposed outputs (Eq. 5)", options=labels, value=list(st.outputs), css_classes=["outputs"])
        self.outputs_w.param.watch(lambda e: setattr(st, "outputs", list(e.new)), "value")
        self.omega_w = pn.widgets.TextInput(label="Omega (one weight per harmonic)", value=", ".join(f"{w:g}" for w in st.omega), css_classes=["omega"])
        self.omega_w.param.watch(self._edit_omega, "value")
        self.table1_inputs = []
        rows = [pn.Row(pn.pane.Markdown("**variable**", width=70), pn.pane.Markdown("**lower**", width=110),
                       pn.pane.Markdown("**upper**", width=110), pn.pane.Markdown("**Lambda**", width=100))]
        for i, v in enumerate(st.dsm_table):
            lo = pn.widgets.FloatInput(value=float(v["lower"]), width=110, css_classes=[f"t1-{v['name']}-lower"], label="")
            hi = pn.widgets.FloatInput(value=float(v["upper"]), width=110, css_classes=[f"t1-{v['name']}-upper"], label="")
            w = pn.widgets.FloatInput(value=float(v["weight"]), width=100, css_classes=[f"t1-{v['name']}-weight"], label="")
            for col, wid in (("lower", lo), ("upper", hi), ("weight", w)):
                wid.param.watch(lambda e, i=i, col=col: self._edit_row(i, col, e.new), "value")
            self.table1_inputs.append((lo, hi, w))
            rows.append(pn.Row(pn.pane.Markdown(v["name"], width=70), lo, hi, w))
        self.table1 = pn.Column(*rows, name="Table 1")
        self.errors = pn.pane.Alert("", alert_type="danger", visible=False, css_classes=["field-errors"])
        self.status = pn.pane.Markdown("Ready: the paper's feeder is loaded.", css_classes=["run-status"])
        self.progress = pn.indicators.Progress(value=0, max=100, sizing_mode="stretch_width", bar_color="primary")
        self.buttons = {k: pn.widgets.Button(label=f"Run {k}", color="primary", css_classes=[f"run-{k}"])
                        for k in ("solve", "dsm", "study", "tradeoff")}
        for k, b in self.buttons.items():
            b.on_click(lambda e, k=k: self.run(k))
        self.solve_method = pn.widgets.Select(label="Solve method", options=list(METHODS), value="causal", css_classes=["solve-method"],
                                              width=160)
        self.study_optimal = pn.widgets.Checkbox(label="Study also with the least-squares forces from rest (optimal)", value=True,
                                                 css_classes=["study-optimal"])
        self.cancel_btn = pn.widgets.Button(label="Cancel", color="warning", css_classes=["run-cancel"])
        self.cancel_btn.on_click(lambda e: self.cancel())
        self.session_name = pn.widgets.TextInput(label="Session name", value="my-study", css_classes=["session-name"])
        self.save_btn = pn.widgets.Button(label="Save session", css_classes=["session-save"])
        self.save_btn.on_click(lambda e: self.save())
        self.open_select = pn.widgets.Select(label="Saved sessions", options=self._session_names(), css_classes=["session-select"])
        self.open_btn = pn.widgets.Button(label="Open session", css_classes=["session-open"])
        self.open_btn.on_click(lambda e: self.open())
        self.table2 = pn.pane.HTML("<p>Run the study to compare the original and the modified design.</p>", css_classes=["table2"],
                                   sizing_mode="stretch_width")
        self.table1_result = pn.pane.HTML("", css_classes=["table1-result"], sizing_mode="stretch_width")
        self.plots = pn.Tabs(("Harmonics (Fig. 3b)", self._harmonics_plot()), dynamic=False, sizing_mode="stretch_width")
        self.rerun_btn = pn.widgets.Button(label="Open the time series in rerun", css_classes=["rerun-open"], disabled=True)
        self.rerun_btn.on_click(lambda e: self.open_rerun())
        self.rerun_pane = pn.pane.HTML("<p>Run a solve or a study, then open its forces and errors in rerun's viewer.</p>",
                                       css_classes=["rerun-frame"], sizing_mode="stretch_width", height=660)
        self.scene_pane = pn.pane.HTML("<p>The 3D view appears after a solve or a study.</p>", css_classes=["scene-frame"],
                                       sizing_mode="stretch_width", height=620)
        st.param.watch(self._show_errors, ["errors"])
        self._show_errors()
        self._build_robustness()

    def _build_robustness(self):
        """The robustness run's controls: samples, tolerances (``NAME=PCT, ...``), seed."""
        self.distributed_settings = {}  # kind -> the settings of the last robustness / sweep submitted
        self.rb_samples = pn.widgets.IntInput(label="Samples", value=200, start=1, width=100, css_classes=["rb-samples"])
        self.rb_tolerances = pn.widgets.TextInput(label="Tolerances (NAME=PCT, ...)", value="stiffness=5%", css_classes=["rb-tolerances"],
                                                  width=360, description="a parameter (kx, ka2, ma1, EI, ...) or a group (stiffness, "
                                                                         "mass, damping) = percent: the standard deviation of a normal")
        self.rb_seed = pn.widgets.IntInput(label="Seed", value=0, width=90, css_classes=["rb-seed"])
        self.rb_button = pn.widgets.Button(label="Run robustness", color="primary", css_classes=["run-robustness"])
        self.rb_button.on_click(lambda e: self.run_robustness())
        self.robustness_row = pn.Row(self.rb_button, self.rb_samples, self.rb_tolerances, self.rb_seed)
        self.sw_vary = pn.widgets.TextInput(label="Sweep (NAME=LO:HI:N, ...)", value="frequency=30:40:3", css_classes=["sw-vary"], width=360,
                                            description="a setting (frequency, amplitude, section.field) or a physical parameter "
                                                        "(kx, ka2, EI, ...: absolute values); several make a grid")
        self.sw_run = pn.widgets.Select(label="Sweep runs", options=["solve", "study"], value="solve", css_classes=["sw-run"], width=120)
        self.sw_button = pn.widgets.Button(label="Run sweep", color="primary", css_classes=["run-sweep"])
        self.sw_button.on_click(lambda e: self.run_sweep())
        self.robustness_row = pn.Column(self.robustness_row, pn.Row(self.sw_button, self.sw_vary, self.sw_run))

    def sweep_settings(self) -> dict:
        """The sweep's settings from its controls; a bad entry raises ValueError naming it."""
        from ..cli import CliError, _parse_vary
        from ..solver.robustness import SweepProblem, sweep_grid

        try:
            vary = _parse_vary([t for t in self.sw_vary.value.replace(";", ",").split(",") if t.strip()])
        except CliError as exc:
            raise ValueError(str(exc)) from None
        problem = SweepProblem(design=self.state.to_design(), points=tuple(sweep_grid(vary)), run=self.sw_run.value,
                               method=self.solve_method.value)
        for i in range(len(problem.points)):
            problem.design_at(i)  # every point checked before the worker starts
        return {"vary": [list(v) for v in vary], "run": self.sw_run.value, "method": self.solve_method.value}

    def run_sweep(self):
        """The solve (with the chosen method) or the study at every point of the grid, in the worker."""
        try:
            settings = self.sweep_settings()
        except ValueError as exc:
            self.status.object = f"Sweep: {exc}"
            return
        if not self.state.submit(self.runner, "sweep", settings):
            self.status.object = "Fix the fields marked in red first."
            return
        self.distributed_settings["sweep"] = settings
        self.status.object = "Running the sweep in the worker process ..."
        self.progress.value = 0

    def robustness_settings(self) -> dict:
        """The robustness run's settings from its controls; a bad entry raises ValueError naming it."""
        from ..cli import CliError, _parse_tolerances
        from ..solver.robustness import expand_tolerances

        try:
            tol = _parse_tolerances([t for t in self.rb_tolerances.value.replace(";", ",").split(",") if t.strip()])
        except CliError as exc:
            raise ValueError(str(exc)) from None
        expand_tolerances([self.state.to_design()], tol)  # DesignError (a ValueError) names the field
        return {"samples": int(self.rb_samples.value), "tolerances": tol, "seed": int(self.rb_seed.value), "distribution": "normal",
                "designs": ["original", "modified"]}

    def run_robustness(self):
        """The open-loop Monte Carlo of the study's two designs, in the worker (progress per batch)."""
        try:
            settings = self.robustness_settings()
        except ValueError as exc:
            self.status.object = f"Robustness: {exc}"
            return
        if not self.state.submit(self.runner, "robustness", settings):
            self.status.object = "Fix the fields marked in red first."
            return
        self.distributed_settings["robustness"] = settings  # kept with the run when the session is saved (replay needs them)
        self.status.object = "Running robustness in the worker process ..."
        self.progress.value = 0

    def _session_names(self):
        return [r["name"] for r in list_sessions(self.sessions_root) if r.get("ok")]

    def _edit_omega(self, event):
        try:
            values = [float(x) for x in event.new.replace(";", ",").split(",") if x.strip()]
        except ValueError:
            with param.parameterized.edit_constant(self.state):
                self.state.param.update(errors={**self.state.errors, "dsm.omega": f"not a list of numbers: {event.new!r}"}, valid=False)
            return
        self.state.omega = values

    def _edit_row(self, i, col, value):
        rows = [dict(r) for r in self.state.dsm_table]
        rows[i][col] = value
        self.state.dsm_table = rows

    def _show_errors(self, *_):
        errs = self.state.errors
        self.errors.object = "<br>".join(f"<b>{k}</b>: {v}" for k, v in errs.items())
        self.errors.visible = bool(errs)
        for b in self.buttons.values():
            b.disabled = bool(errs)
        for v, (lo, hi, w) in zip(self.state.dsm_table, self.table1_inputs, strict=False):
            for col, wid in (("lower", lo), ("upper", hi), ("weight", w)):
                bad = f"dsm.variables.{v['name']}.{col}" in errs
                wid.styles = {"outline": "2px solid #d62728"} if bad else {}

    # ------------------------------------------------------------------- runs
    def run_settings(self, kind) -> dict | None:
        """The run settings the controls choose: the solve's method, the study's extra method."""
        if kind == "solve" and self.solve_method.value != "causal":
            return {"method": self.solve_method.value}
        if kind == "study" and self.study_optimal.value:
            return {"methods": ["causal", "optimal"]}
        return None

    def run(self, kind):
        if not self.state.submit(self.runner, kind, self.run_settings(kind)):
            self.status.object = "Fix the fields marked in red first."
            return
        self.status.object = f"Running {kind} in the worker process ..."
        self.progress.value = 0

    def cancel(self):
        self.runner.cancel()
        self.status.object = self.runner.message

    def poll(self):
        was = self.runner.status == "running"
        running = self.runner.poll()
        if running:
            self.progress.value = int(100 * self.runner.progress)
            self.status.object = f"{self.runner.kind}: {self.runner.message}"
        elif was:
            self.progress.value = 100 if self.runner.status == "done" else 0
            if self.runner.result is not None:
                self.last[self.runner.kind] = self.runner.result
                self.show(self.runner.kind, self.runner.result)
            self.status.object = f"{self.runner.kind} {self.runner.status}: {self.runner.message.splitlines()[0][:300]}"

    # ------------------------------------------------------------------ views
    def show(self, kind, record):
        status, message, timings, summary, arrays = record
        tabs = [("Harmonics (Fig. 3b)", self._harmonics_plot())]
        if kind == "study" and summary.get("table2"):
            html = self._table2_html(summary["table2"])
            if summary.get("optimal_table2"):
                html += ("<h4 class='t2-optimal'>Table 2 with the least-squares forces from rest (optimal, at the NMP floor)</h4>"
                         f"<p>{summary['optimal_original'].get('message', '')}</p>" + self._table2_html(summary["optimal_table2"]))
            self.table2.object = html
            self.table1_result.object = self._table1_html(summary["parameters"])
            docs = [("original", summary["original"], "original_"), ("modified", summary["modified"], "modified_")]
        elif kind == "solve" and "errors" in summary:
            docs = [("design", summary, "")]
            self.table2.object = self._solve_html(summary)
        elif kind == "dsm":
            self.table1_result.object = self._table1_html(summary["parameters"])
            docs = []
        elif kind == "tradeoff" and summary.get("tradeoff"):
            self.table2.object = self._tradeoff_html(summary["tradeoff"])
            docs = []
        elif kind in ("robustness", "sweep"):  # stored distributions and curves, beside the figures on show
            from .distributions import robustness_tabs, sweep_tabs

            extra = robustness_tabs(summary, arrays) if kind == "robustness" else sweep_tabs(summary)
            keep = [(name, obj) for name, obj in zip(self.plots._names, self.plots.objects, strict=False)
                    if name not in {n for n, _ in extra}]
            self.plots[:] = extra + keep
            return
        else:
            docs = []
        if docs:
            tabs = self._series_tabs(docs, arrays) + tabs
            tabs += conveying_tabs(docs, self.state.to_design() if self.state.valid else self.base)  # issue 19
            self._show_scene(kind, arrays)
            self.latest = (kind, arrays)
            self.rerun_btn.disabled = False
        self.plots[:] = tabs

    def open_rerun(self):
        """Record the latest result and serve it with a local rerun web viewer (127.0.0.1)."""
        import tempfile
        from types import SimpleNamespace

        from .recording import run_series, write_recording
        from .rerun_viewer import RerunViewer

        if self.latest is None:
            return
        kind, arrays = self.latest
        if self._tmp is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="feeder-rerun-")
        series = run_series(SimpleNamespace(kind=kind, arrays=arrays), self.state.to_design())
        path = write_recording(Path(self._tmp.name) / f"{kind}.rrd", series)
        if self.viewer is None:
            self.viewer = RerunViewer()
        try:
            url = self.viewer.start(path)
        except (RuntimeError, TimeoutError, OSError) as exc:
            self.status.object = f"rerun viewer: {exc}"
            return
        self.rerun_pane.object = (f'<p><a href="{url}" target="_blank">open in a new tab</a></p>'
                                  f'<iframe src="{url}" style="width:100%;height:620px;border:0" title="rerun"></iframe>')
        self.status.object = f"rerun viewer at {url}"

    def _show_scene(self, kind, arrays):
        """The deformed tray of the latest result in the session's own viser server."""
        from .scene import TrayScene, run_entries, scene_parts

        entries = run_entries(kind, arrays, self.state.to_design())
        if not entries:
            return
        if self.scene is None:
            self.scene = TrayScene(host="127.0.0.1", port=8080)
        self.scene.show(entries)
        self.scene.show_parts(scene_parts(kind, arrays))  # issue 19: the conveyed parts
        self.scene_pane.object = (f'<iframe src="{self.scene.url}" style="width:100%;height:600px;border:0" '
                                  'title="3D view of the tray"></iframe>')

    def close(self):
        self.runner.close()
        if self.scene is not None:
            self.scene.stop()
        if self.viewer is not None:
            self.viewer.stop()
        if self._tmp is not None:
            self._tmp.cleanup()

    def _table2_html(self, rows):
        def g(x):
            return "-" if x is None else f"{x:.3g}"
        body = "".join(
            f"<tr><td>{r['label']}</td><td>{g(r['original'])}</td><td>{g(r['modified'])}</td><td>{'-' if r['variation_pct'] is None else format(r['variation_pct'], '+.1f')}</td>"
            f"<td>{g(r['paper_original'])}</td><td>{g(r['paper_modified'])}</td></tr>" for r in rows)
        return ("<table class='t2'><tr><th>Table 2</th><th>original</th><th>modified</th><th>var. %</th><th>paper orig.</th>"
                f"<th>paper mod.</th></tr>{body}</table>")

    def _solve_html(self, doc):
        """One run's figures: errors per coordinate, the Fig. 10 maxima, forces, the NMP floor."""
        outs = set(doc["outputs"])
        body = "".join(f"<tr><td>{lab}{' (imposed)' if lab in outs else ''}</td><td>{v['rms']:.3g}</td><td>{v['max']:.3g}</td></tr>"
                       for lab, v in doc["errors"].items())
        body += "".join(f"<tr><td>{k.replace('_', ' ')}</td><td></td><td>{v:.3g}</td></tr>" for k, v in doc["summary"].items())
        body += "".join(f"<tr><td>{f} [N]</td><td>{v['rms']:.3g}</td><td>{v['max']:.3g}</td></tr>" for f, v in doc["forces"].items())
        floor = doc.get("nmp_floor")
        note = ""
        if floor and floor["zeros"]:
            note = (f"<p class='floor'>non-minimum-phase floor: e_eta RMS &ge; {floor['rms']:.3g} m for any causal forces from rest "
                    f"(RHP zero {floor['zeros'][0][0]:.4g} 1/s, alignment {floor['alignment'][0]:.3g}); this run {floor['achieved_rms']:.3g} m</p>")
        return (f"<table class='t2'><tr><th>{doc.get('method', 'causal')} solve</th><th>RMS</th><th>MAX</th></tr>{body}</table>{note}")

    def _tradeoff_html(self, rows):
        """Uniformity against imposed error, one row per bound on the modified design's NMP floor."""
        keys = ("max_e_yt", "max_e_yni", "max_e_phi", "last_max_e_yt", "last_max_e_yni", "last_max_e_phi")
        head = ("<tr><th>floor bound</th><th>floor</th><th>e_yt %</th><th>e_yni %</th><th>e_phi %</th><th>e_yt % (last period)</th>"
                "<th>e_yni % (last)</th><th>e_phi % (last)</th><th>imposed error RMS [m]</th></tr>")
        body = ""
        for r in rows:
            bound = "none" if r["max_floor_ratio"] is None else f"x{r['max_floor_ratio']:g}"
            if not r["success"]:
                body += f"<tr><td>{bound}</td><td colspan='8'>failed: {r.get('message', '')}</td></tr>"
                continue
            v = r["variation_pct"]
            imp = ", ".join(f"{o} {e:.3g}" for o, e in r["imposed_rms"].items())
            body += (f"<tr><td>{bound}</td><td>x{r['floor_ratio']:.2f}</td>" + "".join(f"<td>{v[k]:+.1f}</td>" for k in keys)
                     + f"<td>{imp}</td></tr>")
        return ("<p>Trade-off: the study for each bound on the modified design's non-minimum-phase floor "
                "(variations against the original design).</p>" f"<table class='t2 tradeoff'>{head}{body}</table>")

    def _table1_html(self, params):
        body = "".join(f"<tr><td>{n}</td><td>{r['original']:.4g}</td><td>[{r['lower']:.4g}; {r['upper']:.4g}]</td><td>{r['modified']:.4g}</td>"
                       f"<td>{'-' if r['paper_modified'] is None else format(r['paper_modified'], '.4g')}</td></tr>" for n, r in params.items())
        return ("<table class='t1'><tr><th>Table 1</th><th>original</th><th>bounds</th><th>modified</th><th>paper</th></tr>"
                f"{body}</table>")

    def _series_tabs(self, docs, arrays):
        figs = {k: [] for k in ("forces", "imposed", "nonimposed", "poles", "cartesian", "rotations", "rms")}
        design = self.state.to_design()
        labels = list(design.labels)
        ref = Reference(design.reference)
        for name, doc, prefix in docs:
            t = arrays.get(prefix + "t")
            if t is None:
                continue
            sl = _decimate(len(t))
            tt = t[sl]
            f = arrays[prefix + "f"][sl]
            z = arrays[prefix + "z"][sl].astype(float)
            p = _fig(f"Forces ({name})", "t [s]", "f [N]")
            for i in range(f.shape[1]):
                p.line(tt, f[:, i], color=PALETTE[i], legend_label=f"f{i + 1}")
            figs["forces"].append(p)
            for key, group, title in (("imposed", list(design.outputs), "Imposed errors"),
                                      ("nonimposed", [lab for lab in labels if lab.startswith("y") and lab not in design.outputs], "Non-imposed errors")):
                p = _fig(f"{title} ({name})", "t [s]", "e [m]")
                des, _, _ = ref.desired(group, tt)
                for i, lab in enumerate(group):
                    p.line(tt, des[i] - z[:, labels.index(lab)], color=PALETTE[i % 7], legend_label=f"e_{lab}")
                figs[key].append(p)
            pp = _fig(f"Poles of the internal dynamics ({name})", "Re [1/s]", "Im [rad/s]")
            idyn = doc.get("internal_dynamics", {})
            for key, color, mark in (("exact_poles", "#d62728", "x"), ("stabilized_poles", "#1f77b4", "circle")):
                pts = np.array(idyn.get(key, []), float).reshape(-1, 2)
                pts = pts[np.abs(pts[:, 0]) < 2000] if pts.size else pts
                if pts.size:
                    pp.scatter(pts[:, 0], pts[:, 1], marker=mark, size=9, color=color, legend_label=key.replace("_", " "))
            figs["poles"].append(pp)
            pc = _fig(f"Cartesian displacements of the tray nodes ({name})", "x [mm]", "y [mm]")
            xt = z[:, labels.index("xt")] * 1e3
            for i, lab in enumerate([lab for lab in labels if lab.startswith("y")]):
                pc.line(xt, z[:, labels.index(lab)] * 1e3, color=PALETTE[i % 7], legend_label=lab)
            figs["cartesian"].append(pc)
            pr = _fig(f"Nodal rotations ({name})", "t [s]", "phi [deg]")
            for i, lab in enumerate([lab for lab in labels if lab.startswith("phi")]):
                pr.line(tt, np.degrees(z[:, labels.index(lab)]), color=PALETTE[i % 7], legend_label=lab)
            figs["rotations"].append(pr)
            pm = _fig(f"RMS error histories ({name})", "t [s]", "RMS [m | deg]")
            ys = [lab for lab in labels if lab.startswith("y")]
            dy, _, _ = ref.desired(ys, tt)
            ey = dy.T - z[:, [labels.index(lab) for lab in ys]]
            imp = [ys.index(o) for o in design.outputs if o in ys]
            ni = [i for i in range(len(ys)) if ys[i] not in design.outputs]
            phis = [labels.index(lab) for lab in labels if lab.startswith("phi")]
            ephi = np.sqrt(np.mean(np.degrees(z[:, phis]) ** 2, axis=1))
            for j, (lab, val) in enumerate((("e_yt [m]", np.sqrt(np.mean(ey**2, axis=1))), ("e_yni [m]", np.sqrt(np.mean(ey[:, ni] ** 2, axis=1))),
                                            ("e_eta (vertical) [m]", np.sqrt(np.mean(ey[:, imp] ** 2, axis=1))), ("e_phi [deg] / 100", ephi / 100))):
                pm.line(tt, val, color=PALETTE[j], legend_label=lab)
            figs["rms"].append(pm)
        tabs = []
        t0 = arrays.get(docs[0][2] + "t") if docs else None
        for m in [k[: -len("_original_f")] for k in arrays if k.endswith("_original_f")]:
            if t0 is None:
                break
            sl = _decimate(len(t0))
            row = []
            for which in ("original", "modified"):
                f = arrays.get(f"{m}_{which}_f")
                if f is None or len(f) != len(t0):
                    continue
                p = _fig(f"Forces, {m} ({which})", "t [s]", "f [N]")
                for i in range(f.shape[1]):
                    p.line(t0[sl], f[sl][:, i], color=PALETTE[i], legend_label=f"f{i + 1}")
                row.append(pn.pane.Bokeh(p, sizing_mode="stretch_width"))
            if row:
                tabs.append((f"Forces, {m}", pn.Row(*row, sizing_mode="stretch_width")))
        names = {"forces": "Forces (Fig. 5)", "imposed": "Imposed (Fig. 6)", "nonimposed": "Non-imposed (Fig. 7)", "poles": "Poles (Fig. 4)",
                 "cartesian": "Tray nodes (Fig. 8)", "rotations": "Rotations (Fig. 9)", "rms": "RMS (Fig. 10)"}
        return [(names[k], pn.Row(*[pn.pane.Bokeh(p, sizing_mode="stretch_width") for p in v], sizing_mode="stretch_width"))
                for k, v in figs.items() if v] + tabs

    def _harmonics_plot(self):
        d = self.state.to_design() if self.state.valid else self.base
        ref = Reference(d.reference)
        k = np.arange(1, 16)
        amp = 2 * np.abs(ref.shape_coefficients(15)[1:]) * abs(ref.gains([d.outputs[0]])[0]) * 1e3
        p = _fig("Harmonics of the reference (Fig. 3b)", "f [Hz]", f"amplitude of {d.outputs[0]} [mm]")
        p.vbar(x=k * ref.frequency_hz, top=amp, width=ref.frequency_hz * 0.6, color=PALETTE[0])
        return pn.pane.Bokeh(p, sizing_mode="stretch_width")

    # --------------------------------------------------------------- sessions
    def save(self):
        name = self.session_name.value.strip()
        try:
            path = session_path(self.sessions_root, name)
            text = self.state.model_text()
            # under the session's lock: re-read, append, save; the runs stay here until saved
            _, sess = append_runs(self.sessions_root, name, text, "dashboard",
                                  [(kind, self.distributed_settings.get(kind, {}) if kind in ("robustness", "sweep") else {}, rec)
                                   for kind, rec in self.last.items()])
            self.last = {}
            from .recording import record_session

            record_session(path)  # the .rrd beside the session (regenerable output)
        except SessionError as exc:
            self.status.object = f"Not saved: {exc}"
            return
        self.open_select.options = self._session_names()
        self.status.object = f"Saved session {name} (revision {sess.revision}, {len(sess.runs)} run(s))."

    def open(self):
        name = self.open_select.value
        try:
            sess = load_session(session_path(self.sessions_root, name))
            design = loads_model(sess.model_text, f"session {name}")
        except (SessionError, ValueError) as exc:
            self.status.object = f"Cannot open: {exc}"
            return
        self.state.load(design)
        for run in sess.runs:
            self.show(run.kind, (run.status, run.message, run.timings, run.summary, run.arrays))
        self.session_name.value = name
        self.status.object = f"Opened session {name}: {len(sess.runs)} run(s), revision {sess.revision}."

    # ----------------------------------------------------------------- layout
    def layout(self):
        controls = pn.Column(pn.Row(*self.buttons.values(), self.cancel_btn), pn.Row(self.solve_method, self.study_optimal), self.progress, self.status, self.errors,
                             pn.Row(self.session_name, self.save_btn), pn.Row(self.open_select, self.open_btn), sizing_mode="stretch_width")
        controls.insert(2, self.robustness_row)
        main = pn.Column(controls, pn.Tabs(("Tables", pn.Row(self.table2, self.table1_result, sizing_mode="stretch_width")),
                                           ("Figures", self.plots), ("3D view", self.scene_pane),
                                           ("Time series (rerun)", pn.Column(self.rerun_btn, self.rerun_pane, sizing_mode="stretch_width")),
                                           # only the active tab is in the page: a hidden 3D or rerun view (WebGL) would
                                           # keep rendering and take the CPU the server and the worker need
                                           dynamic=True, sizing_mode="stretch_width"), sizing_mode="stretch_width")
        sidebar = pn.Column(pn.pane.Markdown("### Design"), self.outputs_w, self.params, pn.pane.Markdown("### Table 1: DSM bounds and weights"),
                            self.omega_w, self.table1)
        return pn.template.FastListTemplate(title="Feeder workbench", sidebar=[sidebar], main=[main], sidebar_width=430)


def conveying_tabs(docs, design) -> list:
    """The "Conveying" tab (issue 19): the parts' mean speed along the tray for every design
    on shared axes (the same colour per design as elsewhere), and each node's phase shares
    and largest hop, read from the runs' stored ``conveying`` documents (never recomputed)."""
    docs = [(name, doc["conveying"]) for name, doc, _ in docs if doc.get("conveying")]
    if not docs:
        return []
    spacing = design.beam.length / design.beam.elements
    p = _fig("Conveying speed along the tray (a part at each node, steady periods)", "position along the tray [m]", "mean speed [m/s]",
             height=320)
    rows = ""
    for j, (name, c) in enumerate(docs):
        nodes = [int(k[len("node"):]) for k in c["nodes"]]
        x = [(n - 1) * spacing for n in nodes]
        v = [c["nodes"][f"node{n}"]["speed"] for n in nodes]
        color = PALETTE[j % len(PALETTE)]
        p.line(x, v, color=color, line_width=2, legend_label=f"{name}: mean {c['mean_speed']:.3g} m/s, spread {c['spread']:.3g} m/s")
        p.scatter(x, v, color=color, size=8)
        for n in nodes:
            d = c["nodes"][f"node{n}"]
            sh = d["shares"]
            rows += (f"<tr><td>{name}</td><td>{n}</td><td>{d['speed']:.3g}</td><td>{100 * sh['stuck']:.1f}</td>"
                     f"<td>{100 * sh['forward']:.1f}</td><td>{100 * sh['backward']:.1f}</td><td>{100 * sh['flight']:.1f}</td>"
                     f"<td>{1e3 * d['max_flight_height']:.3g}</td></tr>")
    p.legend.location = "top_left"
    c0 = docs[0][1]
    head = (f"<p>mu_s {c0['mu_s']:g}, mu_k {c0['mu_k']:g}, inclination {c0['inclination_deg']:g} deg, restitution "
            f"{c0['restitution']:g}; conveying towards {c0['direction']}; over the last {c0['steady_periods']} periods.</p>")
    table = ("<table class='t2 conveying-table'><tr><th>design</th><th>node</th><th>speed [m/s]</th><th>stuck %</th><th>forward %</th>"
             f"<th>back %</th><th>flight %</th><th>max hop [mm]</th></tr>{rows}</table>")
    view = pn.Column(pn.pane.Bokeh(p, sizing_mode="stretch_width"), pn.pane.HTML(head + table, sizing_mode="stretch_width"),
                     css_classes=["conveying-view"], sizing_mode="stretch_width")
    return [("Conveying", view)]


def create_app(model_path, sessions_root="sessions"):
    """A page factory for ``pn.serve``: one DashboardSession per browser session."""

    def page():
        ds = DashboardSession(model_path, sessions_root)
        cb = pn.state.add_periodic_callback(ds.poll, period=200)
        pn.state.on_session_destroyed(lambda ctx: (cb.stop(), ds.close()))
        return ds.layout()

    return page


def serve(model_path, sessions_root="sessions", port=5006, address="127.0.0.1", show=False, password=None):
    """Start the Panel server (binds ``address``, 127.0.0.1 by default); with ``password``
    every page asks for it first (Panel's basic auth, cookies signed with a fresh secret)."""
    import secrets
    import signal
    import socket
    import sys

    # a terminated server runs its exit handlers (they stop the rerun viewers it started)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    pn.extension(notifications=False)
    origins = [f"{address}:{port}", f"localhost:{port}", f"127.0.0.1:{port}"]
    auth = {}
    if password is not None:
        auth = {"basic_auth": password, "cookie_secret": secrets.token_urlsafe(32)}
        hosts = {socket.gethostname(), socket.getfqdn()}
        try:
            hosts.update(socket.gethostbyname_ex(socket.gethostname())[2])
        except OSError:
            pass
        origins += [f"{h}:{port}" for h in sorted(hosts)]  # the page reached by this machine's name or address
    print(f"feeder workbench at http://{address}:{port}", flush=True)
    pn.serve({"/": create_app(model_path, sessions_root)}, port=port, address=address, websocket_origin=origins, show=show,
             title="Feeder workbench", threaded=False, **auth)
