"""The refinements of the structural modification after the homotopy (``homotopy``, Eqs. 21-23).

The homotopy minimises Eq. 21, the undamped harmonic residuals of the internal dynamics.
Three refinements of its optimum use the damped model M(p) = M + sum_j p_j dM_j,
K(p) = K + sum_j p_j dK_j (Eqs. 15-16, 22) with the Rayleigh damping C = alpha M + beta K
of Eq. 1, P_k(p) = (1 + j w_k beta) K(p) + (j w_k alpha - w_k^2) M(p), s = j k w_F:

* ``uniformity_modification``: the objective "uniformity": p minimises what the
  best-uniformity forces (``yardsticks.periodic``) leave of the desired motion of the coordinates of
  interest, ``uniformity_residual``, plus |Lambda p|^2 of Eq. 21;
* ``floor_constrained_modification``: the modified design's non-minimum-phase floor
  (``limits``) within a bound relative to the original's;
* ``force_reduced_modification``: within a slack of the objective, the least drive force
  (the periodic inverse's, ``drive_force_ms``) over the variables the objective hardly sees.

``structural_modification`` is the DSM the study and the CLI run: the homotopy, the
objective the settings choose, then the refinements they ask for.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..model.assembly import assemble
from ..model.design import FeederDesign
from ..model.reference import Reference
from ..yardsticks.limits import design_floor
from .damped import (
    DampedModel,
    damped_model,
    drive_force_ms,
    uniformity_cost,
    uniformity_residual,
)
from .homotopy import DSMResult, DSMStep, active_bounds, homotopy_modification, modified_design
from .problem import modification_basis
from .scaled import floor_margin, floor_ratio, scaled_objective

__all__ = [
    "floor_constrained_modification",
    "force_reduced_modification",
    "objective_optima",
    "refined_modification",
    "structural_modification",
    "uniformity_modification",
]


def structural_modification(
    design: FeederDesign, *, steps: int | None = None, callback=None, max_nfev: int | None = None
) -> DSMResult:
    """The DSM of ``design`` with the objective its settings choose (``dsm.objective``).

    ``"eq21"``: Eq. 21 by homotopy (Eq. 23, ``dsm.homotopy_modification``).
    ``"uniformity"``: p minimises the residual the best-uniformity forces leave
    (``uniformity_modification``), started from Eq. 21's optimum and from p = 0; both
    objectives at both optima are in ``comparison``.  Then, when set, the floor bound
    (``floor_constrained_modification``) and the least drive force within ``dsm.cost_slack``
    of the objective (``force_reduced_modification``).  The original design is assembled and
    its reference built once, here, for all of them.

    Parameters
    ----------
    design : FeederDesign
        The original design.
    steps : int, optional
        The number of homotopy steps instead of ``design.dsm.homotopy_steps``.
    callback : callable, optional
        ``callback(step, lam, cost, p)`` after every homotopy step.
    max_nfev : int, optional
        A bound on each homotopy step's evaluations.

    Returns
    -------
    DSMResult
        The modified design (Eq. 22), every step (the refinements' with their ``stage``) and
        the refinements' figures in ``comparison``.
    """
    optima, model = objective_optima(
        design, (design.dsm.objective,), steps=steps, callback=callback, max_nfev=max_nfev
    )
    return refined_modification(design, optima[design.dsm.objective], model)


def objective_optima(
    design: FeederDesign,
    objectives,
    *,
    steps: int | None = None,
    callback=None,
    max_nfev: int | None = None,
) -> tuple[dict, DampedModel]:
    """The optimum of each objective in ``objectives`` before the refinements, one homotopy
    for all (Eq. 23: the start of both), and the damped model the refinements use.

    Designs that differ only in their DSM settings share these (nothing here reads
    ``dsm.objective`` or the refinements' settings): ``refined_modification`` then takes each
    design on from them.

    Returns
    -------
    optima : dict
        objective -> DSMResult (``"eq21"`` the homotopy's, ``"uniformity"``
        ``uniformity_modification``'s).
    model : DampedModel
    """
    ref = Reference(design.reference)
    basis = modification_basis(design, assemble(design))
    eq21 = homotopy_modification(
        design, steps=steps, callback=callback, max_nfev=max_nfev, ref=ref, basis=basis
    )
    model = damped_model(design, eq21.problem, ref=ref, basis=basis)
    optima = {
        obj: eq21 if obj == "eq21" else uniformity_modification(design, eq21, model)
        for obj in objectives
    }
    return optima, model


def refined_modification(design: FeederDesign, res: DSMResult, model: DampedModel) -> DSMResult:
    """``res`` (an ``objective_optima`` of ``design`` or of a design that differs from it only
    in its DSM settings) with the refinements ``design``'s settings ask for: the floor bound
    (``floor_constrained_modification``), then the least drive force
    (``force_reduced_modification``).  The modified design carries ``design``'s settings."""
    if res.design.dsm != design.dsm:  # the same changes, on this design
        res = replace(res, **modified_design(design, model.system, res.p))
    if design.dsm.max_floor_ratio is not None:
        res = floor_constrained_modification(design, res, design.dsm.max_floor_ratio, model)
    if design.dsm.reduce_forces:
        res = force_reduced_modification(design, res, design.dsm.cost_slack, model)
    return res


def floor_constrained_modification(
    design: FeederDesign, first: DSMResult, ratio: float, model: DampedModel
) -> DSMResult:
    """Refine ``first`` so that the modified design's non-minimum-phase floor stays within
    ``ratio`` times the original's (``limits``: the least imposed error any causal forces from
    rest leave).

    The objective is the one ``first`` minimised (Eq. 21 with the unassigned amplitudes at
    their best, whose gradient in p is the partial one by the envelope theorem, or the
    uniformity cost); the floor's gradient is analytic (``limits.floor_gradient``: the
    right-half-plane zeros' and their output directions' sensitivities to p).  SLSQP, in variables
    scaled to [0, 1], from p = 0 (always feasible) and from ``first``'s p; the best feasible end
    point is kept.  Already feasible: ``first`` is returned with the figures recorded.

    Parameters
    ----------
    design : FeederDesign
        The original design.
    first : DSMResult
        The optimum to refine (the homotopy's, Eq. 23, or the uniformity objective's).
    ratio : float
        The bound on the modified design's floor over the original's.
    model : DampedModel
        The damped model of ``design`` (``damped_model``).

    Returns
    -------
    DSMResult
        ``first`` with the refined p, a step of stage ``"floor"`` and ``comparison["floor"]``.
    """
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    prob = first.problem
    floor0 = design_floor(model.system, design, model.ref).rms
    if floor0 <= 0.0:
        return replace(
            first,
            comparison={
                **first.comparison,
                "floor": {"original": floor0, "modified": 0.0, "bound_ratio": ratio},
            },
        )
    r_first = floor_ratio(design, model.ref, first.p, floor0)
    info = {"original": floor0, "unconstrained_ratio": r_first, "bound_ratio": ratio}
    if r_first <= ratio:
        return replace(
            first,
            comparison={
                **first.comparison,
                "floor": {**info, "modified": r_first * floor0, "ratio": r_first},
            },
        )
    lo, hi = prob.lower, prob.upper
    span = np.where(hi > lo, hi - lo, 1.0)
    zero = np.zeros(prob.n_p)
    fun, jac, scale, _ = scaled_objective(model, first, lo, span)
    margin, margin_jac = floor_margin(design, model.ref, ratio, floor0, lo, span, model)

    best = None
    ends = []
    for start in (zero, first.p):
        y0 = np.clip((start - lo) / span, 0.0, 1.0)
        r = minimize(
            fun,
            y0,
            jac=jac,
            method="SLSQP",
            bounds=[(0.0, 1.0)] * prob.n_p,
            constraints=[{"type": "ineq", "fun": margin, "jac": margin_jac}],
            options={"maxiter": 200, "ftol": 1e-10},
        )
        y = np.clip(r.x, 0.0, 1.0)
        ok = margin(y) >= -1e-6 * ratio
        ends.append(
            {"cost": float(fun(y) / scale), "feasible": bool(ok), "message": str(r.message)}
        )
        if ok and (best is None or fun(y) < best[0]):
            best = (fun(y), y, r)
    info["starts"] = ends  # from p = 0 and from the unconstrained optimum
    if best is None:
        msg = (
            f"no modification found with a floor within {ratio:g} x the original's; the "
            "original design is kept"
        )
        p, r = zero, None
    else:
        p, r = lo + best[1] * span, best[2]
        msg = f"floor within {ratio:g} x the original's (SLSQP: {r.message})"
    x, c_final = prob.best_unassigned(p)
    mod = modified_design(design, model.system, p)
    r_final = floor_ratio(design, model.ref, p, floor0)
    step = DSMStep(
        1.0,
        float(best[0] / scale) if best else c_final,
        c_final,
        p.copy(),
        best is not None and bool(r.success),
        msg,
        int(r.nfev) if r is not None else 0,
        stage="floor",
    )
    return replace(
        first,
        p=p,
        z_f=prob.split(x)[1],
        cost_final=c_final,
        steps=[*first.steps, step],
        converged=first.converged and step.success,
        message=f"{first.message}; {msg}",
        active=active_bounds(prob, p),
        seconds=first.seconds + time.perf_counter() - t0,
        comparison={
            **first.comparison,
            "floor": {**info, "modified": r_final * floor0, "ratio": r_final},
        },
        **mod,
    )


def force_reduced_modification(
    design: FeederDesign, first: DSMResult, slack: float, model: DampedModel
) -> DSMResult:
    """Within the objective's optimum, the design that needs the least drive force.

    The objective (Eq. 21, or the uniformity cost) leaves some variables almost free: the
    actuator masses, for one, hardly enter the internal dynamics that the harmonic problem
    shapes (the free strokes absorb them), so Lambda alone sets them; yet they set the forces.
    This minimises ``drive_force_ms`` over the variables that the objective hardly sees (across
    its whole range one changes the objective by less than ``slack`` times it, by its gradient
    and curvature at ``first``'s p; the others stay), subject to the objective staying within
    (1 + ``slack``) of ``first``'s (and, with ``dsm.max_floor_ratio``, the floor bound): SLSQP in
    variables scaled to [0, 1] with the analytic force gradient.  ``first`` is kept when nothing
    better is found.

    Parameters
    ----------
    design : FeederDesign
        The original design.
    first : DSMResult
        The optimum to refine.
    slack : float
        The relative increase of the objective allowed (``dsm.cost_slack``).
    model : DampedModel
        The damped model of ``design`` (``damped_model``).

    Returns
    -------
    DSMResult
        ``first`` with the reduced forces' p and a step of stage ``"forces"``, or ``first``
        kept; ``comparison["forces"]`` either way.
    """
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    prob = first.problem
    lo, hi = prob.lower, prob.upper
    span = np.where(hi > lo, hi - lo, 1.0)
    fun, jac, scale, partials = scaled_objective(model, first, lo, span)
    y0 = np.clip((first.p - lo) / span, 0.0, 1.0)
    c0 = fun(y0)
    ms = drive_force_ms(model)
    f0 = ms(first.p)

    # the variables the objective hardly sees: moving one across its whole range changes the
    # objective by less than the slack (curvature from differences of its gradient)
    curv, pairs = np.empty(prob.n_p), []
    for i, e in enumerate(np.eye(prob.n_p)):
        pairs += [(np.clip(y0 + 1e-4 * e, 0.0, 1.0), i), (np.clip(y0 - 1e-4 * e, 0.0, 1.0), i)]
    slopes = partials(pairs)
    for i in range(prob.n_p):
        (yp, _), (ym, _) = pairs[2 * i], pairs[2 * i + 1]
        curv[i] = (slopes[2 * i] - slopes[2 * i + 1]) / (yp[i] - ym[i])
    flat = np.flatnonzero(0.5 * np.abs(curv) + np.abs(jac(y0)) <= slack * c0)
    info = {"before": f0, "slack": slack, "variables": [prob.names[i] for i in flat]}
    if flat.size == 0:
        msg = "drive forces: the objective sees every variable; kept"
        return replace(
            first,
            message=f"{first.message}; {msg}",
            seconds=first.seconds + time.perf_counter() - t0,
            comparison={**first.comparison, "forces": {**info, "after": f0, "reduced": False}},
        )

    def full(a):
        y = y0.copy()
        y[flat] = np.clip(a, 0.0, 1.0)
        return y

    def force(a):
        return ms(lo + full(a) * span) / f0

    def force_jac(a):
        return (ms(lo + full(a) * span, grad=True)[1] * span / f0)[flat]

    def keep(a):  # >= 0: the objective within the slack, in units of the slack
        return 1.0 - (fun(full(a)) - c0) / (slack * c0)

    def keep_jac(a):
        return -partials([(full(a), i) for i in flat]) / (slack * c0)

    cons = [{"type": "ineq", "fun": keep, "jac": keep_jac}]
    ratio = design.dsm.max_floor_ratio
    if ratio is not None:
        floor0 = design_floor(model.system, design, model.ref).rms
        if floor0 > 0.0:
            margin_y, margin_jac_y = floor_margin(design, model.ref, ratio, floor0, lo, span, model)

            def margin(a):
                return margin_y(full(a))

            def margin_jac(a):
                return margin_jac_y(full(a))[flat]

            cons.append({"type": "ineq", "fun": margin, "jac": margin_jac})
    r = minimize(
        force,
        y0[flat],
        jac=force_jac,
        method="SLSQP",
        bounds=[(0.0, 1.0)] * flat.size,
        constraints=cons,
        options={"maxiter": 200, "ftol": 1e-9},
    )
    a = np.clip(r.x, 0.0, 1.0)
    y = full(a)
    ok = all(c["fun"](a) >= -1e-6 for c in cons) and force(a) < 1.0
    info["message"] = str(r.message)
    if not ok:
        msg = (
            "drive forces: no design within the objective's slack"
            + (" and the floor bound" if ratio is not None else "")
            + " needs less force; kept"
        )
        return replace(
            first,
            message=f"{first.message}; {msg}",
            seconds=first.seconds + time.perf_counter() - t0,
            comparison={**first.comparison, "forces": {**info, "after": f0, "reduced": False}},
        )
    p = lo + y * span
    x, c_final = prob.best_unassigned(p) if first.objective == "eq21" else (None, fun(y) / scale)
    f1 = ms(p)
    msg = (
        f"drive force RMS {np.sqrt(f1 / f0) * 100 - 100:+.1f} % within {slack:g} of the "
        f"objective (SLSQP: {r.message})"
    )
    step = DSMStep(
        1.0,
        float(fun(y) / scale),
        float(c_final),
        p.copy(),
        bool(r.success),
        msg,
        int(r.nfev),
        stage="forces",
    )
    z_f = prob.split(x)[1] if x is not None else first.z_f
    return replace(
        first,
        p=p,
        z_f=z_f,
        cost_final=float(c_final),
        steps=[*first.steps, step],
        converged=first.converged and step.success,
        message=f"{first.message}; {msg}",
        active=active_bounds(prob, p),
        seconds=first.seconds + time.perf_counter() - t0,
        comparison={**first.comparison, "forces": {**info, "after": f1, "reduced": True}},
        **modified_design(design, model.system, p),
    )


def uniformity_modification(design: FeederDesign, eq21: DSMResult, model: DampedModel) -> DSMResult:
    """Minimise s_u * uniformity_residual(p) + |Lambda p|^2 within the bounds of Eq. 21.

    s_u makes the uniformity term equal to Eq. 21's residual term at p = 0, so the Omega and
    Lambda of the model file keep their relative meaning.  L-BFGS-B from Eq. 21's optimum and
    from p = 0, the better end kept.

    Parameters
    ----------
    design : FeederDesign
        The original design.
    eq21 : DSMResult
        The homotopy's optimum of Eq. 21 (Eq. 23).
    model : DampedModel
        The damped model of ``design`` (``damped_model``).

    Returns
    -------
    DSMResult
        The uniformity objective's optimum (``objective`` ``"uniformity"``), both objectives at
        p = 0 and at both optima in ``comparison``.
    """
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    prob = eq21.problem
    zero = np.zeros(prob.n_p)
    u0 = uniformity_residual(model, zero)
    span = prob.scale()[: prob.n_p]
    ucost = uniformity_cost(model, eq21.cost_initial)

    def cost(y):
        c, g = ucost(y * span, grad=True)
        return c, g * span

    bounds = list(zip(prob.lower / span, prob.upper / span, strict=True))
    best = None
    for start in (eq21.p, zero):
        r = minimize(
            cost,
            np.clip(start / span, prob.lower / span, prob.upper / span),
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
        )
        if best is None or r.fun < best.fun:
            best = r
    p = np.clip(best.x * span, prob.lower, prob.upper)
    x, c_final = prob.best_unassigned(p)
    comparison = {
        "uniformity_residual": {
            "p=0": u0,
            "eq21": uniformity_residual(model, eq21.p),
            "uniformity": uniformity_residual(model, p),
        },
        "eq21_cost": {"p=0": eq21.cost_initial, "eq21": eq21.cost_final, "uniformity": c_final},
        "eq21_p": {n: float(v) for n, v in zip(prob.names, eq21.p, strict=True)},
    }
    step = DSMStep(
        1.0,
        float(best.fun),
        c_final,
        p.copy(),
        bool(best.success),
        str(best.message),
        int(best.nfev),
        stage="uniformity",
    )
    return DSMResult(
        names=prob.names,
        p=p,
        z_f=prob.split(x)[1],
        free_labels=prob.free_labels,
        cost_initial=eq21.cost_initial,
        cost_final=c_final,
        steps=[*eq21.steps, step],
        converged=eq21.converged and bool(best.success),
        message=f"uniformity objective: {best.message}; Eq. 21 homotopy: {eq21.message}",
        active=active_bounds(prob, p),
        seconds=eq21.seconds + time.perf_counter() - t0,
        problem=prob,
        objective="uniformity",
        comparison=comparison,
        **modified_design(design, model.system, p),
    )
