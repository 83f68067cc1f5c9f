"""The dashboard's login (app/login.py): the password is compared as a password even when it
names an existing file, and failed logins are rate-limited per client address (HTTP 429)."""

import asyncio
import http.client
import threading
import urllib.parse

import pytest

from workbench.app.login import LoginLimiter, install


class Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def test_the_limiter_lets_a_few_failures_pass_then_doubles_the_wait():
    clock = Clock()
    lim = LoginLimiter(clock=clock, free=3, cap=8.0)
    for _ in range(3):
        assert lim.wait("a") == 0.0
        lim.failed("a")
    assert lim.wait("a") == 1.0 and lim.wait("b") == 0.0  # another address is not held
    lim.failed("a")
    assert lim.wait("a") == 2.0
    for _ in range(10):
        lim.failed("a")
    assert lim.wait("a") == 8.0  # capped
    clock.t += 8.0
    assert lim.wait("a") == 0.0
    lim.succeeded("a")
    lim.failed("a")
    assert lim.wait("a") == 0.0  # a success cleared the count


@pytest.fixture
def login_server(tmp_path):
    """Panel's real login handler, patched by ``install``, on a tornado server in a thread."""
    import tornado.web
    from panel.auth import BasicLoginHandler

    saved = (BasicLoginHandler._validate, BasicLoginHandler.post)
    secret_file = tmp_path / "not-credentials.json"
    secret_file.write_text("notes, not JSON")  # Panel would parse a file the password names
    password = str(secret_file)
    limiter = install(password, LoginLimiter(free=3))
    ready, box = threading.Event(), {}

    def run():
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        app = tornado.web.Application([(r"/login", BasicLoginHandler)], cookie_secret="s" * 32)
        server = app.listen(0, "127.0.0.1")
        box["port"] = next(iter(server._sockets.values())).getsockname()[1]
        box["loop"] = loop
        ready.set()
        loop.run_forever()
        server.stop()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    ready.wait(10)
    yield box["port"], password, limiter
    box["loop"].call_soon_threadsafe(box["loop"].stop)
    t.join(5)
    BasicLoginHandler._validate, BasicLoginHandler.post = saved


def _post(port, password):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    body = urllib.parse.urlencode({"username": "u", "password": password})
    c.request("POST", "/login", body, {"Content-Type": "application/x-www-form-urlencoded"})
    r = c.getresponse()
    r.read()
    return r.status, r.getheader("Location") or "", r.getheader("Retry-After")


def test_a_password_naming_a_file_logs_in_and_failures_are_held(login_server):
    port, password, limiter = login_server
    status, where, _ = _post(port, password)
    assert status == 302 and "error" not in where  # logged in, not HTTP 500
    for _ in range(3):
        status, where, _ = _post(port, "wrong-password")
        assert status == 302 and "error=" in where
    status, _, retry = _post(port, password)  # even the right one waits now
    assert status == 429 and retry == "1"
    limiter.succeeded("127.0.0.1")
    assert _post(port, password)[0] == 302
