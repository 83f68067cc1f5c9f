"""The dashboard's login (Panel's basic auth), made safe to expose.

* The password is compared with the one given, in constant time, and never taken for a file
  name (Panel reads ``basic_auth`` as a credentials file when it names an existing file: a
  ``WORKBENCH_PASSWORD`` that happened to be a path made every login fail with HTTP 500).
* Failed logins are rate-limited per client address: after :data:`FREE_FAILURES` failures
  each further attempt waits twice as long as the last (from 1 s, at most :data:`MAX_WAIT_S`),
  answered with HTTP 429 and ``Retry-After`` without checking the password; a success clears
  the count.

:func:`install` patches Panel's ``BasicLoginHandler`` in the server's process (the entry point
sets process policy; importing this module changes nothing).
"""

from __future__ import annotations

import hmac
import math
import threading
import time

FREE_FAILURES = 5
MAX_WAIT_S = 60.0
FORGET_S = 600.0  # a client's failures are forgotten after this long without one


class LoginLimiter:
    """Failed logins per client address, and how long each must wait before its next try."""

    def __init__(self, clock=time.monotonic, free: int = FREE_FAILURES, cap: float = MAX_WAIT_S):
        self.clock, self.free, self.cap = clock, free, cap
        self._failures: dict[str, tuple[int, float]] = {}  # address -> (count, last failure)
        self._lock = threading.Lock()

    def wait(self, client: str) -> float:
        """Seconds ``client`` must still wait before a login attempt is checked (0: now)."""
        with self._lock:
            n, last = self._failures.get(client, (0, 0.0))
            now = self.clock()
            if n and now - last > FORGET_S:
                del self._failures[client]
                return 0.0
            if n < self.free:
                return 0.0
            delay = min(self.cap, 2.0 ** (n - self.free))
            return max(0.0, last + delay - now)

    def failed(self, client: str) -> None:
        with self._lock:
            n, _ = self._failures.get(client, (0, 0.0))
            self._failures[client] = (n + 1, self.clock())
            if len(self._failures) > 10_000:  # many addresses: forget the oldest half
                for k, _ in sorted(self._failures.items(), key=lambda kv: kv[1][1])[:5000]:
                    del self._failures[k]

    def succeeded(self, client: str) -> None:
        with self._lock:
            self._failures.pop(client, None)


def install(password: str, limiter: LoginLimiter | None = None) -> LoginLimiter:
    """Make Panel's basic-auth login check ``password`` in constant time (never as a file
    name) and rate-limit failures per client address; returns the limiter."""
    from panel.auth import BasicLoginHandler

    limiter = LoginLimiter() if limiter is None else limiter
    expected = password.encode("utf-8")
    real_post = getattr(BasicLoginHandler.post, "__wrapped__", BasicLoginHandler.post)

    def _validate(self, username, given):
        ok = hmac.compare_digest(str(given).encode("utf-8"), expected)
        client = self.request.remote_ip or "?"
        (limiter.succeeded if ok else limiter.failed)(client)
        return ok

    def post(self):
        wait = limiter.wait(self.request.remote_ip or "?")
        if wait > 0:
            self.set_status(429)
            self.set_header("Retry-After", str(math.ceil(wait)))
            self.finish(f"too many failed logins from this address: retry in {math.ceil(wait)} s")
            return None
        return real_post(self)

    post.__wrapped__ = real_post
    BasicLoginHandler._validate = _validate
    BasicLoginHandler.post = post
    return limiter
