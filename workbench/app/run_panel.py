"""The run panel: every job kind's button and settings, progress, status and cancel, one runner."""

from __future__ import annotations

import re
import time

import panel as pn

from ..runs import METHODS
from ..runs import RUN_KINDS as _KINDS
from .state import _EDITABLE
from .tradeoff_view import ratios

__all__ = ["RunPanel", "RUN_KINDS"]

RUN_KINDS = tuple(k for k, v in _KINDS.items() if v.button)  # a Run button each
LABELS = {"solve": "Solve", "dsm": "DSM", "study": "Study", "tradeoff": "Trade-off"}
# one line, cut with an ellipsis; the whole text while the pointer is on it
STATUS_CSS = (
    ":host p {margin: 4px 0; white-space: nowrap; overflow: hidden; text-overflow: ellipsis;} "
    ":host(:hover) p {white-space: normal;}"
)


def _in_words(exc: Exception) -> str:
    """A controls' parse error without the command line's option names (the page has none)."""
    return re.sub(r"--(vary|tolerance)\b:?\s*", "", str(exc))


class RunPanel:
    """The run buttons of ``state`` on ``runner``; a finished job's record goes to
    ``on_result(kind, record, model_text)`` with the model text it was computed with."""

    def __init__(self, state, runner, on_result):
        self.state, self.runner, self.on_result = state, runner, on_result
        self._submitted = None  # the model text of the running job
        self._last_progress = 0.0  # when the progress was last shown (``poll``)
        self._started = time.monotonic()  # when the running (or last) job was sent
        self.status = pn.pane.Markdown(
            "Ready: the paper's feeder is loaded.",
            css_classes=["run-status"],
            sizing_mode="stretch_width",
            stylesheets=[STATUS_CSS],
        )
        # a refused click's reason: kept until the user's next action (the status line is the
        # running job's, rewritten twice a second)
        self.notice = pn.pane.Alert(
            "", alert_type="warning", visible=False, css_classes=["run-notice"]
        )
        self.progress = pn.indicators.Progress(
            value=0, max=100, width=100, bar_color="primary", active=False, align="center"
        )
        self.buttons = {
            k: pn.widgets.Button(
                label=LABELS.get(k, k.capitalize()),
                color="primary",
                css_classes=[f"run-{k}"],
            )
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
        self._build_distributions()
        state.param.watch(self.refresh_buttons, ["errors"])
        state.param.watch(lambda *_: self.notify(""), list(_EDITABLE))  # an edit is an action
        self.refresh_buttons()

    def say(self, text: str) -> None:
        """Put ``text`` on the status line."""
        self.status.object = text

    def _build_distributions(self):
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
            label="Robustness", color="primary", css_classes=["run-robustness"]
        )
        self.rb_button.on_click(lambda e: self.run_robustness())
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
            label="Sweep", color="primary", css_classes=["run-sweep"]
        )
        self.sw_button.on_click(lambda e: self.run_sweep())
        # every job kind's button follows the one runner (and the fields' validity)
        self.job_buttons = {**self.buttons, "robustness": self.rb_button, "sweep": self.sw_button}

    def sweep_settings(self) -> dict:
        """The sweep's settings from its controls; a bad entry raises ValueError naming it."""
        from ..parsing import CliError, _parse_vary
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
        if self.busy():
            return
        try:
            settings = self.sweep_settings()
        except ValueError as exc:
            self.notify(f"Sweep: {exc}")
            return
        self._submit("sweep", settings)

    def robustness_settings(self) -> dict:
        """The robustness run's settings from its controls; a bad entry raises ValueError naming
        it."""
        from ..parsing import CliError, _parse_tolerances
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
        if self.busy():
            return
        try:
            settings = self.robustness_settings()
        except ValueError as exc:
            self.notify(f"Robustness: {exc}")
            return
        self._submit("robustness", settings)

    def refresh_buttons(self, *_):
        """Run buttons: off while a job runs or a field is bad; Cancel: on only while a job runs."""
        running = self.runner.status == "running"
        for b in self.job_buttons.values():
            b.disabled = running or bool(self.state.errors)
        self.cancel_btn.disabled = not running
        self.cancel_btn.color = "warning" if running else "default"

    def run_settings(self, kind) -> dict | None:
        """The run settings the controls choose: the solve's method, the study's extra method,
        the trade-off's bounds."""
        if kind == "solve" and self.solve_method.value != "causal":
            return {"method": self.solve_method.value}
        if kind == "study" and self.study_optimal.value:
            return {"methods": ["causal", "optimal"]}
        if kind == "tradeoff":
            return {"ratios": ratios(self.tradeoff_ratios.value)}
        return None

    def notify(self, text: str) -> None:
        """Show (or with "" clear) the reason a click was refused."""
        if self.notice.object != text:
            self.notice.object = text
        self.notice.visible = bool(text)

    def busy(self) -> bool:
        """A new click is a new action: the last refusal goes; refused while a job runs."""
        self.notify("")
        if self.runner.status == "running":
            self.notify(
                f"A {self.runner.kind} is running: wait for it to finish or cancel it first."
            )
            return True
        return False

    def _submit(self, kind, settings) -> bool:
        """Send ``kind`` to the worker with the edited design, or say why not."""
        text = self.state.model_text() if self.state.validate() else None
        if not self.state.submit(self.runner, kind, settings):
            self.notify("Fix the fields marked in red first.")
            return False
        self._submitted = text
        pid = self.runner.worker_pid
        self._started = time.monotonic()
        self.status.object = f"{kind} started in the worker process (pid {pid}) ..."
        self.progress.value = 0
        self.refresh_buttons()
        return True

    def run(self, kind):
        """Run ``kind`` (solve, dsm, study, trade-off) in the worker with the controls' settings."""
        if self.busy():
            return
        try:
            settings = self.run_settings(kind)
        except ValueError as exc:
            self.notify(f"Trade-off bounds: {exc}")
            return
        self._submit(kind, settings)

    def cancel(self):
        """Stop the running job (its worker is ended; the next run starts a new one)."""
        self.notify("")
        self.runner.cancel()
        self.status.object = self.runner.message
        self.progress.value = 0
        self.refresh_buttons()

    def poll(self):
        """Show the worker's progress; at a job's end, its result goes to ``on_result``."""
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
            # takes most of a core from the worker
            value = int(100 * frac)
            if self.progress.value != value:
                self.progress.value = value
            text = (
                f"{kind} {now - self._started:.1f} s (worker pid {self.runner.worker_pid}): {msg}"
            )
            if self.status.object != text:
                self.status.object = text
        elif was:
            self.progress.value = 100 if self.runner.status == "done" else 0
            if self.runner.result is not None:
                self.on_result(self.runner.kind, self.runner.result, self._submitted)
            took = time.monotonic() - self._started
            self.status.object = (
                f"{self.runner.kind} {self.runner.status} in {took:.1f} s: {self.runner.message}"
            )
            self.refresh_buttons()
