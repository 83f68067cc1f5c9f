"""Design sweeps: the whole solve or the study at each point of a grid of settings or parameters."""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..model.design import FeederDesign
from ..model.schema import DesignError
from .perturbation import (
    with_parameters,
)
from .robustness import table2_figures

__all__ = ["SweepProblem", "sweep_batch", "sweep_grid", "with_setting"]


# ------------------------------------------------------------------------ sweeps
SETTING_ALIASES = {"frequency": "reference.frequency_hz", "amplitude": "reference.amplitude"}


SETTING_SECTIONS = (
    "reference",
    "redefinition",
    "simulation",
    "dsm",
    "yardsticks",
    "beam",
    "damping",
)


def with_setting(design: FeederDesign, name: str, value: float) -> FeederDesign:
    """A validated copy with one setting or one physical parameter set to ``value``.

    Parameters
    ----------
    design : FeederDesign
        The design.
    name : str
        ``section.field`` (e.g. ``reference.frequency_hz``; ``frequency`` and ``amplitude`` are
        short for the reference's) or a physical parameter (``physical_parameters``' names, an
        absolute value).
    value : float
        The value.

    Returns
    -------
    FeederDesign
        The copy.

    Raises
    ------
    DesignError
        An unknown name or an invalid value, naming the field.
    """
    name = SETTING_ALIASES.get(name, name)
    if "." not in name:
        return with_parameters(design, {name: value})
    section, _, fieldname = name.partition(".")
    if section not in SETTING_SECTIONS:
        raise DesignError(
            name,
            f"unknown section {section!r} (one of {', '.join(SETTING_SECTIONS)}, or a physical "
            "parameter)",
        )
    sub = getattr(design, section)
    fields = {f.name: f for f in dataclasses.fields(sub)}
    if fieldname not in fields:
        raise DesignError(name, f"no such setting (the {section} settings: {', '.join(fields)})")
    current = getattr(sub, fieldname)
    if isinstance(current, bool) or not (isinstance(current, (int, float)) or current is None):
        raise DesignError(name, f"is not a number (it is {current!r}) and cannot be swept")
    if isinstance(current, int) and not isinstance(current, bool):
        if float(value) != round(float(value)):
            raise DesignError(name, f"takes integers, got {value:g}")
        value = int(round(float(value)))
    else:
        value = float(value)
    return replace(design, **{section: replace(sub, **{fieldname: value})})


def sweep_grid(vary: Sequence[tuple[str, float, float, int]]) -> list[dict[str, float]]:
    """The Cartesian product of ``(name, lo, hi, n)`` ranges, the first name varying slowest.

    Parameters
    ----------
    vary : sequence of (str, float, float, int)
        Per setting: its name, n values from lo to hi inclusive, evenly spaced.

    Returns
    -------
    list of dict
        One ``{name: value}`` per grid point.
    """
    axes = []
    for name, lo, hi, n in vary:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise DesignError(
                f"vary.{name}", f"the number of points must be a positive integer, got {n!r}"
            )
        if n == 1 and lo != hi:
            raise DesignError(f"vary.{name}", "one point needs LO = HI")
        axes.append([(name, float(x)) for x in np.linspace(lo, hi, n)])
    names = [a[0][0] for a in axes]
    if len(set(names)) != len(names):
        raise DesignError("vary", "a name is varied twice")
    return [dict(p) for p in itertools.product(*axes)]


@dataclass(frozen=True)
class SweepProblem:
    """A base design, the grid points and what runs at each: ``run`` ``"solve"`` (the causal
    chain, or ``method``) or ``"study"`` (DSM, then original against modified)."""

    design: FeederDesign
    points: tuple
    run: str = "solve"
    method: str = "causal"

    def __post_init__(self):
        if self.run not in ("solve", "study"):
            raise DesignError("run", f"must be 'solve' or 'study', got {self.run!r}")

    def design_at(self, i: int) -> FeederDesign:
        d = self.design
        for name, v in self.points[i].items():
            d = with_setting(d, name, v)
        return d


def _sweep_point(problem: SweepProblem, i: int) -> dict:
    t0 = time.perf_counter()
    out = {"index": int(i), "values": dict(problem.points[i])}
    try:
        design = problem.design_at(i)
        if problem.run == "solve":
            from ..pipeline.solving import solve

            res = solve(design, method=problem.method)
            out["success"], out["message"] = bool(res.success), res.message
            if res.success:
                out["summary"] = table2_figures(res.metrics, design.outputs, forces=True)
                if res.floor is not None:
                    out["summary"]["floor_e_eta"] = float(res.floor.rms)
        else:
            from ..dsm.study import run_study

            st = run_study(design)
            out["success"] = st.success
            out["message"] = (
                "original: " + st.original.message + " | modified: " + st.modified.message
            )
            if st.success:
                out["summary"] = {
                    w: {r["key"]: r[w] for r in st.table2} for w in ("original", "modified")
                }
                out["summary"]["variation_pct"] = {
                    r["key"]: (
                        None if not math.isfinite(r["variation_pct"]) else r["variation_pct"]
                    )
                    for r in st.table2
                }
                out["dsm_cost"] = st.dsm.cost_final
                out["p"] = {n: float(v) for n, v in zip(st.dsm.names, st.dsm.p, strict=True)}
    except Exception as exc:  # noqa: BLE001 - a failed point is data, reported with its values
        out["success"], out["message"] = False, f"{type(exc).__name__}: {exc}"
    out["seconds"] = time.perf_counter() - t0
    return out


def sweep_batch(problem: SweepProblem, indices: Sequence[int]) -> list[dict]:
    """Run the sweep points ``indices``: one record per point, failures included.

    Parameters
    ----------
    problem : SweepProblem
        The reference design, the grid and what to run at each point (the solve, SPEC §3, or
        the study, §5).
    indices : sequence of int
        The points.

    Returns
    -------
    list of dict
        Per point: its settings and figures, or the reason it failed.
    """
    return [_sweep_point(problem, i) for i in indices]
