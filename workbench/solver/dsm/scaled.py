"""The refinements' objective and floor constraint over the variables scaled to [0, 1].

The refinements after the homotopy (``modification``) run SLSQP in y in [0, 1]^n with
p = lo + y span (Eq. 22's box):

* ``scaled_objective``: the objective the first optimum minimised (Eq. 21 with the unassigned
  amplitudes at their best, or the uniformity cost of ``damped``) over its value at p = 0,
  with its gradient: Eq. 21's partial one by the envelope theorem, the uniformity cost's by
  finite differences (every point of a gradient in one stacked evaluation,
  ``damped.uniformity_residuals``);
* ``floor_ratio`` and ``floor_margin``: the modified design's non-minimum-phase floor
  (``yardsticks.limits``) over the original's, and the bound's margin with its analytic
  gradient.
"""

from __future__ import annotations

import numpy as np

from ..model.assembly import assemble
from ..model.design import FeederDesign
from ..model.reference import Reference
from ..yardsticks.limits import design_floor, floor_gradient
from .damped import DampedModel, uniformity_cost
from .homotopy import DSMResult

__all__ = ["floor_margin", "floor_ratio", "scaled_objective"]


def _bounded_pair(y, i: int, h: float = 1e-6):
    """The points of a finite difference in y_i within [0, 1]: ``(ya, yb, b - a)``, y clipped
    to [0, 1] with y_i moved to a and to b (central inside, one-sided at a bound)."""
    y = np.clip(y, 0.0, 1.0)
    a, b = max(y[i] - h, 0.0), min(y[i] + h, 1.0)
    ya, yb = y.copy(), y.copy()
    ya[i], yb[i] = a, b
    return ya, yb, b - a


def scaled_objective(model: DampedModel, first: DSMResult, lo, span):
    """The objective ``first`` minimised (Eq. 21 with the unassigned amplitudes at their best,
    or the uniformity cost) over y in [0, 1]^n (p = lo + y span), divided by its value at
    p = 0, with its gradient (Eq. 21: the partial one in p, by the envelope theorem; the
    uniformity cost: finite differences, every point's residual in one stacked evaluation).
    Returns (fun, jac, scale, partials): ``partials(pairs)`` the gradient's component i at y for
    each (y, i)."""
    prob = model.problem
    ucost = uniformity_cost(model, first.cost_initial) if first.objective == "uniformity" else None
    scale = 1.0 / max(first.cost_initial, 1e-300)
    memo = {}

    def objective(y):
        key = y.tobytes()  # SLSQP asks for the value and the gradient at the same point
        if key not in memo:
            p = lo + y * span
            if ucost is not None:
                memo[key] = (scale * ucost(p), None)
            else:
                x, c = prob.best_unassigned(p)
                r, J = prob.residual(x, 1.0)
                memo[key] = (scale * c, scale * 2.0 * (r @ J[:, : prob.n_p]) * span)
            if len(memo) > 64:
                memo.pop(next(iter(memo)))
        return memo[key]

    def fun(y):
        return objective(y)[0]

    def differences(pairs):
        """The finite differences d/dy_i at y for each (y, i) of ``pairs``, every point's cost
        in one stacked evaluation."""
        pts = [_bounded_pair(y, i) for y, i in pairs]
        ca = ucost.many(lo + np.array([ya for ya, _, _ in pts]) * span)
        cb = ucost.many(lo + np.array([yb for _, yb, _ in pts]) * span)
        return np.array([(scale * cb[k] - scale * ca[k]) / pts[k][2] for k in range(len(pts))])

    def jac(y):
        g = objective(y)[1]
        return g if g is not None else differences([(y, i) for i in range(len(y))])

    def partials(pairs):
        """``[jac(y)[i] for y, i in pairs]``; by differences only in the coordinates asked."""
        if ucost is None:
            return np.array([jac(y)[i] for y, i in pairs])
        return differences(pairs)

    return fun, jac, scale, partials


def floor_ratio(design: FeederDesign, ref: Reference, p, floor0: float) -> float:
    """The floor of the design at p over the original's ``floor0``."""
    modified = design.with_modification(p)
    return design_floor(assemble(modified), modified, ref).rms / floor0


def floor_margin(
    design: FeederDesign, ref: Reference, ratio: float, floor0: float, lo, span, model=None
):
    """y -> ratio - (floor of the design at p = lo + y span) / floor0: >= 0 within the bound,
    and, with ``model`` (its modification basis and Rayleigh coefficients), the margin's
    analytic gradient in y (``limits.floor_gradient``: the zeros' and directions'
    sensitivities).  Returns (margin, margin_jac); margin_jac is None without ``model``.

    Remembers the margins by y's bytes: SLSQP asks for the margin at the point whose gradient
    it asks next (the gradient's floor is the same computation, so it is kept as well), and
    the last designs assembled, which the gradient at that point assembles again."""
    memo: dict[bytes, float] = {}
    built: dict[bytes, tuple] = {}

    def keep(key, v):
        memo[key] = v
        if len(memo) > 256:
            memo.pop(next(iter(memo)))
        return v

    def at(yc):
        key = yc.tobytes()
        hit = built.get(key)
        if hit is None:
            modified = design.with_modification(lo + yc * span)
            hit = built[key] = (modified, assemble(modified))
            if len(built) > 4:
                built.pop(next(iter(built)))
        return hit

    def margin(y):
        yc = np.clip(np.asarray(y, float), 0.0, 1.0)
        key = yc.tobytes()
        v = memo.get(key)
        if v is None:
            modified, system = at(yc)
            v = keep(key, ratio - design_floor(system, modified, ref).rms / floor0)
        return v

    if model is None:
        return margin, None

    def margin_jac(y):
        yc = np.clip(np.asarray(y, float), 0.0, 1.0)
        modified, system = at(yc)
        fl, grad = floor_gradient(
            system,
            model.basis.dM,
            model.basis.dK,
            model.alpha,
            model.beta,
            modified.outputs,
            ref.gains(modified.outputs),
            ref,
            modified.simulation.duration,
        )
        keep(yc.tobytes(), ratio - fl.rms / floor0)
        return -grad * span / floor0

    return margin, margin_jac
