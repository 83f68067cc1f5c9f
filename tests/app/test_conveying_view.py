"""The conveying figures in the dashboard (issue 19), read from the stored run documents."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_a_study_shows_its_conveying_rows_and_the_speed_along_the_tray(paper_study, paper_design):
    from workbench.app.conveying_view import conveying_tabs
    from workbench.app.dashboard import DashboardSession
    from workbench.format import eng
    from workbench.runs import make_record

    record = make_record("study", paper_design, paper_study)
    summary = record.summary
    dash = DashboardSession(ROOT / "models" / "paper-feeder.toml", ROOT / "sessions")
    try:
        dash.show("study", record)
        html = dash.results.table2.object
        spread = next(r for r in summary["table2"] if r["key"] == "conveying_spread")
        assert "conveying speed spread [m/s]" in html and f"{spread['variation_pct']:+.1f}" in html
        names = list(dash.results.figures.plots._names)
        assert "Conveying" in names
    finally:
        dash.close()
    docs = [
        ("original", summary["original"], "original_"),
        ("modified", summary["modified"], "modified_"),
    ]
    ((name, view),) = conveying_tabs(docs, paper_design)
    fig = view.objects[0].object
    xs = [r.data_source.data["x"] for r in fig.renderers]
    ys = [list(r.data_source.data["y"]) for r in fig.renderers]
    assert list(xs[0]) == [0.0, 0.9, 1.8, 2.7, 3.6]  # the nodes along the 3.6 m tray
    c = summary["modified"]["conveying"]
    assert [
        c["nodes"][f"node{k}"]["speed"] for k in range(1, 6)
    ] in ys  # both designs on the same axes
    assert "flight %" in view.objects[1].object
    # each node's throw number Gamma, as stored (above 1 a part lifts off)
    gamma = eng(c["nodes"]["node3"]["throw_number"])
    assert "throw number Gamma" in view.objects[1].object
    row = view.objects[1].object.split("<td>modified</td><td>3</td>")[1].split("</tr>")[0]
    assert row.endswith(f"<td>{gamma}</td>"), row
    assert (
        conveying_tabs([("design", {"name": "x"}, "")], paper_design) == []
    )  # an old run without the figures


def _free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_parts_go_into_the_session_arrays_the_recording_and_the_3d_view(
    paper_study, paper_design, tmp_path
):
    import numpy as np

    from workbench.app.recording import read_recording, run_series, write_recording
    from workbench.app.scene import TrayScene, run_entries, scene_parts
    from workbench.modelfile import dumps_model
    from workbench.runs import attach_conveying, make_record
    from workbench.sessions import Session, load_session

    record = make_record("study", paper_design, paper_study)
    arrays = record.arrays
    c = attach_conveying(paper_study.modified).conveying  # a frozen result: a new one
    u = arrays["modified_conveying_u"]
    assert u.shape == (len(arrays["modified_conveying_t"]), 5) and u.dtype == np.float32
    assert (
        list(arrays["modified_conveying_nodes"]) == [1, 2, 3, 4, 5]
        and arrays["modified_conveying_direction"][0] == -1
    )
    np.testing.assert_allclose(u[-1], [p.u[-1] for p in c.parts], rtol=1e-6)  # the last sample kept
    # through a saved session into the rerun recording
    sess = Session(name="conv", model_text=dumps_model(paper_design))
    sess.add_run(record)
    sess.save(tmp_path)
    run = load_session(tmp_path / "conv").runs[0]
    series = run_series(run, paper_design)
    t, x = series["modified/parts/position/node3"]
    travel = (
        x
        - 1.8
        - np.interp(
            t, arrays["modified_t"], arrays["modified_z"][:, paper_design.labels.index("xt")]
        )
    )
    np.testing.assert_allclose(travel, -u[:, 2], atol=1e-6)  # towards -x
    write_recording(tmp_path / "r.rrd", series)
    back = read_recording(tmp_path / "r.rrd")
    assert {"original/parts/height/node1", "modified/parts/position/node5"} <= set(back)
    # the 3D view: one sphere per part, riding on the tray
    parts = scene_parts("study", run.arrays)
    assert set(parts) == {"original", "modified"}
    scene = TrayScene(host="127.0.0.1", port=_free_port())
    try:
        scene.show(run_entries("study", run.arrays, paper_design))
        scene.show_parts(parts)
        with scene._lock:  # the animation thread paused, so it cannot move on past 0.25 s
            scene.play.value = False
            scene.slider.value = 0.25
            scene._frame(0.25)
        e = scene.entries[1]
        k = int(np.searchsorted(e["parts"][0], 0.25))
        sphere = e["parts"][5][2]
        zk = e["z"][int(np.searchsorted(e["t"], 0.25))]
        expected = (
            1.8
            + scene.scale.value * zk[e["ixt"]]
            - e["parts"][1][k, 2],  # travel towards -x at true scale
            scene.scale.value * (zk[e["iy"][2]] + e["parts"][2][k, 2]) + 0.025,
            e["z0"],
        )
        np.testing.assert_allclose(
            np.asarray(sphere.position, float), expected, rtol=1e-6, atol=1e-6
        )
    finally:
        scene.stop()


def test_the_camera_frames_the_whole_row_of_trays_in_any_canvas():
    """The 3D view's camera (``fit_camera``) puts every corner of the designs' box inside the
    view, checked by projecting the corners through a pinhole camera built independently
    from the returned position and look-at point, and it does not stand needlessly far: the
    box fills at least 80 % of the view in its limiting direction."""
    import math

    import numpy as np

    from workbench.app.scene import fit_camera

    up = np.array([0.0, 1.0, 0.0])
    for extent in (((-0.1, 4.3), (-0.4, 0.75)), ((-0.1, 1.6), (-0.4, 0.75)), ((0, 12), (-1, 1))):
        for aspect in (0.5, 0.87, 1.6, 3.0):
            fov = math.radians(75)
            position, look_at = fit_camera(extent, aspect, fov)
            p, t = np.array(position), np.array(look_at)
            f = (t - p) / np.linalg.norm(t - p)
            r = np.cross(f, up)
            r /= np.linalg.norm(r)
            u = np.cross(r, f)
            ndc = []
            for x in extent[0]:
                for y in extent[1]:
                    v = np.array([x, y, 0.0]) - p
                    depth = v @ f
                    ndc.append(
                        (
                            (v @ r) / depth / (math.tan(fov / 2) * aspect),
                            (v @ u) / depth / math.tan(fov / 2),
                        )
                    )
            ndc = np.array(ndc)
            assert np.abs(ndc).max() <= 1.0, (extent, aspect, ndc)
            span = max(np.ptp(ndc[:, 0]) / 2, np.ptp(ndc[:, 1]) / 2)
            assert span >= 0.8, (extent, aspect, span)


def test_each_browsers_camera_is_framed_even_when_its_first_report_came_before_the_callback(
    paper_design,
):
    """viser runs a new client's first camera callbacks without waiting for its connect
    callback, which registers ours: a client whose report came first, and whose canvas never
    changed again, was never framed (the walk-through's trays cut off on a loaded machine).
    The connect callback now frames it from the camera state viser holds; a client that went
    back to the server's initial camera after that (it applies it asynchronously) and a canvas
    that changes shape are framed again, a move that keeps the shape is left alone, an empty
    canvas (a hidden tab) waits for a real one.  A real viser server, its client stood in for."""
    import contextlib
    import types

    import numpy as np

    from workbench.app.scene import TrayScene, fit_camera

    class Camera:
        """A client's camera as viser holds it: the reported canvas, and what we set."""

        def __init__(self, cid, width, height):
            self.client = types.SimpleNamespace(client_id=cid, atomic=contextlib.nullcontext)
            self.image_width, self.image_height, self.fov = width, height, 1.3
            self.position = self.look_at = None
            self.callbacks = []

        def on_update(self, cb):  # registered, and (the race) never called for this report
            self.callbacks.append(cb)

    t = np.linspace(0.0, 0.1, 11)
    z = np.zeros((len(t), len(paper_design.labels)))
    scene = TrayScene(host="127.0.0.1", port=_free_port())
    try:
        scene.show([("original", paper_design, t, z), ("modified", paper_design, t, z)])
        narrow = Camera(1, 600, 700)
        scene._client_connected(types.SimpleNamespace(client_id=1, camera=narrow))
        assert narrow.callbacks  # later reports come through viser
        assert narrow.position == fit_camera(scene._extent, 600 / 700, 1.3)[0]
        # the client applied the server's initial camera after our framing (a new client does
        # so asynchronously: seen on a loaded machine): framed again
        narrow.position = tuple(scene.server.initial_camera.position)
        scene._camera_reported(narrow)
        assert narrow.position == fit_camera(scene._extent, 600 / 700, 1.3)[0]
        # the user's own move keeps the canvas's shape: left alone
        narrow.position = (9.0, 9.0, 9.0)
        scene._camera_reported(narrow)
        assert narrow.position == (9.0, 9.0, 9.0)
        # a resize to a wide canvas: framed again for it
        narrow.image_width, narrow.image_height = 1600, 600
        scene._camera_reported(narrow)
        assert narrow.position == fit_camera(scene._extent, 1600 / 600, 1.3)[0]
        # a view in a hidden tab (empty canvas): no framing and no error, until it shows
        hidden = Camera(2, 0, 0)
        scene._client_connected(types.SimpleNamespace(client_id=2, camera=hidden))
        assert hidden.position is None
        hidden.image_width, hidden.image_height = 800, 500
        scene._camera_reported(hidden)
        assert hidden.position == fit_camera(scene._extent, 800 / 500, 1.3)[0]
        # other designs shown: every watching client framed for them
        scene.show([("original", paper_design, t, z)])
        assert narrow.position == fit_camera(scene._extent, 1600 / 600, 1.3)[0]
        assert hidden.position == fit_camera(scene._extent, 800 / 500, 1.3)[0]
    finally:
        scene.stop()


def test_the_view_draws_a_frame_only_when_what_it_shows_changed(paper_design, monkeypatch):
    """Playing, each frame moves the tray; paused, nothing is drawn or sent until the time or
    the deformation scale is changed, or other designs are shown (one frame each).  A watching
    browser is stood in for (the walk-through checks a real one: paused, its view is still)."""
    import time

    import numpy as np

    from workbench.app.scene import TrayScene

    t = np.linspace(0.0, 0.1, 101)
    z = 1e-4 * np.sin(2 * np.pi * 35 * t)[:, None] * np.ones(len(paper_design.labels))
    scene = TrayScene(host="127.0.0.1", port=_free_port())
    try:
        monkeypatch.setattr(scene.server, "get_clients", lambda: {0: object()})
        scene.show([("design", paper_design, t, z)])

        def frames_after(change=None, settle=0.5):
            """Frames drawn after ``change``: once the first of them is in (or 5 s have
            gone: a loaded machine may hold the animation thread up), and ``settle`` s more."""
            before = scene.frames
            if change is not None:
                change()
            deadline = time.monotonic() + 5
            while change is not None and scene.frames == before and time.monotonic() < deadline:
                time.sleep(0.01)
            time.sleep(settle)
            return scene.frames - before

        assert frames_after(lambda: None, settle=1.0) >= 5  # playing: up to 30 a second
        scene.play.value = False
        time.sleep(0.2)  # a frame under way ends
        assert frames_after(settle=1.0) == 0
        assert frames_after(lambda: setattr(scene.slider, "value", 0.05)) == 1
        assert frames_after(lambda: setattr(scene.scale, "value", 120.0)) == 1
        assert frames_after(lambda: scene.show([("design", paper_design, t, z)])) == 1
        assert frames_after(settle=1.0) == 0
    finally:
        scene.stop()
