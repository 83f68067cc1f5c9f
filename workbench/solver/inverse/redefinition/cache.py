"""A cache of redefinitions by the content of what they depend on (Eqs. 1, 5, 11, settings).

The redefinition is a function of the design, so the cache only saves time."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from ...model.assembly import MechanicalSystem
from ...model.content import content_hash
from .result import Redefinition

__all__ = ["RedefinitionCache", "redefinition_key"]


def redefinition_key(
    system: MechanicalSystem,
    S: np.ndarray,
    omega: float,
    gains,
    shape_coefficients,
    settings: dict,
    context=None,
) -> str:
    """Content hash of everything a redefinition (Eqs. 8-9) depends on.

    Parameters
    ----------
    system : MechanicalSystem
        M, C, K, B and the labels (Eq. 1).
    S : ndarray [N_A x N]
        The outputs' map (Eq. 5).
    omega, gains, shape_coefficients
        The reference's fundamental [rad/s], amplitudes and shape coefficients (Eq. 11).
    settings : dict
        The search's settings.
    context : object, optional
        What a caller's time-domain ``select`` depends on (e.g. the reference and the
        run's grid).

    Returns
    -------
    str
        SHA-256, hex: arrays by their bytes, dataclasses field by field, floats exactly.
    """
    return content_hash(
        (
            system.M,
            system.C,
            system.K,
            system.B,
            system.labels,
            system.forces,
            S,
            float(omega),
            np.asarray(gains, float),
            np.asarray(shape_coefficients),
            settings,
            context,
        )
    )


class RedefinitionCache:
    """Redefinitions already computed (at most ``size``, the least recently used dropped), by
    ``redefinition_key``, and the study's DSM selections by the design's content.  In memory
    only; the dashboard's worker keeps one between jobs, with the last solves' figures.
    ``hits`` and ``misses`` count the lookups.  A hit is the same result a computation would
    give (the construction is a function of its inputs), so nothing depends on what was
    computed before."""

    def __init__(self, size: int = 64):
        self.size = int(size)
        self._store: OrderedDict[str, Redefinition] = OrderedDict()
        self.hits = self.misses = 0
        self.modifications: OrderedDict[str, object] = OrderedDict()
        self.solved: OrderedDict[str, object] = OrderedDict()

    def __len__(self) -> int:
        return len(self._store)

    # the study's DSM selections (``dsm.selection.cached_selection``), by the design's content hash
    SELECTIONS = 16

    def get_selection(self, key: str):
        """The DSM selection kept for the design whose content hash is ``key``, or None."""
        hit = self.modifications.get(key)
        if hit is not None:
            self.modifications.move_to_end(key)
        return hit

    def has_selection(self, key: str) -> bool:
        return key in self.modifications

    def put_selection(self, key: str, selection) -> None:
        """Keep ``selection`` (at most ``SELECTIONS``, the least recently used dropped)."""
        self.modifications[key] = selection
        self.modifications.move_to_end(key)
        while len(self.modifications) > self.SELECTIONS:
            self.modifications.popitem(last=False)

    # the figures of the last causal solves (``dsm.study``: a trade-off after a study solves
    # neither its original nor its unbounded modification again), by the design's content hash
    SOLVED = 8

    def get_solved(self, key: str):
        """The figures of the solve of the design whose content hash is ``key``, or None."""
        return self.solved.get(key)

    def put_solved(self, key: str, figures) -> None:
        """Keep ``figures`` (at most ``SOLVED``, the oldest dropped)."""
        self.solved[key] = figures
        self.solved.move_to_end(key)
        while len(self.solved) > self.SOLVED:
            self.solved.popitem(last=False)

    def get(self, key: str) -> Redefinition | None:
        red = self._store.get(key)
        if red is None:
            self.misses += 1
            return None
        self.hits += 1
        self._store.move_to_end(key)
        return red

    def put(self, key: str, red: Redefinition) -> None:
        self._store[key] = red
        self._store.move_to_end(key)
        while len(self._store) > self.size:
            self._store.popitem(last=False)

    def keys(self) -> list:
        """The keys held, least recently used first."""
        return list(self._store)

    def entries(self, exclude=()) -> list:
        """(key, redefinition) pairs held, least recently used first, but those in
        ``exclude`` (say the keys a forked helper's copy held at its start)."""
        skip = set(exclude)
        return [(k, r) for k, r in self._store.items() if k not in skip]

    def absorb(self, entries) -> None:
        """Store ``entries`` ((key, redefinition) pairs, e.g. a helper's new ones) in order,
        as ``put`` does."""
        for k, r in entries:
            self.put(k, r)
