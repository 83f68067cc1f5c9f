"""Dynamic structural modification of the internal dynamics, solved by homotopy (Eqs. 11-23).

For each of the N_H dominant harmonics k of eta_des (Eq. 11, amplitudes only: every desired
motion is gain * h(t), so harmonic k of all of them shares one phase, which drops out of the
undamped problem), the internal dynamics for harmonic motion (Eqs. 12-14) is the set of
unactuated rows of Eq. 3 at s = j k w_F without damping.  Written in physical coordinates
(Q is orthonormal, so this is Eq. 17 multiplied through):

    r_k(p, z_f) = Q_U^T [K - (k w_F)^2 M + Delta G_k(p)] z_k,
    z_k = [z_s,k^des ; z_f,k]                                            (Eqs. 17-20)

with Delta G_k(p) = Delta K(p) - (k w_F)^2 Delta M(p) (Eqs. 15-16, 18) linear in p because the
assembly is linear in every modifiable parameter, z_s,k^des the desired amplitudes of the
N_d coordinates of interest and z_f,k the unknown amplitudes of the others (bounded).  The
cost (Eq. 21, our reading of its weights) is

    f_nc = sum_k Omega_k |r_k|^2 + |Lambda p|^2 .

It is bilinear in (p, z_f).  The convex relaxation f_c drops the products Delta G_k(p) z_f,k
(the modification then acts only on the prescribed amplitudes), which makes it a bounded
linear least-squares problem.  The homotopy (Eq. 23) solves f = (1 - lambda) f_c + lambda f_nc
for lambda = 0, 1/n, ..., 1, each step warm-started from the previous one; lambda = 0 is
solved exactly (``scipy.optimize.lsq_linear``), the others by a bounded trust-region
least-squares solver with the analytic Jacobian.  M_mod = M + Delta M(p), K_mod = K + Delta K(p)
(Eq. 22) are the assembly of the modified design.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares, lsq_linear

from ..model.assembly import MechanicalSystem, assemble
from ..model.design import FeederDesign
from ..model.reference import Reference
from .problem import DSMProblem, ModificationBasis, dsm_problem

__all__ = ["DSMResult", "DSMStep", "active_bounds", "homotopy_modification", "modified_design"]


@dataclass(frozen=True)
class DSMStep:
    """One homotopy step (or a refinement after it, ``stage``): lambda, the homotopy cost, the
    true cost f_nc, p, solver status."""

    lam: float
    cost: float
    true_cost: float
    p: np.ndarray
    success: bool
    message: str
    evaluations: int
    stage: str = "homotopy"  # or the refinement that made it: "uniformity", "floor", "forces"


@dataclass(frozen=True)
class DSMResult:
    """Outcome of the DSM (Eqs. 21-23).

    ``p`` the optimal changes (one per ``names``), ``z_f`` the unassigned amplitudes
    [N_H x n_f]; ``cost_initial`` the true cost at p = 0 (best z_f), ``cost_final`` at p;
    ``steps`` every homotopy step; ``converged`` whether every step's solver succeeded;
    ``active`` the variables on a bound ("lower"/"upper"); ``design`` the modified design
    and ``M``, ``K`` its matrices (Eq. 22).
    """

    names: tuple[str, ...]
    p: np.ndarray
    z_f: np.ndarray
    free_labels: tuple[str, ...]
    cost_initial: float
    cost_final: float
    steps: list
    converged: bool
    message: str
    active: dict
    design: FeederDesign
    M: np.ndarray
    K: np.ndarray
    dM: np.ndarray
    dK: np.ndarray
    seconds: float
    problem: DSMProblem = field(repr=False)
    objective: str = "eq21"
    comparison: dict = field(default_factory=dict)


def active_bounds(prob: DSMProblem, p) -> dict:
    """The variables on a bound of Eq. 21's box.

    Parameters
    ----------
    prob : DSMProblem
        The problem (names and bounds).
    p : array_like
        The changes.

    Returns
    -------
    dict
        name -> ``"lower"`` or ``"upper"`` for each variable within 1e-9 of its range from a bound.
    """
    tol = 1e-9 * np.maximum(prob.upper - prob.lower, 1e-300)
    return {
        n: ("lower" if v <= lo + t else "upper")
        for n, v, lo, hi, t in zip(prob.names, p, prob.lower, prob.upper, tol, strict=True)
        if v <= lo + t or v >= hi - t
    }


def modified_design(design: FeederDesign, system: MechanicalSystem, p) -> dict:
    """The modified design and its matrices (Eq. 22), as :class:`DSMResult` fields.

    Parameters
    ----------
    design : FeederDesign
        The original design.
    system : MechanicalSystem
        Its assembly.
    p : array_like
        The changes, one per ``design.dsm.variables``.

    Returns
    -------
    dict
        ``design`` the modified design, ``M``, ``K`` its matrices, ``dM``, ``dK`` their
        differences from the original's (Eq. 22).
    """
    modified = design.with_modification(p)
    mod = assemble(modified)
    return {
        "design": modified,
        "M": mod.M,
        "K": mod.K,
        "dM": mod.M - system.M,
        "dK": mod.K - system.K,
    }


def homotopy_modification(
    design: FeederDesign,
    *,
    steps: int | None = None,
    callback=None,
    max_nfev: int | None = None,
    ref: Reference,
    basis: ModificationBasis,
) -> DSMResult:
    """Solve the DSM problem of ``design`` by homotopy (Eq. 23).

    f = (1 - lambda) f_c + lambda f_nc for lambda = 0, 1/n, ..., 1: lambda = 0 (the convex
    relaxation) by bounded linear least squares, each later step by a bounded trust-region
    solver warm-started from the previous one (Eqs. 21, 23).

    Parameters
    ----------
    design : FeederDesign
        The original design (``dsm`` settings and variables).
    steps : int, optional
        The number of homotopy steps n instead of ``design.dsm.homotopy_steps``.
    callback : callable, optional
        ``callback(step, lam, cost, p)`` after every step (progress).
    max_nfev : int, optional
        A bound on each step's evaluations.
    ref : Reference
        ``design``'s reference.
    basis : ModificationBasis
        The unit modifications and the original assembly (Eqs. 15-16,
        ``modification_basis``).

    Returns
    -------
    DSMResult
        The optimum p of Eq. 21 at lambda = 1, every step, and the modified design (Eq. 22).
    """
    t0 = time.perf_counter()
    prob = dsm_problem(design, ref=ref, basis=basis)
    n = steps if steps is not None else design.dsm.homotopy_steps
    lams = np.linspace(0.0, 1.0, n + 1)
    lo, hi = prob.bounds()
    scale = prob.scale()
    # lambda = 0: the convex relaxation is a bounded linear least squares, solved exactly
    x_zero = np.zeros(prob.n_p + prob.n_f)
    r0, J0 = prob.residual(x_zero, 0.0)
    sol = lsq_linear(J0 * scale, -r0, bounds=(lo / scale, hi / scale), method="bvls", tol=1e-14)
    x = np.clip(sol.x * scale, lo, hi)
    history = [
        DSMStep(
            0.0,
            prob.cost(x, 0.0),
            prob.cost(x, 1.0),
            x[: prob.n_p].copy(),
            bool(sol.success),
            str(sol.message),
            int(sol.nit),
        )
    ]
    if callback is not None:
        callback(0, 0.0, history[-1].cost, history[-1].p)
    for i, lam in enumerate(lams[1:], start=1):
        res = least_squares(
            lambda y, lam=lam: prob.residual(y, lam)[0],
            x,
            jac=lambda y, lam=lam: prob.residual(y, lam)[1],
            bounds=(lo, hi),
            x_scale=scale,
            method="trf",
            ftol=1e-12,
            xtol=1e-12,
            gtol=1e-12,
            max_nfev=max_nfev,
        )
        x = np.clip(res.x, lo, hi)
        ok = bool(res.success) and res.status > 0
        history.append(
            DSMStep(
                float(lam),
                prob.cost(x, lam),
                prob.cost(x, 1.0),
                x[: prob.n_p].copy(),
                ok,
                str(res.message),
                int(res.nfev),
            )
        )
        if callback is not None:
            callback(i, float(lam), history[-1].cost, history[-1].p)
    p, zf = prob.split(x)
    _, c0 = prob.best_unassigned(np.zeros(prob.n_p))
    converged = all(s.success for s in history)
    bad = [f"lambda={s.lam:.3g}: {s.message}" for s in history if not s.success]
    message = (
        "converged at every homotopy step"
        if converged
        else "homotopy step(s) did not converge: " + "; ".join(bad)
    )
    return DSMResult(
        names=prob.names,
        p=p.copy(),
        z_f=zf.copy(),
        free_labels=prob.free_labels,
        cost_initial=c0,
        cost_final=prob.cost(x, 1.0),
        steps=history,
        converged=converged,
        message=message,
        active=active_bounds(prob, p),
        seconds=time.perf_counter() - t0,
        problem=prob,
        **modified_design(design, basis.system, p),
    )
