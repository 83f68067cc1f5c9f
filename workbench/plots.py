"""Matplotlib figures the CLI writes (``--plot``): a sweep's metrics against its first axis."""

from __future__ import annotations

import math

from .format import scaled
from .glossary import axis_unit, label, unit


def _values(p, which, m):
    return (p["summary"][which] if which else p["summary"]).get(m, float("nan"))


def plot_sweep(doc, metrics, path, design=None) -> None:
    """The chosen metrics against the first varied name, one curve per value of the others
    (original and modified for a study, in the same colours everywhere); both axes in words
    and units (``glossary``), scaled to an SI prefix."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .atomic import atomic_path

    names = [v["name"] for v in doc["vary"]]
    x_name = names[0]
    study = doc["run"] == "study"
    whiches = ("original", "modified") if study else (None,)
    groups = {}
    for p in doc["points"]:
        key = tuple((n, p["values"][n]) for n in names[1:])
        groups.setdefault(key, []).append(p)
    ok_all = [p for p in doc["points"] if p["success"]]
    xs_all = [p["values"][x_name] for p in doc["points"]]
    x_unit = doc["vary"][0].get("unit", axis_unit(x_name, design))
    x_scale, x_prefixed = scaled(xs_all, x_unit)
    fig, axes = plt.subplots(
        len(metrics), 1, figsize=(6.4, 2.6 * len(metrics)), squeeze=False, sharex=True
    )
    styles = ["-", "--", ":", "-."]
    for ax, m in zip(axes[:, 0], metrics, strict=True):
        ys_all = [_values(p, w, m) for p in ok_all for w in whiches]
        finite = [y for y in ys_all if isinstance(y, (int, float)) and math.isfinite(y)]
        y_scale, _ = scaled(finite, unit(m))
        for gi, (key, pts) in enumerate(groups.items()):
            tag = ", ".join(f"{n}={v:.4g}" for n, v in key)
            ok = [p for p in pts if p["success"]]
            xs = [x_scale * p["values"][x_name] for p in ok]
            series = (
                (("original", "#1f77b4"), ("modified", "#d62728"))
                if study
                else ((None, "#1f77b4"),)
            )  # the dashboard's colours
            for which, colour in series:
                ys = [y_scale * _values(p, which, m) for p in ok]
                lab = " ".join(t for t in (which, tag) if t)
                ax.plot(
                    xs,
                    ys,
                    styles[gi % len(styles)],
                    marker="osD^v"[gi % 5],
                    color=colour,
                    label=lab or None,
                )
        ax.set_ylabel(label(m, finite), fontsize=8)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0] and (study or len(groups) > 1):
            ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel(f"{x_name} [{x_prefixed}]" if x_unit else x_name)
    fig.suptitle(f"sweep of {doc['name']} ({doc['run']})", fontsize=9)
    fig.tight_layout()
    with atomic_path(path, suffix=".tmp.png", what="--plot") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
