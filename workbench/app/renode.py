"""A new beam-element count N_b for the node-bound entries of a design: each keeps its place.

Node n (1-based) of N_b elements sits at x = (n - 1) L / N_b along the tray.  With N_b' elements
an entry bound to a node -- a support, an actuator, a nodal mass, an imposed output or a
coordinate of interest (y_n, phi_n), a DSM variable on a nodal mass -- moves to the node
nearest its place, so a finer mesh of the same tray is the same feeder.  The nodal masses
get one field per new node; a mass keeps its value at its new node (masses meeting at one
node add up).
"""

from __future__ import annotations

import math
import re

__all__ = ["renode", "relabel", "renoded"]

_NODE_LABEL = re.compile(r"(y|phi)([0-9]+)")


def renode(node: int, old: int, new: int) -> int:
    """The node of ``new`` elements nearest the place of ``node`` on ``old`` elements."""
    return int(math.floor((node - 1) * new / old + 0.5)) + 1


def relabel(label: str, old: int, new: int) -> str:
    """A coordinate's label (``y3``, ``phi3``; others unchanged) on the new mesh."""
    m = _NODE_LABEL.fullmatch(label)
    return f"{m[1]}{renode(int(m[2]), old, new)}" if m else label


def _every(labels, old: int) -> bool:
    """Whether ``labels`` names every y (or every phi) of the old mesh that it names any of."""
    for kind in ("y", "phi"):
        have = {x for x in labels if _NODE_LABEL.fullmatch(x) and x.startswith(kind)}
        if have and have != {f"{kind}{n}" for n in range(1, old + 2)}:
            return False
    return True


def renoded(values: dict, old: int, new: int) -> dict:
    """The state's node-bound lists (``supports``, ``actuators``, ``nodal_masses``,
    ``outputs``, ``interest``, ``dsm_table``) for ``new`` elements instead of ``old``."""
    out = {}
    for key in ("supports", "actuators"):
        out[key] = [
            {**r, "node": renode(r["node"], old, new)} if r.get("node") is not None else dict(r)
            for r in values[key]
        ]
    masses = list(values["nodal_masses"])
    if len(masses) == old + 1:  # one per old node (a list already for the new mesh stays)
        out["nodal_masses"] = [0.0] * (new + 1)
        for n, m in enumerate(masses, start=1):
            out["nodal_masses"][renode(n, old, new) - 1] += float(m)
    else:
        out["nodal_masses"] = masses
    out["outputs"] = [relabel(x, old, new) for x in values["outputs"]]
    interest = list(values["interest"])
    if _every(interest, old):  # every node's y (phi) of interest: every new node's
        kinds = [k for k in ("y", "phi") if any(x.startswith(k) for x in interest)]
        rest = [x for x in interest if not _NODE_LABEL.fullmatch(x)]
        out["interest"] = [f"{k}{n}" for k in kinds for n in range(1, new + 2)] + rest
    else:
        out["interest"] = list(dict.fromkeys(relabel(x, old, new) for x in interest))
    out["dsm_table"] = [
        {**r, "target": renode(r["target"], old, new)}
        if r.get("kind") == "nodal_mass" and isinstance(r.get("target"), int)
        else dict(r)
        for r in values["dsm_table"]
    ]
    return out
