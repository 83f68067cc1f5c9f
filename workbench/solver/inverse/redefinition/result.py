"""What an output redefinition (Eqs. 8-9) returns, and the pole bound an integrator follows."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..internal import InternalDynamics
from ..partition import OutputMap

__all__ = [
    "POLE_SAFETY",
    "RK4_REAL_LIMIT",
    "Redefinition",
    "integrator_pole_bound",
    "spillover",
]

RK4_REAL_LIMIT = 2.785  # RK4's stability region on the negative real axis: |h lambda| <= 2.785
POLE_SAFETY = 0.9  # share of that limit a pole may use (the pipeline's RK4 check keeps the rest)


def integrator_pole_bound(
    ts: float, integrator: str = "rk4", plant_fastest: float | None = None
) -> float:
    """Bound on |pole| [rad/s] of the stabilized internal dynamics (Eq. 9) the step follows.

    Parameters
    ----------
    ts : float
        The integration step [s] (positive).
    integrator : {"rk4", "exact"}
        The integrator of the inversion and the verification.
    plant_fastest : float, optional
        The fastest pole |lambda| of Eq. 1 [rad/s] (used by "exact").

    Returns
    -------
    float
        The bound [rad/s].

    Notes
    -----
    ``"rk4"``: RK4 is stable on x' = lambda x for real h lambda >= -2.785 (and up to 2.83
    along the imaginary axis; ``min_damping`` keeps fast poles off that axis); the bound
    takes ``POLE_SAFETY`` = 0.9 of the real-axis limit, 0.9 x 2.785 / ts ~ 2.5 / ts (the
    figure of the pipeline's "ts too long" message).
    ``"exact"``: the zero-/first-order-hold discretization is stable for any pole, but the
    grid resolves a pole only while it decays by at most e^(-2 pi) per step: 2 pi / ts; and
    the internal dynamics need not be slower than the feeder itself, which that integrator
    follows exactly: the bound is max(2 pi / ts, 1.01 x ``plant_fastest``) (the fastest
    pole of Eq. 1, when given).
    Halving ``ts`` doubles the bound.
    """
    if not ts > 0:
        raise ValueError(f"simulation.ts: must be positive, got {ts!r}")
    if integrator == "rk4":
        return POLE_SAFETY * RK4_REAL_LIMIT / float(ts)
    if integrator == "exact":
        return max(2.0 * np.pi / float(ts), 1.01 * float(plant_fastest or 0.0))
    raise ValueError(f"simulation.integrator: one of 'rk4', 'exact', got {integrator!r}")


@dataclass(frozen=True)
class Redefinition:
    """Outcome of the output redefinition (Eqs. 8-9).

    ``S_tilde`` is the N_A x N physical map of the fictitious output (S itself when no
    redefinition was needed); ``internal`` the internal dynamics of Eq. 9 used for the
    inversion; ``exact`` the exact one (Eq. 7).  ``spillover`` lists, for every stable finite
    exact pole, the nearest stabilized pole and the distance relative to |pole|.
    ``predicted_error`` holds the steady-state error phasors of the real outputs per harmonic
    ``orders``, ``predicted_rms`` their RMS per output [m or rad], ``steady_s`` those
    harmonics' s = j k w_F and ``steady_z`` the chain's steady motion there [len(orders) x N]
    (Eq. 1 in the frequency domain); ``check_rms``, when asked for, the predicted steady
    error RMS per output over harmonics 0..``check_harmonics`` (all the yardsticks carry).
    ``zeros`` lists the assignment, one entry per eigenvalue w of the restricted pencil
    (``zeros.py``): the exact output's w (None when infinite), the assigned w and whether it
    was kept or moved.
    ``force_gain`` is the high-frequency gain from eta~'' to the forces [kg] and
    ``force_gain_bound`` its bound.  ``drive`` is "outputs" (Eq. 9 driven by eta_des) or
    "motion" (by eta~_des = S~ z*(t), z* the exact periodic motion over ``drive_harmonics``
    harmonics of ``drive_omega`` [rad/s], or the yardsticks' count when None).  ``bound``
    says which pole bound held and ``fallback`` why a fallback was taken ("" when none).
    ``cached``: taken from a ``RedefinitionCache`` (``seconds`` is then the lookup's).
    ``modes`` (N x N_U) and ``modal_w``: the assigned kernel's eigenvectors and their w, in
    which Eq. 9 decouples into scalar modes (None for the exact, manual and collocated maps).
    """

    success: bool
    message: str
    mode: str
    S_tilde: np.ndarray
    fictitious_map: OutputMap | None
    internal: InternalDynamics | None
    exact: InternalDynamics
    orders: np.ndarray
    predicted_error: np.ndarray
    predicted_rms: np.ndarray
    spillover: list = field(default_factory=list)
    seconds: float = 0.0
    evaluations: int = 0
    zeros: tuple = ()
    force_gain: float = float("nan")
    force_gain_bound: float = float("nan")
    drive_harmonics: int | None = None
    drive_omega: float | None = None
    modes: np.ndarray | None = None
    modal_w: np.ndarray | None = None
    cached: bool = False
    drive: str = "outputs"
    max_pole: float = float("nan")
    bound: str = ""
    fallback: str = ""
    steady_s: np.ndarray | None = None
    steady_z: np.ndarray | None = None
    check_harmonics: int | None = None
    check_rms: np.ndarray | None = None

    @property
    def exact_poles(self) -> np.ndarray:
        return self.exact.poles

    modal_poles: np.ndarray | None = None

    @property
    def stabilized_poles(self) -> np.ndarray:
        """Eq. 9's poles: the assigned pairs when the zeros were assigned (exact by
        construction), else those of its q_U form."""
        if self.modal_poles is not None:
            return self.modal_poles
        return self.internal.poles if self.internal is not None else np.array([], complex)


def spillover(exact_poles: np.ndarray, stabilized: np.ndarray) -> list:
    """For every stable exact pole (Eq. 7), the nearest stabilized one (Eq. 9) and their
    distance relative to |pole|."""
    out = []
    for p in exact_poles:
        if p.real >= 0 or stabilized.size == 0:
            continue
        j = int(np.argmin(np.abs(stabilized - p)))
        out.append(
            {
                "exact": complex(p),
                "stabilized": complex(stabilized[j]),
                "relative_shift": float(abs(stabilized[j] - p) / abs(p)),
            }
        )
    return out
