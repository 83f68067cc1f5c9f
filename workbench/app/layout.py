"""The page's layout: controls above the result tabs, the design in the sidebar, offline theme."""

from __future__ import annotations

import panel as pn

__all__ = ["page_layout"]

_OFFLINE = None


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


def _toolbar(runs):
    """One row: every job's button, Cancel and a toggle of the run settings,
    which stay folded below it until wanted (the plots get the screen)."""
    settings = pn.Column(
        pn.FlexBox(
            runs.solve_method,
            runs.study_optimal,
            runs.tradeoff_ratios,
            flex_wrap="wrap",
            align_items="end",
        ),
        pn.FlexBox(
            runs.rb_samples, runs.rb_tolerances, runs.rb_seed, flex_wrap="wrap", align_items="end"
        ),
        pn.FlexBox(runs.sw_vary, runs.sw_run, flex_wrap="wrap", align_items="end"),
        visible=False,
        sizing_mode="stretch_width",
        css_classes=["run-settings"],
        styles={"border": "1px solid #ddd", "border-radius": "4px"},
    )
    toggle = pn.widgets.Toggle(
        label="Run settings", value=False, css_classes=["run-settings-toggle"], width=120
    )
    toggle.link(settings, value="visible")
    buttons = pn.FlexBox(
        *runs.job_buttons.values(),
        runs.cancel_btn,
        toggle,
        flex_wrap="wrap",
        align_items="center",
        css_classes=["toolbar"],
    )
    return buttons, settings


def page_layout(ds):
    """The page of DashboardSession ``ds``; sets ``ds.main_tabs`` (the figures are built only
    while their tab is open)."""
    runs, results, outputs = ds.run_panel, ds.results, ds.outputs
    buttons, settings = _toolbar(runs)
    # the messages below the status line are shown only while they have something to say
    controls = pn.Column(
        buttons,
        settings,
        pn.Row(runs.progress, runs.status, sizing_mode="stretch_width"),
        runs.notice,
        ds.sidebar.errors,
        results.stale,
        results.provenance,
        sizing_mode="stretch_width",
    )
    tables = pn.Column(
        results.table2, results.table1_result, results.tradeoff_pane, sizing_mode="stretch_width"
    )
    ds.main_tabs = pn.Tabs(
        ("Tables", tables),
        ("Figures", results.figures.plots),
        ("3D view", outputs.scene_pane),
        (
            "Time series (rerun)",
            pn.Column(outputs.rerun_btn, outputs.rerun_pane, sizing_mode="stretch_width"),
        ),
        ("Compare runs", ds.compare.panel()),
        ("Export forces", outputs.export_panel()),
        # only the active tab is in the page: a hidden 3D or rerun view (WebGL) would
        # keep rendering and take the CPU the server and the worker need
        dynamic=True,
        sizing_mode="stretch_width",
    )
    ds.main_tabs.param.watch(results.figures.build_shown, "active")
    main = pn.Column(controls, ds.main_tabs, sizing_mode="stretch_width")
    sidebar = pn.Column(
        pn.pane.Markdown("### Session"),
        ds.session_panel.row(),
        ds.sidebar.panel(ds.editor.panel()),
        sizing_mode="stretch_width",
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
