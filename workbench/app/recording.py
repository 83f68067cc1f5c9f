"""Rerun recordings of a run: forces, imposed and non-imposed errors, nodal displacements.

Every series goes in with one ``send_columns`` call on a ``duration`` timeline ("time", in
simulated seconds); the layout is an explicit blueprint of few, tall panels: one tab per
group of series (:data:`GROUPS`), each tab the designs side by side, every panel named in
words with its unit.  Each group is written in one SI prefix for all designs
(``format.scaled``: forces in kN, errors in µm or mm, as their size asks).
Recordings are outputs that can be regenerated from a session, never its source of truth:
``sessions/NAME/recordings/<run>.rrd``.  ``read_recording`` reads a file back with rerun's own
reader (``rerun.chunk.RrdReader``) into numpy arrays.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..format import scaled
from ..runs import RUN_KINDS

__all__ = [
    "GROUPS",
    "conveying_series",
    "group_units",
    "read_recording",
    "record_session",
    "run_series",
    "write_recording",
]

TIMELINE = "time"


# one colour per series name (f1, y2, e_eta, ...), the same in every design's panels
COLORS = [
    (31, 119, 180),
    (214, 39, 40),
    (44, 160, 44),
    (148, 103, 189),
    (255, 127, 14),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
]
ROOTS = ("original", "modified", "design")  # columns left to right


#: entity group -> (words, SI unit), in the order of the blueprint's tabs
GROUPS = {
    "forces": ("actuator forces", "N"),
    "errors/imposed": ("imposed errors", "m"),
    "errors/imposed_rotations": ("imposed rotation errors", "deg"),
    "errors/non_imposed": ("non-imposed errors", "m"),
    "rms_histories": ("RMS error histories (Fig. 10)", "m"),
    "displacements": ("tray displacements", "m"),
    "parts/position": ("parts, position along the tray", "m"),
    "parts/height": ("parts, height above the tray", "m"),
}


def group_of(entity: str) -> str:
    """``"modified/errors/imposed/y2"`` -> ``"errors/imposed"`` ("" for ``"root/leaf"``)."""
    return "/".join(entity.split("/")[1:-1])


def run_series(run, design) -> dict:
    """Entity path -> (t [s], values [N, m, deg]) for a solve or study run, read from its
    stored series (``runs.SERIES_KEYS``: the errors and histories Table 2 was computed from,
    never recomputed here).  A run stored before the series schema has no errors: only its
    forces and motion."""
    labels = list(design.labels)
    out = {}
    for root, pre in RUN_KINDS[run.kind].design_names().items():
        if pre + "t" not in run.arrays:
            continue
        t = np.asarray(run.arrays[pre + "t"], float)
        f = np.asarray(run.arrays[pre + "f"], float)
        z = np.asarray(run.arrays[pre + "z"], float)
        for i in range(f.shape[1]):
            out[f"{root}/forces/f{i + 1}"] = (t, f[:, i])
        if pre + "errors" in run.arrays:
            elabels = [str(x) for x in run.arrays[pre + "error_labels"]]
            E = np.asarray(run.arrays[pre + "errors"], float)
            ys = [lab for lab in labels if lab.startswith("y")]
            group = list(design.outputs) + [lab for lab in ys if lab not in design.outputs]
            for lab in group:
                if lab in elabels:
                    kind = "imposed" if lab in design.outputs else "non_imposed"
                    kind += "_rotations" if lab.startswith("phi") else ""
                    out[f"{root}/errors/{kind}/{lab}"] = (t, E[:, elabels.index(lab)])
            for k in ("e_eta", "e_yni", "e_yt"):
                if pre + k in run.arrays:
                    out[f"{root}/rms_histories/{k}"] = (t, np.asarray(run.arrays[pre + k], float))
        for lab in labels:
            if lab.startswith("y") or lab == "xt":
                out[f"{root}/displacements/{lab}"] = (t, z[:, labels.index(lab)])
    out.update(conveying_series(run, design))  # the parts
    return out


def group_units(series: dict) -> dict:
    """Group -> (factor, prefixed unit): one prefix per group of :data:`GROUPS` over every
    design's series (other groups: factor 1, no unit)."""
    peaks: dict = {}
    for entity, (_, v) in series.items():
        g = group_of(entity)
        peaks.setdefault(g, []).append(float(np.max(np.abs(v))) if np.size(v) else 0.0)
    return {g: scaled(p, GROUPS.get(g, ("", ""))[1]) for g, p in peaks.items()}


def conveying_series(run, design) -> dict:
    """The parts on the tray, from the run's ``*conveying_*`` arrays: per node the
    part's position along the tray, x = node position + x_t + travel (the travel along the
    conveying direction), and its height above the surface [m]."""
    out = {}
    for root, pre in RUN_KINDS[run.kind].design_names().items():
        if pre + "conveying_t" not in run.arrays or pre + "t" not in run.arrays:
            continue
        t = np.asarray(run.arrays[pre + "conveying_t"], float)
        u = np.asarray(run.arrays[pre + "conveying_u"], float)
        w = np.asarray(run.arrays[pre + "conveying_w"], float)
        d = float(np.asarray(run.arrays[pre + "conveying_direction"]).ravel()[0])
        xt = np.interp(
            t,
            np.asarray(run.arrays[pre + "t"], float),
            np.asarray(run.arrays[pre + "z"], float)[:, list(design.labels).index("xt")],
        )
        spacing = design.beam.length / design.beam.elements
        for j, node in enumerate(np.asarray(run.arrays[pre + "conveying_nodes"]).ravel()):
            out[f"{root}/parts/position/node{int(node)}"] = (
                t,
                (int(node) - 1) * spacing + xt + d * u[:, j],
            )
            out[f"{root}/parts/height/node{int(node)}"] = (t, w[:, j])
    return out


def _colours(series) -> dict:
    """Entity -> RGB: the n-th series name of a group has the n-th colour in every design."""
    names: dict = {}
    out = {}
    for entity in series:
        group, leaf = (
            entity.split("/", 1)[1].rsplit("/", 1) if entity.count("/") >= 2 else ("", entity)
        )
        seen = names.setdefault(group, [])
        if leaf not in seen:
            seen.append(leaf)
        out[entity] = COLORS[seen.index(leaf) % len(COLORS)]
    return out


def _title(group: str, units: dict) -> str:
    words, si = GROUPS.get(group, (group.replace("/", ", ").replace("_", " "), ""))
    u = units.get(group, (1.0, si))[1] if units else si
    return f"{words} [{u}]" if u else words


def _blueprint(series, units):
    """One tab per group of :data:`GROUPS`; in each, the designs side by side, full height."""
    import rerun.blueprint as rrb

    present = {k.split("/")[0] for k in series}
    roots = [r for r in ROOTS if r in present] + sorted(present - set(ROOTS))
    groups = {group_of(k) for k in series}
    order = [g for g in GROUPS if g in groups] + sorted(groups - set(GROUPS))
    tabs = []
    for g in order:
        views = []
        for r in roots:
            origin = f"{r}/{g}" if g else r
            if any(group_of(k) == g and k.startswith(f"{r}/") for k in series):
                views.append(
                    rrb.TimeSeriesView(
                        origin=f"/{origin}",
                        name=f"{r}: {_title(g, units)}" if g else r,
                        plot_legend=rrb.Corner2D.RightTop,
                    )
                )
        tabs.append(rrb.Horizontal(*views, name=_title(g, units) if g else "series"))
    return rrb.Blueprint(rrb.Tabs(*tabs, active_tab=0), collapse_panels=True)


def _series_name(entity: str) -> str:
    """A series' name in the legend: ``e_y2`` for an error, ``f1``, ``y3``, ``node2``."""
    leaf = entity.rsplit("/", 1)[-1]
    return f"e_{leaf}" if "/errors/" in entity else leaf


def write_recording(
    path, series: dict, *, application_id: str = "feeder-workbench", recording_id: str = "run"
) -> Path:
    """Log every series with ``send_columns`` (its colour and name once, static) and save an
    .rrd (atomically, via a sibling).  ``series`` in SI (:func:`run_series`); each group of
    :data:`GROUPS` is recorded in its unit of :func:`group_units`, named in its panels."""
    import rerun as rr

    path = Path(path)
    units = group_units(series)
    series = {k: (t, units[group_of(k)][0] * np.asarray(v, float)) for k, (t, v) in series.items()}
    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    colours = _colours(series)
    with atomic_path(path) as tmp:
        rec.save(str(tmp))
        for entity, (t, v) in series.items():
            rec.log(
                entity,
                rr.SeriesLines(colors=[colours[entity]], names=[_series_name(entity)]),
                static=True,
            )
            rec.send_columns(
                entity,
                indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t, float))],
                columns=rr.Scalars.columns(scalars=np.asarray(v, float)),
            )
        rec.send_blueprint(_blueprint(series, units))
        rec.flush()
        rec.disconnect()
    return path


def read_recording(path) -> dict:
    """Entity path -> (t [s], values) read back with rerun's reader."""
    import warnings

    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        store = RrdReader(str(path)).stream().collect()
    parts: dict = {}
    for chunk in store.stream():
        if chunk.is_static:
            continue
        rb = chunk.to_record_batch()
        names = rb.schema.names
        if TIMELINE not in names or "Scalars:scalars" not in names:
            continue
        t = (
            rb.column(names.index(TIMELINE)).to_numpy().astype("timedelta64[ns]").astype(np.int64)
            * 1e-9
        )
        v = np.array([x[0] for x in rb.column(names.index("Scalars:scalars")).to_pylist()], float)
        parts.setdefault(chunk.entity_path.lstrip("/"), []).append((t, v))
    out = {}
    for k, chunks in parts.items():
        t = np.concatenate([c[0] for c in chunks])
        v = np.concatenate([c[1] for c in chunks])
        o = np.argsort(t, kind="stable")
        out[k] = (t[o], v[o])
    return out


def record_session(session_dir, run_id: str | None = None) -> list[Path]:
    """Write ``recordings/<run>.rrd`` beside the session for its solve and study runs."""
    from ..sessions import load_session, session_file

    sess = load_session(session_dir)
    written = []
    for run in sess.runs:
        if run_id is not None and run.id != run_id:
            continue
        series = run_series(run, run.design())  # each run with the design it was computed with
        if series:
            # the run id was validated on load; the path is checked to stay inside the session
            out = session_file(session_dir, "recordings", f"{run.id}.rrd")
            written.append(write_recording(out, series, recording_id=f"{sess.name}-{run.id}"))
    return written
