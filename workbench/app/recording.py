"""Rerun recordings of a run: forces, imposed and non-imposed errors, nodal displacements.

Every series goes in with one ``send_columns`` call on a ``duration`` timeline ("time", in
simulated seconds); the layout is an explicit blueprint (one time-series view per group).
Recordings are outputs that can be regenerated from a session, never its source of truth:
``sessions/NAME/recordings/<run>.rrd``.  ``read_recording`` reads a file back with rerun's own
reader (``rerun.chunk.RrdReader``) into numpy arrays.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..runs import RUN_KINDS

__all__ = ["conveying_series", "run_series", "write_recording", "read_recording", "record_session"]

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


def run_series(run, design) -> dict:
    """Entity path -> (t [s], values) for a solve or study run, read from its stored series
    (``runs.SERIES_KEYS``: the errors and histories Table 2 was computed from, never recomputed
    here), forces in kN and errors and displacements in mm (short tick labels in the viewer's
    small panels; rotations in deg).  A run stored before the series schema has no errors:
    only its forces and motion."""
    labels = list(design.labels)
    out = {}
    for root, pre in RUN_KINDS[run.kind].design_names().items():
        if pre + "t" not in run.arrays:
            continue
        t = np.asarray(run.arrays[pre + "t"], float)
        f = np.asarray(run.arrays[pre + "f"], float)
        z = np.asarray(run.arrays[pre + "z"], float)
        for i in range(f.shape[1]):
            out[f"{root}/forces/f{i + 1}"] = (t, f[:, i] / 1e3)
        if pre + "errors" in run.arrays:
            elabels = [str(x) for x in run.arrays[pre + "error_labels"]]
            E = np.asarray(run.arrays[pre + "errors"], float)
            ys = [lab for lab in labels if lab.startswith("y")]
            group = list(design.outputs) + [lab for lab in ys if lab not in design.outputs]
            for lab in group:
                if lab in elabels:
                    kind = "imposed" if lab in design.outputs else "non_imposed"
                    out[f"{root}/errors/{kind}/{lab}"] = (
                        t,
                        E[:, elabels.index(lab)] * (1.0 if lab.startswith("phi") else 1e3),
                    )
            for k in ("e_eta", "e_yni", "e_yt"):
                if pre + k in run.arrays:
                    out[f"{root}/rms_histories/{k}"] = (
                        t,
                        1e3 * np.asarray(run.arrays[pre + k], float),
                    )
        for lab in labels:
            if lab.startswith("y") or lab == "xt":
                out[f"{root}/displacements/{lab}"] = (t, 1e3 * z[:, labels.index(lab)])
    out.update(conveying_series(run, design))  # issue 19: the parts
    return out


def conveying_series(run, design) -> dict:
    """The parts on the tray (issue 19), from the run's ``*conveying_*`` arrays: per node the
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


def _blueprint(series):
    import rerun.blueprint as rrb

    present = {k.split("/")[0] for k in series}
    roots = [r for r in ROOTS if r in present] + sorted(present - set(ROOTS))
    views = (
        ("forces", "forces [kN]"),
        ("errors/imposed", "imposed errors [mm]"),
        ("errors/non_imposed", "non-imposed errors [mm]"),
        ("rms_histories", "RMS error histories [mm]"),
        ("displacements", "displacements [mm]"),
        ("parts/position", "parts, position along the tray [m]"),
        ("parts/height", "parts, height above the tray [m]"),
    )
    cols = []
    for r in roots:
        cols.append(
            rrb.Vertical(
                *[
                    rrb.TimeSeriesView(origin=f"/{r}/{o}", name=f"{r}: {title}")
                    for o, title in views
                    if any(k.startswith(f"{r}/{o}/") for k in series)
                ]
            )
        )
    return rrb.Blueprint(rrb.Horizontal(*cols), collapse_panels=True)


def write_recording(
    path, series: dict, *, application_id: str = "feeder-workbench", recording_id: str = "run"
) -> Path:
    """Log every series with ``send_columns`` (its colour and name once, static) and save an
    .rrd (atomically, via a sibling)."""
    import rerun as rr

    path = Path(path)
    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    colours = _colours(series)
    with atomic_path(path) as tmp:
        rec.save(str(tmp))
        for entity, (t, v) in series.items():
            rec.log(
                entity,
                rr.SeriesLines(colors=[colours[entity]], names=[entity.rsplit("/", 1)[-1]]),
                static=True,
            )
            rec.send_columns(
                entity,
                indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t, float))],
                columns=rr.Scalars.columns(scalars=np.asarray(v, float)),
            )
        rec.send_blueprint(_blueprint(series))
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
