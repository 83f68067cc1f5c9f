"""Live 3D view of the deformed tray (viser), served on 127.0.0.1.

The tray is one line-segment node drawn with the Hermite shape functions between the nodes
(``solver.model.shapes``), the actuator masses are spheres on their leaf springs along the throw
direction theta_f, the supports are short posts, and the desired rigid motion is a grey
ghost.  Several designs (original and modified) stand side by side along x, each labelled
above its own tray.  The deformation scale magnifies the tray's motion; the actuator strokes
s_i are drawn at true scale on the magnified tray (scaled too, the masses would leave the
view at large scales).  Scene nodes are created
once and updated inside ``server.atomic()``; GUI: play/pause, speed, deformation scale and a
time slider.  The port is the one viser actually got (it moves on when one is taken).

Each browser's camera is framed to the designs on show from its own canvas's aspect ratio
(``fit_camera``): the first camera report of a client, every ``show``, every change of the
canvas's shape and a return to the server's initial camera put the whole row of trays in its
view (a fixed camera cut the trays' ends off in a narrow canvas); the user's own moves are left
alone.  No environment map is loaded: the scene is lines and small spheres under the default
lights, and without a GPU (software WebGL) the map's prefiltering holds up the first frame by
seconds.  A frame is drawn and sent only when what it shows changed (time, deformation scale,
designs): paused, the view costs neither the server nor the browser anything.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from ..solver import Reference
from ..solver.model.shapes import tray_shape

__all__ = ["TrayScene", "fit_camera", "run_entries", "scene_parts"]

COLORS = [(31, 119, 180), (214, 39, 40), (44, 160, 44)]
GHOST = (170, 170, 170)


def run_entries(kind: str, arrays, design, name: str = "design") -> list:
    """(name, design, t, z) of one run's motion: a study's original and modified design, or a
    solve's design; [] when the run carries no time series."""
    if kind == "study" and "original_t" in arrays:
        return [
            ("original", design, arrays["original_t"], arrays["original_z"]),
            (
                "modified",
                design.with_modification(arrays["p"]),
                arrays["modified_t"],
                arrays["modified_z"],
            ),
        ]
    if kind == "solve" and "t" in arrays:
        return [(name, design, arrays["t"], arrays["z"])]
    return []


def scene_parts(kind: str, arrays, name: str = "design") -> dict:
    """Issue 19: the conveyed parts of a run for ``TrayScene.show_parts``: entry name ->
    (t, travel u, height w [len(t) x nodes], nodes, direction), from its ``*conveying_*`` arrays."""
    pres = {"original": "original_", "modified": "modified_"} if kind == "study" else {name: ""}
    return {
        n: (
            arrays[p + "conveying_t"],
            arrays[p + "conveying_u"],
            arrays[p + "conveying_w"],
            [int(k) for k in np.asarray(arrays[p + "conveying_nodes"]).ravel()],
            float(np.asarray(arrays[p + "conveying_direction"]).ravel()[0]),
        )
        for n, p in pres.items()
        if p + "conveying_t" in arrays
    }


def fit_camera(extent, aspect: float, fov: float, elevation: float = 0.15, margin: float = 1.08):
    """Camera (position, look_at) that shows the box ``extent`` = ((x0, x1), (y0, y1)) at
    z = 0 whole, looking along -z from slightly above (``elevation``: rise per unit of
    distance), for a canvas of width/height ``aspect`` and vertical field of view ``fov``
    [rad]; ``margin`` > 1 leaves room at the edges."""
    (x0, x1), (y0, y1) = extent
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    tan_v = math.tan(fov / 2)
    tan_h = tan_v * max(aspect, 1e-3)
    # far enough that half the width fits the horizontal half-angle and half the height
    # (with the box's near edge tilted by the elevation) fits the vertical one
    d = margin * max((x1 - x0) / 2 / tan_h, (y1 - y0) / 2 / tan_v + elevation * (y1 - y0) / 2)
    return (cx, cy + elevation * d, d), (cx, cy, 0.0)


def _segments(x, y, z0):
    pts = np.stack([x, y, np.full_like(x, z0)], axis=-1)
    return np.stack([pts[:-1], pts[1:]], axis=1)


class TrayScene:
    """A viser server animating one or more simulated designs."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8080):
        import viser

        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.scene.set_up_direction("+y")  # the tray's vertical is y
        self.server.scene.configure_environment_map(None)  # see the module's docstring
        self.host = host
        self.port = self.server.get_port()
        gui = self.server.gui
        self.play = gui.add_checkbox("play", True)
        self.speed = gui.add_slider("speed (x real time)", 0.01, 1.0, 0.01, 0.05)
        self.scale = gui.add_slider("deformation scale", 1.0, 300.0, 1.0, 80.0)
        self.slider = gui.add_slider("time [s]", 0.0, 1.0, 1e-4, 0.0)
        self.status = gui.add_markdown("no result yet")
        self.entries = []
        self.frames = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._extent = None  # ((x0, x1), (y0, y1)) of the designs on show
        self._framed = {}  # client id -> (canvas aspect, camera position) it was framed with
        self._drawn = None  # (time, scale) of the frame on show; None: draw the next one
        self._cameras = {}  # client id -> its camera, once it has reported its canvas
        self.server.on_client_connect(self._client_connected)
        self.server.on_client_disconnect(self._client_disconnected)
        self._thread = threading.Thread(target=self._animate, daemon=True, name="tray-animation")
        self._thread.start()

    # ---------------------------------------------------------------- camera
    def _client_connected(self, client) -> None:
        client.camera.on_update(self._camera_reported)
        # viser calls this on its thread pool once the client's first camera message is in,
        # and runs that message's camera callbacks without waiting for it: on a loaded
        # machine the callback above came too late for it, and a canvas that never changes
        # again never reported (never framed: the trays' ends cut off).  The first report is
        # taken here, from the state viser already holds.
        self._camera_reported(client.camera)

    def _client_disconnected(self, client) -> None:
        with self._lock:
            self._cameras.pop(client.client_id, None)
            self._framed.pop(client.client_id, None)

    @staticmethod
    def _aspect(camera) -> float | None:
        """The reporting canvas's width / height; None before a report or for an empty canvas
        (a view in a hidden tab)."""
        try:
            w, h = camera.image_width, camera.image_height
        except AssertionError:  # (viser: no camera message from this client yet)
            return None
        return w / h if w > 0 and h > 0 else None

    def _camera_reported(self, camera) -> None:
        """A client's camera state arrived: frame it once per ``show``, again when its canvas
        changes shape (a resize, or a hidden view shown) and when it went back to the server's
        initial camera (a new client applies that one asynchronously, and on a loaded machine
        after our framing had arrived; or the user's "reset view"); the user's own moves,
        which keep the shape, are left alone."""
        cid = camera.client.client_id
        aspect = self._aspect(camera)
        with self._lock:
            self._cameras[cid] = camera
            if self._extent is None or aspect is None:
                return
            framed = self._framed.get(cid)
            if framed is not None and abs(aspect / framed[0] - 1.0) <= 0.02:
                initial = self.server.initial_camera.position
                at_initial = np.allclose(camera.position, initial, rtol=0, atol=1e-3)
                if not at_initial or np.allclose(framed[1], initial, rtol=0, atol=1e-3):
                    return
            self._frame_camera(camera, aspect)

    def _frame_camera(self, camera, aspect: float) -> None:
        position, look_at = fit_camera(self._extent, aspect, camera.fov)
        self._framed[camera.client.client_id] = (aspect, position)
        with camera.client.atomic():  # position first: it moves the look-at point along
            camera.position = position
            camera.look_at = look_at

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    # ---------------------------------------------------------------- content
    def show(self, entries) -> None:
        """Show ``[(name, design, t, z), ...]``: z [len(t) x N] of each design, side by side."""
        with self._lock:
            for e in self.entries:
                for h in e["handles"]:
                    h.remove()
            self.entries = []
            self._drawn = None
            t_end = 0.0
            gap = 1.2
            x0 = 0.0
            for i, (name, design, t, z) in enumerate(entries):
                labels = list(design.labels)
                z0 = 0.0
                ref = Reference(design.reference)
                L = design.beam.length
                sc = self.server.scene
                handles = []
                rest_x, rest_y, _ = tray_shape(
                    np.zeros(design.beam.nodes), np.zeros(design.beam.nodes), L
                )
                rest_x = rest_x + x0
                tray = sc.add_line_segments(
                    f"/{name}/tray", _segments(rest_x, rest_y, z0), COLORS[i % 3], thickness=0.07
                )
                ghost = sc.add_line_segments(
                    f"/{name}/desired", _segments(rest_x, rest_y, z0), GHOST, thickness=0.025
                )
                handles += [
                    tray,
                    ghost,
                    sc.add_label(
                        f"/{name}/label",
                        name,
                        position=(x0 + L / 2, 0.55, z0),
                        anchor="bottom-center",
                        font_screen_scale=1.6,
                    ),
                ]
                xn = x0 + np.linspace(0, L, design.beam.nodes)
                for s in design.supports:
                    if s.direction == "y":
                        handles.append(
                            sc.add_line_segments(
                                f"/{name}/support_{s.name}",
                                np.array(
                                    [[[xn[s.node - 1], -0.35, z0], [xn[s.node - 1], -0.05, z0]]]
                                ),
                                (90, 90, 90),
                                thickness=0.01,
                            )
                        )
                acts = []
                for j, a in enumerate(design.actuators):
                    sphere = sc.add_icosphere(
                        f"/{name}/actuator_{a.name}",
                        radius=0.045 * (a.mass / 23.0) ** (1 / 3),
                        color=(240, 160, 30),
                    )
                    spring = sc.add_line_segments(
                        f"/{name}/spring_{a.name}",
                        np.zeros((1, 2, 3)),
                        (240, 160, 30),
                        thickness=0.006,
                    )
                    acts.append((a, j, sphere, spring))
                    handles += [sphere, spring]
                iy = [labels.index(f"y{k}") for k in range(1, design.beam.nodes + 1)]
                ip = [labels.index(f"phi{k}") for k in range(1, design.beam.nodes + 1)]
                gy = ref.gains(["y1"])[0]
                gx = ref.gains(["xt"])[0]
                h, _, _ = ref.shape(t)
                self.entries.append(
                    {
                        "name": name,
                        "design": design,
                        "t": np.asarray(t),
                        "z": np.asarray(z),
                        "iy": iy,
                        "ip": ip,
                        "x0": x0,
                        "ixt": labels.index("xt"),
                        "tray": tray,
                        "ghost": ghost,
                        "acts": acts,
                        "z0": z0,
                        "x": rest_x,
                        "des_y": gy * h,
                        "des_x": gx * h,
                        "handles": handles,
                        "labels": labels,
                    }
                )
                t_end = max(t_end, float(t[-1]))
                x0 += L + gap
            if entries:
                # the trays, their labels above (0.55) and the support posts below (-0.35),
                # seen from the front: x to the right
                self._extent = ((-0.1, x0 - gap + 0.1), (-0.4, 0.75))
                position, look_at = fit_camera(self._extent, 16 / 9, self.server.initial_camera.fov)
                self.server.initial_camera.position = position  # until a client reports
                self.server.initial_camera.look_at = look_at
                self._framed = {}
                for camera in self._cameras.values():  # the clients watching: the new designs
                    aspect = self._aspect(camera)
                    if aspect is not None:
                        self._frame_camera(camera, aspect)
            self.slider.max = max(t_end, 1e-3)
            self.slider.value = 0.0
            self.status.content = "showing " + ", ".join(e[0] for e in entries)

    def _frame(self, time_s: float) -> None:
        sc = self.scale.value
        for e in self.entries:
            k = int(np.clip(np.searchsorted(e["t"], time_s), 0, len(e["t"]) - 1))
            zk = e["z"][k]
            d = e["design"]
            x, y, _ = tray_shape(sc * zk[e["iy"]], sc * zk[e["ip"]], d.beam.length)
            xt = zk[e["ixt"]]
            e["tray"].points = _segments(e["x0"] + x + sc * xt, y, e["z0"])
            e["ghost"].points = _segments(
                e["x"] + sc * e["des_x"][k], np.full_like(e["x"], sc * e["des_y"][k]), e["z0"]
            )
            xn = e["x0"] + np.linspace(0, d.beam.length, d.beam.nodes)
            for a, j, sphere, spring in e["acts"]:
                th = a.theta_f
                n = a.node - 1
                base = np.array([xn[n] + sc * xt, sc * zk[e["iy"][n]], e["z0"]])
                s = zk[e["labels"].index(f"s{j + 1}")]
                r = 0.3 + s  # true scale: the stroke is not magnified with the tray
                pos = base + np.array([r * math.cos(th), r * math.sin(th), 0.0])
                sphere.position = pos
                spring.points = np.array([[base, pos]])
            if "parts" in e:  # the conveyed parts, when the run has them
                self._frame_parts(e, time_s, sc, zk)

    def show_parts(self, parts: dict) -> None:
        """Issue 19: draw the conveyed parts (``scene_parts``) of the designs on show, a small
        sphere per node riding on the tray: its travel along the tray at true scale, its height
        above the surface at the deformation scale (as the tray's motion)."""
        with self._lock:
            self._drawn = None  # the next frame places them
            for e in self.entries:
                p = parts.get(e["name"])
                if p is None:
                    continue
                t, u, w, nodes, d = p
                spheres = [
                    self.server.scene.add_icosphere(
                        f"/{e['name']}/part_{n}", radius=0.025, color=(40, 40, 40)
                    )
                    for n in nodes
                ]
                e["handles"] += spheres
                e["parts"] = (
                    np.asarray(t, float),
                    np.asarray(u, float),
                    np.asarray(w, float),
                    nodes,
                    d,
                    spheres,
                )

    def _frame_parts(self, e, time_s: float, sc: float, zk) -> None:
        t, u, w, nodes, d, spheres = e["parts"]
        k = int(np.clip(np.searchsorted(t, time_s), 0, len(t) - 1))
        des = e["design"]
        xn = np.linspace(0, des.beam.length, des.beam.nodes)
        for j, (n, sphere) in enumerate(zip(nodes, spheres, strict=True)):
            sphere.position = (
                xn[n - 1] + sc * zk[e["ixt"]] + d * u[k, j],
                sc * (zk[e["iy"][n - 1]] + w[k, j]) + 0.025,
                e["z0"],
            )

    def _animate(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            dt, last = now - last, now
            if not self.server.get_clients():  # nobody watches: no frames (the CPU is the
                time.sleep(0.2)  # worker's), the animation goes on where it was
                last = time.monotonic()
                continue
            with self._lock:
                if self.entries:
                    if self.play.value:
                        v = self.slider.value + dt * self.speed.value
                        self.slider.value = v if v <= self.slider.max else 0.0
                    shown = (self.slider.value, self.scale.value)
                    if shown != self._drawn:  # paused and untouched: nothing to send
                        with self.server.atomic():
                            self._frame(self.slider.value)
                        self._drawn = shown
                        self.frames += 1
            time.sleep(1 / 30)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.server.stop()
