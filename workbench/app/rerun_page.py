"""rerun's web viewer for one recording, served from the dashboard's process, offline.

The rerun web viewer's ``index.html`` links a web font on fonts.googleapis.com, and the viewer
then asks GitHub for the latest release, app.rerun.io for its examples and tel.rerun.io for
usage analytics: on an offline machine each is a failed request and a console error (and
the analytics are not ours to send).  ``RecordingPage`` serves the viewer's files and the
recording on a loopback port; it removes those links from the viewer's page and puts first
in it a script that answers any request to another host with an empty
"offline" response (``fetch``, ``XMLHttpRequest``, ``sendBeacon``) without touching the
network; the viewer then uses its built-in font.  GET only, bound to 127.0.0.1.
"""

from __future__ import annotations

import re
import threading
import urllib.error
import urllib.request
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

__all__ = ["RecordingPage", "strip_external_links", "viewer_assets"]

_LINK = re.compile(r"<link\b[^>]*\bhref=\"https?://[^\"]*\"[^>]*/?>", re.IGNORECASE | re.DOTALL)
_HOP = {"connection", "keep-alive", "transfer-encoding", "content-length", "content-encoding"}


# answers requests to other hosts locally: nothing leaves the machine, nothing is logged as failed
_GUARD = """<script>(function () {
  function local(u) {
    try { var h = new URL(u, location.href).hostname;
          return h === "127.0.0.1" || h === "localhost"; }
    catch (e) { return true; }
  }
  var f = window.fetch ? window.fetch.bind(window) : null;
  if (f) window.fetch = function (input, init) {
    var u = typeof input === "string" ? input : (input && input.url) || String(input);
    if (local(u)) return f(input, init);
    return Promise.resolve(new Response(/[.]json([?#]|$)/.test(u) ? "[]" : "",
                                        {status: 200, headers: {"Content-Type": "text/plain"}}));
  };
  if (navigator.sendBeacon) { var b = navigator.sendBeacon.bind(navigator);
    navigator.sendBeacon = function (u, d) { return local(u) ? b(u, d) : true; }; }
  var open = XMLHttpRequest.prototype.open, send = XMLHttpRequest.prototype.send;
  XMLHttpRequest.prototype.open = function (m, u) {
    this.__offline = !local(u); return open.apply(this, arguments); };
  XMLHttpRequest.prototype.send = function () {
    if (this.__offline) { return; } return send.apply(this, arguments); };
})();</script>"""


def strip_external_links(html: str) -> str:
    """The page without ``<link href="http(s)://...">`` elements (fonts, preconnects), with the
    guard script first in its head."""
    html = _LINK.sub("", html)
    i = html.lower().find("<head>")
    return html[: i + 6] + _GUARD + html[i + 6 :] if i >= 0 else _GUARD + html


_ASSETS: dict | None = None
_ASSETS_LOCK = threading.Lock()
_REF = re.compile(r"""(?:src|href)=["']([A-Za-z0-9_.-]+\.(?:js|wasm|ico|png|css))["']""")


def viewer_assets() -> dict:
    """path -> (headers, body) of rerun's web viewer (its page, script, wasm and icons), read once
    per process from a short-lived ``rerun --serve-web`` on loopback, the page made offline."""
    global _ASSETS
    with _ASSETS_LOCK:
        if _ASSETS is not None:
            return _ASSETS
        import tempfile
        from pathlib import Path

        import numpy as np

        from .recording import write_recording
        from .rerun_viewer import RerunViewer

        with tempfile.TemporaryDirectory(prefix="feeder-rerun-assets-") as tmp:
            rrd = write_recording(Path(tmp) / "empty.rrd", {"x": (np.zeros(1), np.zeros(1))})
            viewer = RerunViewer()
            try:
                viewer.start(rrd)
                base = f"http://127.0.0.1:{viewer.web_port}"
                assets = {}
                with urllib.request.urlopen(base + "/", timeout=30) as r:
                    page = r.read().decode("utf-8", "replace")
                assets["/"] = (
                    {"Content-Type": "text/html; charset=utf-8"},
                    strip_external_links(page).encode("utf-8"),
                )
                for name in dict.fromkeys(
                    ["re_viewer.js", "re_viewer_bg.wasm", *_REF.findall(page)]
                ):
                    try:
                        with urllib.request.urlopen(f"{base}/{name}", timeout=60) as r:
                            assets["/" + name] = (
                                {k: v for k, v in r.headers.items() if k.lower() not in _HOP},
                                r.read(),
                            )
                    except urllib.error.HTTPError:
                        assets["/" + name] = (
                            {},
                            b"",
                        )  # an icon the viewer does not have: empty, not a 404
            finally:
                viewer.stop()
        _ASSETS = assets
        return assets


class RecordingPage:
    """rerun's web viewer and one .rrd, served from this process on a free loopback port.

    No ``rerun`` process stays running: ``rerun --serve-web`` 0.41 takes 70-80 % of a core
    while idle (even with no viewer connected), so its assets are read once
    (``viewer_assets``) and the recording is served as a file the viewer loads over HTTP.
    """

    def __init__(self):
        assets = viewer_assets()
        page = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 (http.server's name)
                path = self.path.split("?", 1)[0]
                if path == page.rrd_url_path and page.path is not None:
                    try:
                        headers, body = (
                            {"Content-Type": "application/octet-stream"},
                            page.path.read_bytes(),
                        )
                    except OSError:
                        self.send_error(404)
                        return
                elif path in assets:
                    headers, body = assets[path]
                else:
                    self.send_error(404)
                    return
                self.send_response(200)
                for k, v in headers.items():
                    self.send_header(k, v)
                self.send_header("Cache-Control", "no-store")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                try:
                    self.wfile.write(body)
                except (BrokenPipeError, ConnectionResetError):
                    pass  # the page left (its tab closed) before the download ended

            def log_message(self, *args):  # quiet
                pass

        self.path = None
        self.rrd_url_path = None
        self._shown = 0
        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.port = self.server.server_address[1]
        self._thread = threading.Thread(
            target=self.server.serve_forever, daemon=True, name="rerun-page"
        )
        self._thread.start()

    def show(self, rrd_path) -> str:
        """Serve ``rrd_path``; returns the viewer's address for it."""
        from pathlib import Path
        from urllib.parse import quote

        self.path = Path(rrd_path)
        self._shown += (
            1  # a fresh name per recording (the viewer caches by address); it must end in .rrd
        )
        self.rrd_url_path = f"/recording-{self._shown}.rrd"
        rec = quote(f"http://127.0.0.1:{self.port}{self.rrd_url_path}", safe="")
        return f"http://127.0.0.1:{self.port}/?url={rec}&hide_welcome_screen&persist=0"

    def stop(self) -> None:
        self.server.shutdown()
        self.server.server_close()
        self._thread.join(2)
