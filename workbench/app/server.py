"""The dashboard's server: one page per browser session on 127.0.0.1, a port checked first."""

from __future__ import annotations

import panel as pn

from ..sessions import SHIPPED_SESSIONS, USER_SESSIONS
from .dashboard import DashboardSession
from .runner import start_fork_server

__all__ = ["create_app", "serve", "check_port", "PortInUse"]


def create_app(model_path, sessions_root=USER_SESSIONS, shipped_root=SHIPPED_SESSIONS):
    """A page factory for ``pn.serve``: one DashboardSession per browser session."""
    from panel.io.callbacks import PeriodicCallback

    def page():
        ds = DashboardSession(model_path, sessions_root, shipped_root)
        # the worker's events, 10 times a second: not a "busy" event of the page (that
        # bookkeeping cost more than the poll) and not logged (10 log records a second)
        cb = PeriodicCallback(callback=ds.poll, period=100, background=True, log=False)
        cb.start()
        pn.state.on_session_destroyed(lambda ctx: (cb.stop(), ds.close()))
        return ds.layout()

    return page


class PortInUse(RuntimeError):
    """The server's port is taken; the message says which and how to choose another."""


def check_port(address: str, port: int) -> None:
    """Refuse a port another process listens on, before anything is started or announced."""
    import errno
    import socket

    if not port:
        return
    try:
        infos = socket.getaddrinfo(address, port, type=socket.SOCK_STREAM)
    except OSError:
        return  # an address that does not resolve: the server's own error says so
    family, _, _, _, sockaddr = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds
        try:
            s.bind(sockaddr)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise PortInUse(
                    f"port {port} on {address} is in use (another workbench?); start this one "
                    f"on another port, e.g. --port {port + 1 if port < 65535 else 5007}"
                ) from None
            raise


def serve(
    model_path,
    sessions_root=USER_SESSIONS,
    port=5006,
    address="127.0.0.1",
    show=False,
    password=None,
    shipped_root=SHIPPED_SESSIONS,
):
    """Start the Panel server (binds ``address``, 127.0.0.1 by default); with ``password``
    every page asks for it first (Panel's basic auth, cookies signed with a fresh secret).
    Sessions are saved in ``sessions_root``; the shipped ones (``shipped_root``) are listed
    beside them."""
    import secrets
    import signal
    import socket
    import sys

    check_port(address, port)
    # a terminated server runs its exit handlers (they stop the rerun viewers it started)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    pn.extension(notifications=False)
    start_fork_server()  # the workers' fork server imports the solver while the page loads
    origins = [f"{address}:{port}", f"localhost:{port}", f"127.0.0.1:{port}"]
    auth = {}
    if password is not None:
        from .login import install

        install(password)  # checked as a password (never a file name), failures rate-limited
        auth = {"basic_auth": password, "cookie_secret": secrets.token_urlsafe(32)}
        hosts = {socket.gethostname(), socket.getfqdn()}
        try:
            hosts.update(socket.gethostbyname_ex(socket.gethostname())[2])
        except OSError:
            pass
        origins += [
            f"{h}:{port}" for h in sorted(hosts)
        ]  # the page reached by this machine's name or address
    print(f"feeder workbench at http://{address}:{port}", flush=True)
    pn.serve(
        {"/": create_app(model_path, sessions_root, shipped_root)},
        port=port,
        address=address,
        websocket_origin=origins,
        show=show,
        title="Feeder workbench",
        threaded=False,
        **auth,
    )
