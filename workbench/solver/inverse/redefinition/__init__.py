"""Output redefinition (Eqs. 8-9): the fictitious output that makes Eq. 9 regular and stable.

- ``zeros``: the zeros of a position output as eigenvalues of a restricted pencil, and the
  pole limits as intervals of w;
- ``assignment``: the fictitious output by zero assignment in closed form;
- ``redefine``: one design's redefinition (exact, manual or assigned) and its figures;
- ``fallback``: the collocated output and the chain's steady state;
- ``cache``: results by the content of their inputs;
- ``result``: the ``Redefinition`` record and the integrator's pole bound.
"""

from .assignment import (
    Assignment,
    AssignmentError,
    assign_zeros,
    complement_map,
    motion_gain,
)
from .cache import RedefinitionCache, redefinition_key
from .fallback import collocated_redefinition, drive_phasors, steady_chain
from .redefine import force_gain, output_redefinition, translating_mass
from .result import POLE_SAFETY, RK4_REAL_LIMIT, Redefinition, integrator_pole_bound, spillover
from .zeros import PoleLimits, ZeroStructure, exact_zeros, pair_poles, pairs_poles

__all__ = [
    "POLE_SAFETY",
    "RK4_REAL_LIMIT",
    "Assignment",
    "AssignmentError",
    "PoleLimits",
    "Redefinition",
    "RedefinitionCache",
    "ZeroStructure",
    "assign_zeros",
    "collocated_redefinition",
    "complement_map",
    "drive_phasors",
    "exact_zeros",
    "force_gain",
    "integrator_pole_bound",
    "motion_gain",
    "output_redefinition",
    "pair_poles",
    "pairs_poles",
    "redefinition_key",
    "spillover",
    "steady_chain",
    "translating_mass",
]
