"""A run's figure tabs (Figs. 3b, 5-10), drawn from its stored series, never recomputed."""

from __future__ import annotations

import numpy as np
import panel as pn

from ..solver import Reference
from .forces_view import forces_view
from .plotting import PALETTE, fig, line, pick
from .poles import pole_view

__all__ = ["series_tabs", "harmonics_plot"]


def series_tabs(docs, arrays, design):
    """The figure tabs of a run, from its stored series (``runs.SERIES_KEYS``), both designs
    on the same axes (original solid, modified dashed), one colour per series.

    Each tab is ``(name, builder)``: ``FigureTabs`` builds a tab's Bokeh figures when it is
    first opened (building all of them would take most of a result's display time)."""
    labels = list(design.labels)
    ys = [lab for lab in labels if lab.startswith("y")]
    phis = [lab for lab in labels if lab.startswith("phi")]
    outputs = list(design.outputs)
    nonimp = [lab for lab in ys if lab not in outputs]
    period = 1.0 / design.reference.frequency_hz
    actuators = [a.name for a in design.actuators]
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
        series = [(name, t, arrays[pre + "f"]) for name, _, pre, t in runs]
        view = forces_view(series, period, title, actuators)
        return pn.Column(pn.pane.HTML(note), view) if note else view

    def errors(group, head, fig_no, y_label):
        p = fig(f"{head}, {title} ({fig_no})", "t [s]", y_label)
        for name, _, pre, t in runs:
            if pre + "errors" not in arrays:
                continue
            elabels = [str(x) for x in arrays[pre + "error_labels"]]
            E = np.asarray(arrays[pre + "errors"], float)
            for i, lab in enumerate(group):
                e = E[:, elabels.index(lab)] * (1.0 if lab.startswith("phi") else 1e3)
                k = pick(len(t), e)
                line(p, t[k], e[k], PALETTE[i % 10], f"e_{lab} {name}", name)
        return pane(p)

    def rms():
        p = fig(f"RMS error histories, {title} (Fig. 10)", "t [s]", "RMS [mm]")
        q = fig(
            f"RMS of the rotations e_phi(t), {title} (Fig. 10)",
            "t [s]",
            "e_phi [deg]",
            height=300,
        )
        for name, _, pre, t in runs:
            if pre + "errors" not in arrays:
                continue
            for j, h in enumerate(("e_yt", "e_yni", "e_eta")):
                v = np.asarray(arrays[pre + h], float) * 1e3
                k = pick(len(t), v)
                line(p, t[k], v[k], PALETTE[j], f"{h} {name}", name)
            v = np.asarray(arrays[pre + "e_phi"], float)
            k = pick(len(t), v)
            line(q, t[k], v[k], PALETTE[3], f"e_phi {name}", name)
        return pane(p, q)

    def cartesian():
        p = fig(f"Tray nodes in the x-y plane, {title} (Fig. 8)", "x [mm]", "y [mm]")
        for name, _, pre, t in runs:
            z = np.asarray(arrays[pre + "z"], float)
            xt = z[:, labels.index("xt")] * 1e3
            k = pick(len(t))
            for i, lab in enumerate(ys):
                y = z[k, labels.index(lab)] * 1e3
                line(p, xt[k], y, PALETTE[i % 10], f"{lab} {name}", name)
        return pane(p)

    def rotations():
        p = fig(f"Nodal rotations, {title} (Fig. 9)", "t [s]", "phi [deg]")
        for name, _, pre, t in runs:
            z = np.asarray(arrays[pre + "z"], float)
            for i, lab in enumerate(phis):
                r = np.degrees(z[:, labels.index(lab)])
                k = pick(len(t), r)
                line(p, t[k], r[k], PALETTE[i % 10], f"{lab} {name}", name)
        return pane(p)

    def method_forces(m, t0):
        series = [
            (which, t0, arrays[f"{m}_{which}_f"])
            for which in ("original", "modified")
            if arrays.get(f"{m}_{which}_f") is not None
        ]
        return forces_view(series, period, f"{m}: original and modified", actuators)

    ylab = "e [mm]" + (" | [deg]" if any("phi" in o for o in outputs) else "")
    tabs = [
        ("Forces (Fig. 5)", forces),
        ("Imposed (Fig. 6)", lambda: errors(outputs, "Imposed errors", "Fig. 6", ylab)),
        (
            "Non-imposed (Fig. 7)",
            lambda: errors(nonimp, "Non-imposed errors", "Fig. 7", "e [mm]"),
        ),
        ("Poles (Fig. 4)", lambda: pole_view(runs, design)),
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


def harmonics_plot(d):
    """The reference's harmonics (Fig. 3b) of design ``d``."""
    ref = Reference(d.reference)
    k = np.arange(1, 16)
    amp = 2 * np.abs(ref.shape_coefficients(15)[1:]) * abs(ref.gains([d.outputs[0]])[0]) * 1e3
    p = fig(
        "Harmonics of the reference (Fig. 3b)",
        "f [Hz]",
        f"amplitude of {d.outputs[0]} [mm]",
        legend=False,
    )
    p.vbar(x=k * ref.frequency_hz, top=amp, width=ref.frequency_hz * 0.6, color=PALETTE[0])
    return pn.pane.Bokeh(p, sizing_mode="stretch_width")
