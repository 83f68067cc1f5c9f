"""The design dashboard (Panel): one page of rooms over a DesignState and a TaskRunner.

Each browser session gets a :class:`DashboardSession`: its own state, its own worker process
(closed when the session ends) and these rooms: the sidebar's design editor (``sidebar``),
the run panel (``run_panel``), what is on show (``results``: Tables 1-2, the trade-off, the
figure tabs), the forces export, rerun and 3D views (``outputs``) and the session panel
(``session_panel``), the feeder's own fields with the model file (``editor``) and
two runs side by side (``compare``); ``layout`` puts them on the page.

What the page shows is read from the stored run (``runs.SERIES_KEYS``: the errors and
histories Table 2 was computed from), for the design that run was computed with; an edit
after it marks the results stale.  Numbers carry units, in engineering notation
(``workbench.format``); the two designs share axes, with one colour per series.
"""

from __future__ import annotations

from pathlib import Path

from ..modelfile import load_model
from ..runs import RunRecord
from ..sessions import SHIPPED_SESSIONS, USER_SESSIONS
from .compare_view import ComparePanel
from .design_editor import DesignEditor
from .exports import RunOutputs
from .layout import page_layout
from .results import ResultsView
from .run_panel import RunPanel
from .runner import TaskRunner
from .session_panel import SessionPanel
from .sidebar import Sidebar
from .state import _EDITABLE, DesignState

__all__ = ["DashboardSession", "SHIPPED_SESSIONS", "USER_SESSIONS"]


class DashboardSession:
    """Everything one browser session owns, and the page's actions."""

    def __init__(self, model_path, sessions_root, shipped_root=None):
        self.model_path = Path(model_path)
        self.base = load_model(self.model_path)
        self.state = st = DesignState(self.base)
        self.runner = TaskRunner()
        self.main_tabs = None  # the page's tabs (``layout``); None headless
        self.sidebar = Sidebar(st)
        self.run_panel = RunPanel(st, self.runner, self._finished)
        self.outputs = RunOutputs(self.run_panel.say)
        # the figures are built only while the Figures tab is open (always, headless)
        self.results = ResultsView(
            st, self.outputs, seen=lambda: self.main_tabs is None or self.main_tabs.active == 1
        )
        self.session_panel = SessionPanel(
            st,
            self.results,
            self._load,
            self.run_panel.status,
            self.run_panel.notify,
            sessions_root,
            shipped_root,
        )
        self.editor = DesignEditor(st, self._uploaded)
        self.compare = ComparePanel(self.session_panel.runs)
        self.session_panel.on_runs = self.compare.refresh
        st.param.watch(self.results.mark_stale, list(_EDITABLE))

    # ---------------------------------------------------------------- actions
    def run(self, kind):
        """Run ``kind`` (solve, dsm, study, tradeoff) in the worker."""
        self.run_panel.run(kind)

    def run_robustness(self):
        """The open-loop Monte Carlo of the study's two designs, in the worker."""
        self.run_panel.run_robustness()

    def run_sweep(self):
        """The solve or the study at every point of the sweep's grid, in the worker."""
        self.run_panel.run_sweep()

    def cancel(self):
        """Stop the running job."""
        self.run_panel.cancel()

    def poll(self):
        """The worker's events (the server calls this 10 times a second)."""
        self.run_panel.poll()

    def show(self, kind, record: RunRecord, model_text=None, label=None):
        """Show a run's record (``ResultsView.show``)."""
        self.results.show(kind, record, model_text=model_text, label=label)

    def save(self):
        """Save the page's runs into the named session."""
        self.session_panel.save()

    def open(self):
        """Open the chosen session."""
        self.session_panel.open()

    def delete_run(self):
        """Delete the chosen run of the open session."""
        self.session_panel.delete_run()

    def build_all_figures(self):
        """Build every figure tab now (headless use: exports, tests)."""
        self.results.figures.build_all()

    def layout(self):
        """The page (Panel's offline Fast template)."""
        return page_layout(self)

    def close(self):
        """End the worker and the viewers this page started."""
        self.runner.close()
        self.outputs.close()

    # --------------------------------------------------------------- wiring
    def _finished(self, kind, record, model_text):
        """A job's result: kept until the next save, and shown."""
        label = self.session_panel.add(record, model_text)
        self.results.show(kind, record, model_text=model_text, label=label)

    def _uploaded(self, design, name):
        """A model file from the page: every field from it; the results on show are stale."""
        self._load(design)
        self.results.mark_stale()
        self.run_panel.say(f"Loaded the model {design.name} from {name}.")

    def _load(self, design):
        """Every field from ``design`` (a session opened)."""
        self.state.load(design)
        self.sidebar.sync_widgets()
        self.sidebar.show_errors()
        self.run_panel.refresh_buttons()
