"""The command-line values the CLI and the dashboard both parse: tolerances and sweep grids."""

from __future__ import annotations

import numpy as np


class CliError(Exception):
    """Bad input detected by a command: printed as one line, exit code 2."""


def _budget():
    from .solver.model import budget

    return budget


def _parse_tolerances(items) -> dict:
    """``NAME=PCT`` (``kx=5%``, ``stiffness=2``: percent) -> {NAME: fraction}."""
    out = {}
    for item in items or []:
        name, eq, pct = item.partition("=")
        name, pct = name.strip(), pct.strip().rstrip("%").strip()
        if not eq or not name or not pct:
            raise CliError(f"--tolerance: {item!r} is not NAME=PCT (e.g. kx=5% or stiffness=2%)")
        try:
            v = float(pct)
        except ValueError:
            raise CliError(f"--tolerance {name}: {pct!r} is not a percentage") from None
        lo, hi = _budget().CLI_LIMITS["--tolerance"]
        if not np.isfinite(v) or not lo <= v <= hi:
            raise CliError(
                f"--tolerance {name}: must be a percentage in [{lo:g}, {hi:g}], got {pct}"
            )
        if name in out:
            raise CliError(f"--tolerance: {name} is given twice")
        out[name] = v / 100.0
    if not out:
        raise CliError(
            "--tolerance: give at least one NAME=PCT (a parameter such as kx, ka2, EI, or a group: "
            "stiffness, mass, damping)"
        )
    return out


def _parse_vary(items) -> list:
    """``NAME=LO:HI:N`` -> [(NAME, LO, HI, N)]."""
    out = []
    for item in items or []:
        name, eq, rng = item.partition("=")
        parts = rng.split(":")
        if not eq or not name.strip() or len(parts) != 3:
            raise CliError(f"--vary: {item!r} is not NAME=LO:HI:N (e.g. kx=1.2e5:2.4e5:5)")
        try:
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise CliError(
                f"--vary {name.strip()}: {rng!r}: LO and HI must be numbers and N an integer"
            ) from None
        if not (np.isfinite(lo) and np.isfinite(hi)) or n < 1:
            raise CliError(f"--vary {name.strip()}: LO and HI must be finite and N at least 1")
        top = _budget().CLI_LIMITS["--vary N"][1]
        if n > top:
            raise CliError(f"--vary {name.strip()}: N = {n} is more than the {top} points allowed")
        out.append((name.strip(), lo, hi, n))
    if not out:
        raise CliError("--vary: give at least one NAME=LO:HI:N")
    points = int(np.prod([v[3] for v in out]))
    top = _budget().CLI_LIMITS["sweep.points"][1]
    if points > top:
        raise CliError(f"--vary: the grid has {points} points, more than the {top} a sweep may run")
    return out
