"""A loopback HTTP proxy that keeps a local web viewer's page offline.

The rerun web viewer's ``index.html`` links a web font on fonts.googleapis.com, and the viewer
then asks GitHub for the latest release, app.rerun.io for its examples and tel.rerun.io for
usage analytics: on an offline machine each is a failed request and a console error (and
the analytics are not ours to send).  ``OfflineProxy(port)`` serves the viewer
(``127.0.0.1:port``) on another loopback port, removes those links from its HTML pages and
puts first in them a script that answers any request to another host with an empty
"offline" response (``fetch``, ``XMLHttpRequest``, ``sendBeacon``) without touching the
network; every other response passes through unchanged (the viewer then uses its built-in
font).  GET only, bound to 127.0.0.1.
"""

from __future__ import annotations

import re
import threading
import urllib.error
import urllib.request
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

__all__ = ["OfflineProxy", "strip_external_links"]

_LINK = re.compile(r"<link\b[^>]*\bhref=\"https?://[^\"]*\"[^>]*/?>", re.IGNORECASE | re.DOTALL)
_HOP = {"connection", "keep-alive", "transfer-encoding", "content-length", "content-encoding"}


# answers requests to other hosts locally: nothing leaves the machine, nothing is logged as failed
_GUARD = """<script>(function () {
  function local(u) { try { var h = new URL(u, location.href).hostname; return h === "127.0.0.1" || h === "localhost"; }
                      catch (e) { return true; } }
  var f = window.fetch ? window.fetch.bind(window) : null;
  if (f) window.fetch = function (input, init) {
    var u = typeof input === "string" ? input : (input && input.url) || String(input);
    if (local(u)) return f(input, init);
    return Promise.resolve(new Response(/[.]json([?#]|$)/.test(u) ? "[]" : "", {status: 200, headers: {"Content-Type": "text/plain"}}));
  };
  if (navigator.sendBeacon) { var b = navigator.sendBeacon.bind(navigator);
    navigator.sendBeacon = function (u, d) { return local(u) ? b(u, d) : true; }; }
  var open = XMLHttpRequest.prototype.open, send = XMLHttpRequest.prototype.send;
  XMLHttpRequest.prototype.open = function (m, u) { this.__offline = !local(u); return open.apply(this, arguments); };
  XMLHttpRequest.prototype.send = function () { if (this.__offline) { return; } return send.apply(this, arguments); };
})();</script>"""


def strip_external_links(html: str) -> str:
    """The page without ``<link href="http(s)://...">`` elements (fonts, preconnects), with the
    guard script first in its head."""
    html = _LINK.sub("", html)
    i = html.lower().find("<head>")
    return html[: i + 6] + _GUARD + html[i + 6:] if i >= 0 else _GUARD + html


class OfflineProxy:
    """Serve ``http://127.0.0.1:upstream_port`` on a free loopback port, HTML without external links."""

    def __init__(self, upstream_port: int):
        self.upstream = f"http://127.0.0.1:{upstream_port}"
        upstream = self.upstream

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 (http.server's name)
                try:
                    with urllib.request.urlopen(upstream + self.path, timeout=30) as r:
                        status, headers, body = r.status, r.headers, r.read()
                except urllib.error.HTTPError as exc:
                    status, headers, body = exc.code, exc.headers, exc.read()
                except OSError:
                    self.send_error(502, "the viewer is not running")
                    return
                if "text/html" in headers.get("Content-Type", ""):
                    body = strip_external_links(body.decode("utf-8", "replace")).encode("utf-8")
                self.send_response(status)
                for k, v in headers.items():
                    if k.lower() not in _HOP:
                        self.send_header(k, v)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args):  # quiet
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.port = self.server.server_address[1]
        self._thread = threading.Thread(target=self.server.serve_forever, daemon=True, name="offline-proxy")
        self._thread.start()

    def rewrite(self, url: str) -> str:
        """``url`` on the upstream server -> the same address through this proxy."""
        return url.replace(self.upstream, f"http://127.0.0.1:{self.port}", 1)

    def stop(self) -> None:
        self.server.shutdown()
        self.server.server_close()
        self._thread.join(2)
