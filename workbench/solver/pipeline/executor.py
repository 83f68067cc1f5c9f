"""The executor protocol: how the solver runs independent pieces side by side.

A solver function that can run pieces beside each other (the causal chain's alternatives, the
study's two designs, the DSM's objectives) takes an optional ``spawn``: ``spawn(fn, *args)``
starts ``fn(*args)`` and returns a :class:`Handle`; ``spawn=None`` runs everything inline.
The solver holds no process policy: ``workbench.forking.fork_spawn`` is the spawn the entry
points pass, and :func:`inline_spawn` the one that computes in this process.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

__all__ = ["Handle", "Inline", "Spawn", "inline_spawn"]


@runtime_checkable
class Handle(Protocol):
    """A computation ``fn(*args)`` a :data:`Spawn` started.

    ``result()`` returns ``fn(*args)`` (re-raising its exception, computed in this process if
    need be); ``cancel()`` stops what still runs (when the caller no longer wants the answer);
    ``parent_idle()`` says this process only waits for the answer now (a hint; a no-op where
    nothing uses it).
    """

    def result(self) -> Any: ...

    def cancel(self) -> None: ...

    def parent_idle(self) -> None: ...


Spawn = Callable[..., Handle]
"""``spawn(fn, *args) -> Handle``."""


class Inline:
    """``fn(*args)`` computed in this process when its result is asked for."""

    def __init__(self, fn: Callable, args: tuple):
        self.fn, self.args = fn, args

    def result(self) -> Any:
        return self.fn(*self.args)

    def cancel(self) -> None:
        """Nothing runs before ``result()``: nothing to stop."""

    def parent_idle(self) -> None:
        """Nothing waits for this process: nothing to tell."""


def inline_spawn(fn: Callable, *args) -> Inline:
    """The :data:`Spawn` that computes ``fn(*args)`` here, at ``result()``.

    Parameters
    ----------
    fn : callable
        The computation.
    *args
        Its arguments.

    Returns
    -------
    Inline
        A :class:`Handle`.

    Examples
    --------
    >>> h = inline_spawn(divmod, 7, 2)
    >>> isinstance(h, Handle), h.result()
    (True, (3, 1))
    """
    return Inline(fn, args)
