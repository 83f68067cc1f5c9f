"""``workbench serve | view | record``: the dashboard, the 3D view and the rerun recording."""

from __future__ import annotations

import sys

from ..modelfile import load_model
from ..parsing import CliError
from .common import _bad_arrays


def cmd_record(args) -> int:
    from ..app.recording import record_session

    with _bad_arrays(args.path):
        paths = record_session(args.path, args.run)
    if not paths:
        raise CliError(f"{args.path}: no solve or study run with time series to record")
    for p in paths:
        print(f"wrote {p}")
    return 0


# ----------------------------------------------------------------------- view
def scene_entries(sess):
    """(name, design, t, z) of a session's latest solve or study run with time series."""
    from ..app.scene import run_entries

    for run in reversed(sess.runs):
        entries = run_entries(run.kind, run.arrays, run.design(), name=run.id)
        if entries:
            return entries
    return []


def scene_parts_of(sess) -> dict:
    """The conveyed parts of the run ``scene_entries`` shows."""
    from ..app.scene import run_entries, scene_parts

    for run in reversed(sess.runs):
        if run_entries(run.kind, run.arrays, run.design(), name=run.id):
            return scene_parts(run.kind, run.arrays, name=run.id)
    return {}


def cmd_view(args) -> int:
    import time

    from ..app.scene import TrayScene
    from ..sessions import load_session

    with _bad_arrays(args.path):
        entries = scene_entries(load_session(args.path))
    if not entries:
        raise CliError(f"{args.path}: no solve or study run with time series to show")
    scene = TrayScene(host=args.address, port=args.port)
    scene.show(entries)
    scene.show_parts(scene_parts_of(load_session(args.path)))  # the conveyed parts of the same run
    print(f"3D view at {scene.url} (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(1)
    except KeyboardInterrupt:
        scene.stop()
    return 0


# ---------------------------------------------------------------------- serve
def _is_loopback(address: str) -> bool:
    import ipaddress

    if address == "localhost":
        return True
    try:
        return ipaddress.ip_address(address).is_loopback
    except ValueError:
        return False  # a host name: treated as reachable from elsewhere


def serve_password(args) -> str | None:
    """The dashboard's password (``--password-file`` or ``WORKBENCH_PASSWORD``); required off
    loopback, with a warning printed."""
    import os

    from ..modelfile import read_limited

    pw = None
    if getattr(args, "password_file", None):
        lines = read_limited(args.password_file, 4096).splitlines()
        pw = lines[0].strip() if lines else ""
    elif os.environ.get("WORKBENCH_PASSWORD") is not None:
        pw = os.environ["WORKBENCH_PASSWORD"]
    if pw is not None and len(pw) < 8:
        raise CliError("serve: the password must have at least 8 characters")
    if not _is_loopback(args.address):
        if pw is None:
            raise CliError(
                f"serve --address {args.address}: off loopback the dashboard needs a password "
                "(--password-file FILE or the WORKBENCH_PASSWORD environment variable)"
            )
        print(
            f"workbench serve: warning: serving on {args.address}: reachable from other machines; "
            "a password is asked "
            "(Panel's basic auth) but the traffic is plain HTTP: use a trusted network or put TLS "
            "in front",
            file=sys.stderr,
        )
    return pw


def cmd_serve(args) -> int:
    password = serve_password(args)  # refused off loopback without one, before anything starts
    from ..app.server import USER_SESSIONS, PortInUse, serve

    load_model(args.model)  # a bad model file is refused before the server starts
    # the workers keep their cold redefinitions in the user's cache (``store``): a design solved
    # before, even by another server, is not searched again; WORKBENCH_CACHE_DIR="" turns it off
    import os

    from ..store import ENV as STORE_ENV
    from ..store import user_cache_dir

    if STORE_ENV not in os.environ:
        os.environ[STORE_ENV] = str(user_cache_dir())
    kw = {"password": password} if password is not None else {}
    try:
        serve(
            args.model,
            sessions_root=args.sessions_root or USER_SESSIONS,
            port=args.port,
            address=args.address,
            show=args.show,
            **kw,
        )
    except PortInUse as exc:
        raise CliError(str(exc)) from None
    return 0
