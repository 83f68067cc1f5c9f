"""One solve of one design: the causal chain or a yardstick, verified (SPEC §3-5, Fig. 2).

``solve`` builds the design's system (``assemble``, Eq. 1) and its reference (eta_des,
SPEC §2) once and hands them to the method asked for:

* ``"causal"``, the paper's chain (``causal.solve_causal``): output redefinition
  (Eqs. 8-9) -> causal inversion (Eqs. 9, 6, 10) -> verification simulation (Eq. 1) ->
  metrics (Table 2);
* a yardstick (``methods.solve_yardstick``): the exact periodic inverse
  (``"periodic"``), the best-uniformity forces (``"uniform"``) or the least-squares forces
  from rest (``"optimal"``), verified the same way.

``solve`` never raises for a design that is valid but cannot be inverted: it returns a
:class:`SolveResult` with ``success`` False and the reason in ``message``.
"""

from __future__ import annotations

import time

from ..inverse.redefinition import Redefinition
from ..model.assembly import assemble
from ..model.design import FeederDesign
from ..model.reference import Reference
from . import METHODS
from .causal import solve_causal
from .executor import Spawn
from .methods import solve_yardstick
from .motion import motion_drive
from .verification import (
    SolveResult,
    last_period_check,
    rk4_stable,
    steady_from_errors,
    steady_state_figures,
)

__all__ = [
    "METHODS",
    "SolveResult",
    "YARDSTICKS",
    "last_period_check",
    "motion_drive",
    "rk4_stable",
    "solve",
    "steady_from_errors",
    "steady_state_figures",
]

YARDSTICKS = tuple(m for m in METHODS if m != "causal")


def solve(
    design: FeederDesign,
    *,
    method: str = "causal",
    integrator: str | None = None,
    redefinition: Redefinition | None = None,
    cache=None,
    progress=None,
    spawn: Spawn | None = None,
) -> SolveResult:
    """Make the forces of ``design`` by ``method`` and verify them by simulation (Eq. 1).

    Parameters
    ----------
    design : FeederDesign
        The design.
    method : str
        ``"causal"`` (the paper's chain, Eqs. 1-10) or a yardstick: ``"periodic"`` (exact
        periodic inverse), ``"uniform"`` (best-uniformity forces) or ``"optimal"``
        (least-squares forces from rest).
    integrator : str, optional
        ``"exact"`` or ``"rk4"`` instead of ``design.simulation.integrator``.
    redefinition : Redefinition, optional
        Causal only: a computed redefinition (Eqs. 8-9) to reuse.
    cache : RedefinitionCache, optional
        Causal only: returns the redefinition of a design already solved (the same result).
    progress : callable, optional
        Causal only: ``progress(event)`` receives the redefinition's progress events
        (``redefinition.output_redefinition``).
    spawn : Spawn, optional
        Causal only: ``spawn(fn, *args) -> Handle`` (``executor``) verifies the fallback's
        alternatives side by side (the same result); None runs everything inline.
        ``workbench.forking.fork_spawn`` is one.

    Returns
    -------
    SolveResult
        Built once; ``success`` False with the reason in ``message`` when the design cannot
        be inverted.

    Raises
    ------
    ValueError
        An unknown ``method``.

    Examples
    --------
    >>> from workbench.modelfile import load_model
    >>> res = solve(load_model("models/paper-feeder.toml"))
    >>> res.success, res.redefinition.drive
    (True, 'motion')
    >>> bool(res.metrics.errors["y2"]["rms"] < 2.51e-6)  # 10x below the paper's 2.51e-5 m
    True
    """
    if method not in METHODS:
        raise ValueError(f"method: one of causal, {', '.join(YARDSTICKS)}; got {method!r}")
    t0 = time.perf_counter()
    system = assemble(design)
    ref = Reference(design.reference)
    integrator = integrator or design.simulation.integrator
    if method != "causal":
        return solve_yardstick(design, system, ref, method, integrator, started=t0)
    return solve_causal(
        design,
        system,
        ref,
        integrator,
        redefinition=redefinition,
        cache=cache,
        progress=progress,
        spawn=spawn,
        started=t0,
    )
