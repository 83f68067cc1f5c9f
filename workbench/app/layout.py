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


def page_layout(ds):
    """The page of DashboardSession ``ds``; sets ``ds.main_tabs`` (the figures are built only
    while their tab is open)."""
    runs, results, outputs = ds.run_panel, ds.results, ds.outputs
    # rows that wrap on a narrow window instead of running off its edge, and the robustness
    # and sweep controls folded away until wanted: the results' tabs start higher up
    controls = pn.Column(
        pn.Row(*runs.buttons.values(), runs.cancel_btn),
        pn.FlexBox(
            runs.solve_method,
            runs.study_optimal,
            runs.tradeoff_ratios,
            flex_wrap="wrap",
            align_items="end",
        ),
        pn.Card(
            runs.robustness_row,
            title="Robustness (Monte Carlo) and sweeps",
            collapsed=True,
            sizing_mode="stretch_width",
            css_classes=["distributions-card"],
        ),
        runs.progress,
        runs.status,
        runs.notice,
        ds.sidebar.errors,
        results.stale,
        results.provenance,
        ds.session_panel.row(),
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
        ("Export forces", outputs.export_panel()),
        # only the active tab is in the page: a hidden 3D or rerun view (WebGL) would
        # keep rendering and take the CPU the server and the worker need
        dynamic=True,
        sizing_mode="stretch_width",
    )
    ds.main_tabs.param.watch(results.figures.build_shown, "active")
    main = pn.Column(controls, ds.main_tabs, sizing_mode="stretch_width")
    # no web font: the page must work offline (the template would fetch Open Sans from Google)
    return pn.template.FastListTemplate(
        title="Feeder workbench",
        sidebar=[ds.sidebar.panel()],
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
