"""The run on show sent elsewhere: its forces as CSV, its series in rerun, its tray in viser."""

from __future__ import annotations

import io
from pathlib import Path

import panel as pn

from ..drive import forces_csv, resample_forces, stored_forces
from ..runs import RUN_KINDS as _KINDS

__all__ = ["RunOutputs"]


class RunOutputs:
    """The forces export, the rerun viewer and the 3D scene of the latest result on show;
    ``say`` puts a line on the status line."""

    def __init__(self, say):
        self.say = say
        self.latest = None  # (kind, arrays, design) of the result on show
        self.scene = None
        self.viewer = None
        self._tmp = None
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

    def clear(self):
        """Nothing on show to export or record."""
        self.latest = None
        self.rerun_btn.disabled = self.export_btn.disabled = True

    def set_latest(self, kind, arrays, design, names):
        """The result on show: its tray in the 3D view, its designs ``names`` offered for the
        export (the last chosen: the modified design of a study, the design of a solve)."""
        self.show_scene(kind, arrays, design)
        self.latest = (kind, arrays, design)
        self.rerun_btn.disabled = False
        self.export_design.options = list(names)
        self.export_design.value = names[-1]
        self.export_btn.disabled = False
        self._export_name()

    def export_panel(self):
        """The Export tab's column."""
        return pn.Column(
            pn.pane.Markdown(
                "The forces of the run on show as a drive signal: one steady period "
                "(the last full "
                "period, seamless when rate x period is whole, e.g. 14 kHz at 35 Hz) "
                "or the whole "
                "run, linearly interpolated at the chosen rate. CLI: `workbench "
                "export-forces`."
            ),
            pn.Row(
                self.export_design,
                self.export_span,
                self.export_rate,
                self.export_btn,
                sizing_mode="stretch_width",
            ),
            sizing_mode="stretch_width",
        )

    def close(self):
        """Stop the viewers this page started and remove its recordings."""
        if self.scene is not None:
            self.scene.stop()
        if self.viewer is not None:
            self.viewer.stop()
        if self._tmp is not None:
            self._tmp.cleanup()

    def _export_name(self, *_):
        """The download's file name: design, span and rate."""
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
            self.say(f"Forces not exported: {exc}")
            return io.StringIO("")
        self.say(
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
            self.say(f"rerun viewer: {exc}")
            return
        self.rerun_pane.object = (
            f'<p><a href="{url}" target="_blank">open in a new tab</a></p>'
            f'<iframe src="{url}" style="width:100%;height:720px;border:0" title="rerun"></iframe>'
        )
        self.say(f"rerun viewer at {url}")

    def show_scene(self, kind, arrays, design):
        """The deformed tray of the latest result in the session's own viser server."""
        from .scene import TrayScene, run_entries, scene_parts

        entries = run_entries(kind, arrays, design)
        if not entries:
            return
        if self.scene is None:
            self.scene = TrayScene(host="127.0.0.1", port=8080)
        self.scene.show(entries)
        self.scene.show_parts(scene_parts(kind, arrays))  # the conveyed parts
        self.scene_pane.object = (
            f'<iframe src="{self.scene.url}" style="width:100%;height:620px;border:0" '
            'title="3D view of the tray"></iframe>'
        )
