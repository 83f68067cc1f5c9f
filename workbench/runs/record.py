"""The run's frozen record, and the names of the solve methods and trade-off bounds."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from ..solver.pipeline import METHODS

# bounds on the modified design's NMP floor (x the original's) of a trade-off
DEFAULT_RATIOS = (None, 4.0, 3.0, 2.0, 1.5)

__all__ = ["DEFAULT_RATIOS", "METHODS", "RunRecord"]  # METHODS: the solver's one registry


# ------------------------------------------------------------------ the record
@dataclass(frozen=True)
class RunRecord:
    """What a run leaves behind, as a session stores it.

    ``kind`` one of :data:`RUN_KINDS`; ``settings`` the run settings it was made with (what a
    replay needs to recompute it); ``status`` ``"ok"`` or ``"failed"``; ``message`` one line;
    ``timings`` [s]; ``summary`` the run's JSON document (``reports``); ``arrays`` its series
    (:data:`SERIES_KEYS`, per design prefix) and design changes (``p``, ``z_f``).
    """

    kind: str
    settings: dict = field(default_factory=dict)
    status: str = "ok"
    message: str = ""
    timings: dict = field(default_factory=dict)
    summary: dict = field(default_factory=dict)
    arrays: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def as_dict(self) -> dict:
        """Plain values (what crosses the worker's queue: no objects of ours are pickled)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, doc: dict) -> RunRecord:
        return cls(**{f.name: doc[f.name] for f in fields(cls) if f.name in doc})
