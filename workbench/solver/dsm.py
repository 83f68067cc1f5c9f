"""Dynamic structural modification of the internal dynamics, solved by homotopy (Eqs. 11-23).

For each of the N_H dominant harmonics k of eta_des (Eq. 11, amplitudes only: every desired
motion is gain * h(t), so harmonic k of all of them shares one phase, which drops out of the
undamped problem), the internal dynamics for harmonic motion (Eqs. 12-14) is the set of
unactuated rows of Eq. 3 at s = j k w_F without damping.  Written in physical coordinates
(Q is orthonormal, so this is Eq. 17 multiplied through):

    r_k(p, z_f) = Q_U^T [K - (k w_F)^2 M + Delta G_k(p)] z_k,    z_k = [z_s,k^des ; z_f,k]  (Eqs. 17-20)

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
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares, lsq_linear

from .assembly import assemble
from .design import DesignError, FeederDesign
from .limits import design_floor
from .partition import partition
from .reference import Reference
from .yardsticks import uniformity_weights

__all__ = [
    "DSMProblem",
    "DSMStep",
    "DSMResult",
    "drive_force_ms",
    "dsm_problem",
    "floor_constrained_modification",
    "force_reduced_modification",
    "structural_modification",
    "homotopy_modification",
    "uniformity_modification",
    "uniformity_residual",
]


@dataclass(frozen=True)
class DSMProblem:
    """Data of the harmonic DSM problem: everything the cost needs, nothing else."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    Lambda: np.ndarray
    Omega: np.ndarray
    orders: np.ndarray
    w: np.ndarray
    G: np.ndarray  # [N_H x (N - N_A) x N]   Q_U^T (K - w_k^2 M)
    dG: np.ndarray  # [N_H x N_p x (N - N_A) x N]   Q_U^T (dK_j - w_k^2 dM_j)
    zs: np.ndarray  # [N_H x N]  desired amplitudes on the coordinates of interest, 0 elsewhere
    free: np.ndarray  # indices of the unassigned coordinates
    zf_bound: float
    free_labels: tuple[str, ...]
    M0: np.ndarray = None
    K0: np.ndarray = None
    dM: np.ndarray = None  # [N_p x N x N]: Delta M for a unit change of each variable
    dK: np.ndarray = None
    B: np.ndarray = None
    alpha: float = 0.0
    beta: float = 0.0
    interest_idx: np.ndarray = None
    interest_weights: np.ndarray = None
    zs_signed: np.ndarray = None  # [N_H x N_d] desired amplitudes of the coordinates of interest

    @property
    def n_p(self) -> int:
        return len(self.names)

    @property
    def n_f(self) -> int:
        return len(self.free) * len(self.orders)

    def split(self, x):
        return x[: self.n_p], x[self.n_p :].reshape(len(self.orders), len(self.free))

    def bounds(self):
        lo = np.concatenate([self.lower, np.full(self.n_f, -self.zf_bound)])
        hi = np.concatenate([self.upper, np.full(self.n_f, self.zf_bound)])
        return lo, hi

    def scale(self):
        span = np.where(
            self.upper > self.lower, self.upper - self.lower, np.maximum(np.abs(self.upper), 1.0)
        )
        return np.concatenate([span, np.full(self.n_f, self.zf_bound)])

    def residual(self, x, lam: float):
        """Stacked residual whose squared norm is (1 - lam) f_c + lam f_nc, and its Jacobian."""
        p, zf = self.split(x)
        nH, nu, N = self.G.shape
        nf = len(self.free)
        blocks, jac = [], []
        for k in range(nH):
            z = self.zs[k].copy()
            z[self.free] = zf[k]
            dGz_s = np.einsum(
                "jun,n->uj", self.dG[k], self.zs[k]
            )  # d r / d p on the prescribed part
            dGz_f = np.einsum("jun,n->uj", self.dG[k][:, :, self.free], zf[k])
            Gk = self.G[k]
            Gp = Gk + np.einsum("j,jun->un", p, self.dG[k])
            r_nc = Gp @ z
            r_c = Gk @ z + dGz_s @ p
            wk = np.sqrt(self.Omega[k])
            Jf_nc = np.zeros((nu, nH * nf))
            Jf_nc[:, k * nf : (k + 1) * nf] = Gp[:, self.free]
            Jf_c = np.zeros((nu, nH * nf))
            Jf_c[:, k * nf : (k + 1) * nf] = Gk[:, self.free]
            if lam < 1.0:
                c = wk * np.sqrt(1.0 - lam)
                blocks.append(c * r_c)
                jac.append(c * np.hstack([dGz_s, Jf_c]))
            if lam > 0.0:
                c = wk * np.sqrt(lam)
                blocks.append(c * r_nc)
                jac.append(c * np.hstack([dGz_s + dGz_f, Jf_nc]))
        blocks.append(self.Lambda * p)
        jac.append(np.hstack([np.diag(self.Lambda), np.zeros((self.n_p, nH * nf))]))
        return np.concatenate(blocks), np.vstack(jac)

    def cost(self, x, lam: float = 1.0) -> float:
        r, _ = self.residual(x, lam)
        return float(r @ r)

    def best_unassigned(self, p, lam: float = 1.0):
        """For fixed p the cost is a bounded linear least squares in z_f: its exact minimiser."""
        x0 = np.concatenate([p, np.zeros(self.n_f)])
        r0, J = self.residual(x0, lam)
        A = J[:, self.n_p :]
        s = np.full(self.n_f, self.zf_bound)
        sol = lsq_linear(
            A * s, -r0, bounds=(-np.ones(self.n_f), np.ones(self.n_f)), method="bvls", tol=1e-14
        )
        x = np.concatenate([p, sol.x * s])
        return x, self.cost(x, lam)


def default_omega(reference) -> tuple[float, ...]:
    """Harmonic weights Omega (Eq. 21) for a reference whose model file gives none.

    The residual of harmonic k, Q_U^T (K - (k w_F)^2 M) z_k, is dominated by inertia at the
    feeder's harmonics, so it grows as (k w_F)^2 times the amplitude of z_k.  The weight
    Omega_k = Omega_1 (k_1 / k)^4 takes that growth out: each harmonic then counts by its share
    of the desired displacement, whatever the feed frequency and whichever harmonics dominate.
    Omega_1 = 1e5 is the paper's first weight, so Lambda (Table 1) keeps its meaning.  (The
    paper's own 1e5, 1e3, 1 for 35, 70, 105 Hz fall faster: 1e5, 6.3e3, 1.2e3 here.)
    """
    from .reference import Reference

    orders = Reference(reference).dominant_orders()
    return tuple(float(1e5 * (orders[0] / k) ** 4) for k in orders)


def dsm_problem(design: FeederDesign, n_harmonics: int | None = None) -> DSMProblem:
    """Build the harmonic DSM problem of ``design`` (its ``dsm`` settings and variables).

    The N_H harmonics are the reference's dominant ones (``reference.harmonics``, by count
    or energy); ``dsm.omega`` must give one weight for each.
    """
    settings = design.dsm
    variables = settings.variables
    if not variables:
        raise DesignError("dsm.variables", "no design variable is defined")
    lower = np.array([v.lower for v in variables])
    upper = np.array([v.upper for v in variables])
    if np.all(lower == upper):
        raise DesignError(
            "dsm.variables", "every design variable is frozen (lower == upper): nothing to modify"
        )
    ref = Reference(design.reference)
    orders = (
        ref.dominant_orders(count=n_harmonics) if n_harmonics is not None else ref.dominant_orders()
    )
    if len(settings.omega) != len(orders):
        raise DesignError(
            "dsm.omega",
            f"needs one weight per harmonic: {len(orders)} harmonics, {len(settings.omega)} weights",
        )
    base = assemble(design)
    part = partition(base)
    na = base.n_inputs
    QU = part.Q[:, na:]
    w = ref.omega * orders
    dM, dK = [], []
    for j in range(len(variables)):
        e = np.zeros(len(variables))
        e[j] = 1.0
        s1 = assemble(design.with_modification(e))
        dM.append(s1.M - base.M)
        dK.append(s1.K - base.K)
    dM, dK = np.array(dM), np.array(dK)
    G = np.array([QU.T @ (base.K - wk * wk * base.M) for wk in w])
    dG = np.array([np.einsum("ij,pjk->pik", QU.T, dK - wk * wk * dM) for wk in w])
    labels = base.labels
    interest = list(dict.fromkeys(design.interest))
    if not interest:
        raise DesignError("interest.coordinates", "the DSM needs coordinates of interest")
    c = ref.shape_coefficients(int(orders.max()))[orders]
    amp = 2.0 * np.abs(c)
    gains = ref.gains(interest)
    zs = np.zeros((len(orders), len(labels)))
    for i, lab in enumerate(interest):
        zs[:, labels.index(lab)] = gains[i] * amp
    free = np.array([i for i, lab in enumerate(labels) if lab not in interest], dtype=int)
    return DSMProblem(
        names=tuple(v.name for v in variables),
        lower=lower,
        upper=upper,
        Lambda=np.array([v.weight for v in variables]),
        Omega=np.array(settings.omega, float),
        orders=orders,
        w=w,
        G=G,
        dG=dG,
        zs=zs,
        free=free,
        zf_bound=float(settings.unassigned_bound),
        free_labels=tuple(labels[i] for i in free),
        M0=base.M,
        K0=base.K,
        dM=dM,
        dK=dK,
        B=base.B,
        alpha=design.damping.alpha,
        beta=design.damping.beta,
        interest_idx=np.array([labels.index(lab) for lab in interest]),
        interest_weights=uniformity_weights(design, design.yardsticks.rotation_length)[1],
        zs_signed=np.array([[gains[i] * a for i in range(len(interest))] for a in amp]),
    )


def uniformity_residual(prob: DSMProblem, p, grad: bool = False):
    """sum_k Omega_k min_f sum_d w_d |(P_k(p)^-1 B f)_d - z_d,k^des|^2: what the best-uniformity
    forces (damped model, s = j k w_F) leave at each harmonic, for the modified design.

    With ``grad`` also its gradient in p: by the envelope theorem (f optimal) dJ_k/dp_j =
    -2 Re(y^H dP_j x), x = P^-1 B f, y = P^-H S_d^T (w_d r), dP_j = (1 + j w beta) dK_j +
    (j w alpha - w^2) dM_j.
    """
    M = prob.M0 + np.tensordot(p, prob.dM, axes=1)
    K = prob.K0 + np.tensordot(p, prob.dK, axes=1)
    total = 0.0
    g = np.zeros(len(p))
    sw = np.sqrt(prob.interest_weights)
    idx = prob.interest_idx
    for k, w in enumerate(prob.w):
        P = (1 + 1j * w * prob.beta) * K + (1j * w * prob.alpha - w * w) * M
        PB = np.linalg.solve(P, prob.B)
        H = PB[idx] * sw[:, None]
        b = prob.zs_signed[k] * sw
        f, *_ = np.linalg.lstsq(H, b.astype(complex), rcond=None)
        r = H @ f - b
        total += prob.Omega[k] * float(np.vdot(r, r).real)
        if grad:
            x = PB @ f
            rhs = np.zeros(P.shape[0], complex)
            rhs[idx] = sw * r
            y = np.linalg.solve(P.conj().T, rhs)
            yK = np.einsum("i,jik,k->j", y.conj(), prob.dK, x)
            yM = np.einsum("i,jik,k->j", y.conj(), prob.dM, x)
            g += (
                prob.Omega[k]
                * -2.0
                * np.real((1 + 1j * w * prob.beta) * yK + (1j * w * prob.alpha - w * w) * yM)
            )
    return (total, g) if grad else total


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


def _active_bounds(prob: DSMProblem, p) -> dict:
    """The variables on a bound: name -> "lower" or "upper"."""
    tol = 1e-9 * np.maximum(prob.upper - prob.lower, 1e-300)
    return {
        n: ("lower" if v <= lo + t else "upper")
        for n, v, lo, hi, t in zip(prob.names, p, prob.lower, prob.upper, tol, strict=True)
        if v <= lo + t or v >= hi - t
    }


def _modified(design: FeederDesign, p) -> dict:
    """The modified design and its matrices (Eq. 22), as DSMResult fields."""
    modified = design.with_modification(p)
    base, mod = assemble(design), assemble(modified)
    return {"design": modified, "M": mod.M, "K": mod.K, "dM": mod.M - base.M, "dK": mod.K - base.K}


def _uniformity_cost(prob: DSMProblem, eq21_cost_at_zero: float):
    """p -> s_u * uniformity_residual(p) + |Lambda p|^2, with s_u making the uniformity term
    equal to Eq. 21's residual term at p = 0 (so Omega and Lambda keep their meaning)."""
    u0 = uniformity_residual(prob, np.zeros(prob.n_p))
    s_u = eq21_cost_at_zero / u0 if u0 > 0 else 1.0

    def cost(p, grad=False):
        reg = float(np.sum((prob.Lambda * p) ** 2))
        if not grad:
            return s_u * uniformity_residual(prob, p) + reg
        u, gu = uniformity_residual(prob, p, grad=True)
        return s_u * u + reg, s_u * gu + 2.0 * prob.Lambda**2 * p

    return cost


def structural_modification(
    design: FeederDesign, *, steps: int | None = None, callback=None, max_nfev: int | None = None
) -> DSMResult:
    """The DSM of ``design`` with the objective its settings choose (``dsm.objective``).

    ``"eq21"``: Eq. 21 by homotopy (``homotopy_modification``).  ``"uniformity"``: p minimises
    the residual the best-uniformity forces leave (``uniformity_modification``), started from
    Eq. 21's optimum and from p = 0; both objectives at both optima are in ``comparison``.
    Then, when set, the floor bound (``floor_constrained_modification``) and the least drive
    force within ``dsm.cost_slack`` of the objective (``force_reduced_modification``).
    """
    eq21 = homotopy_modification(design, steps=steps, callback=callback, max_nfev=max_nfev)
    res = eq21 if design.dsm.objective == "eq21" else uniformity_modification(design, eq21)
    if design.dsm.max_floor_ratio is not None:
        res = floor_constrained_modification(design, res, design.dsm.max_floor_ratio)
    if design.dsm.reduce_forces:
        res = force_reduced_modification(design, res, design.dsm.cost_slack)
    return res


def _bounded_gradient(f, y, h: float = 1e-6):
    """Finite differences in [0, 1]^n: central inside, one-sided at a bound."""
    y = np.clip(y, 0.0, 1.0)
    g = np.empty(len(y))
    for i in range(len(y)):
        a, b = max(y[i] - h, 0.0), min(y[i] + h, 1.0)
        ya, yb = y.copy(), y.copy()
        ya[i], yb[i] = a, b
        g[i] = (f(yb) - f(ya)) / (b - a)
    return g


def _scaled_objective(prob: DSMProblem, first: DSMResult, lo, span):
    """The objective ``first`` minimised (Eq. 21 with the unassigned amplitudes at their best,
    or the uniformity cost) over y in [0, 1]^n (p = lo + y span), divided by its value at
    p = 0, with its gradient (Eq. 21: the partial one in p, by the envelope theorem; the
    uniformity cost: finite differences).  Returns (fun, jac, scale)."""
    ucost = _uniformity_cost(prob, first.cost_initial) if first.objective == "uniformity" else None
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

    def jac(y):
        g = objective(y)[1]
        return g if g is not None else _bounded_gradient(fun, y)

    return fun, jac, scale


def _floor_ratio(design: FeederDesign, p, floor0: float) -> float:
    modified = design.with_modification(p)
    return design_floor(assemble(modified), modified).rms / floor0


def _floor_margin(design: FeederDesign, ratio: float, floor0: float, lo, span):
    """y -> ratio - (floor of the design at p = lo + y span) / floor0: >= 0 within the bound."""
    return lambda y: ratio - _floor_ratio(design, lo + np.clip(y, 0.0, 1.0) * span, floor0)


def floor_constrained_modification(
    design: FeederDesign, first: DSMResult, ratio: float
) -> DSMResult:
    """Refine ``first`` so that the modified design's non-minimum-phase floor stays within
    ``ratio`` times the original's (``limits``: the least imposed error any causal forces
    from rest leave).

    The objective is the one ``first`` minimised (Eq. 21 with the unassigned amplitudes at
    their best, whose gradient in p is the partial one by the envelope theorem, or the
    uniformity cost); the floor's gradient is by central differences.  SLSQP, in variables
    scaled to [0, 1], from p = 0 (always feasible) and from ``first``'s p; the best feasible
    end point is kept.  Already feasible: ``first`` is returned with the figures recorded.
    """
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    prob = first.problem
    floor0 = design_floor(assemble(design), design).rms
    if floor0 <= 0.0:
        return replace(
            first,
            comparison={
                **first.comparison,
                "floor": {"original": floor0, "modified": 0.0, "bound_ratio": ratio},
            },
        )
    r_first = _floor_ratio(design, first.p, floor0)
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
    fun, jac, scale = _scaled_objective(prob, first, lo, span)
    margin = _floor_margin(design, ratio, floor0, lo, span)

    def margin_jac(y):
        return _bounded_gradient(margin, y)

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
        msg = f"no modification found with a floor within {ratio:g} x the original's; the original design is kept"
        p, r = zero, None
    else:
        p, r = lo + best[1] * span, best[2]
        msg = f"floor within {ratio:g} x the original's (SLSQP: {r.message})"
    x, c_final = prob.best_unassigned(p)
    mod = _modified(design, p)
    r_final = _floor_ratio(design, p, floor0)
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
        active=_active_bounds(prob, p),
        seconds=first.seconds + time.perf_counter() - t0,
        comparison={
            **first.comparison,
            "floor": {**info, "modified": r_final * floor0, "ratio": r_final},
        },
        **mod,
    )


def drive_force_ms(design: FeederDesign, prob: DSMProblem):
    """p -> (F, dF/dp): F [N^2] the mean square of the forces that impose the outputs exactly
    in steady state (the periodic inverse of the damped model) over the DSM's dominant
    harmonics, for the design p.

    f_k = G_k^-1 E_k with G_k = S P_k^-1 B and P_k = (1 + j w_k beta) K + (j w_k alpha - w_k^2) M;
    dF/dp_j = sum_k Re(v_k^H dP_k,j x_k) with x_k = P_k^-1 B f_k and v_k = P_k^-H S^T G_k^-H f_k.
    """
    ref = Reference(design.reference)
    S = assemble(design).selection(design.outputs)
    E = ref.phasors(design.outputs, prob.orders).astype(complex)

    def ms(p, grad=False):
        M = prob.M0 + np.tensordot(p, prob.dM, axes=1)
        K = prob.K0 + np.tensordot(p, prob.dK, axes=1)
        total, g = 0.0, np.zeros(prob.n_p)
        for k, w in enumerate(prob.w):
            a, b = 1 + 1j * w * prob.beta, 1j * w * prob.alpha - w * w
            P = a * K + b * M
            X = np.linalg.solve(P, prob.B)
            G = S @ X
            f = np.linalg.solve(G, E[k])
            total += 0.5 * float(np.vdot(f, f).real)
            if grad:
                v = np.linalg.solve(P.conj().T, S.T @ np.linalg.solve(G.conj().T, f))
                xf = X @ f
                g += np.real(np.einsum("i,jik,k->j", v.conj(), a * prob.dK + b * prob.dM, xf))
        return (total, g) if grad else total

    return ms


def force_reduced_modification(design: FeederDesign, first: DSMResult, slack: float) -> DSMResult:
    """Within the objective's optimum, the design that needs the least drive force.

    The objective (Eq. 21, or the uniformity cost) leaves some variables almost free: the
    actuator masses, for one, hardly enter the internal dynamics that the harmonic problem
    shapes (the free strokes absorb them), so Lambda alone sets them; yet they set the
    forces.  This minimises ``drive_force_ms`` over the variables that the objective hardly
    sees (across its whole range one changes the objective by less than ``slack`` times it,
    by its gradient and curvature at ``first``'s p; the others stay), subject to the
    objective staying within (1 + ``slack``) of ``first``'s (and, with
    ``dsm.max_floor_ratio``, the floor bound): SLSQP in variables scaled to [0, 1] with the
    analytic force gradient.  ``first`` is kept when nothing better is found.
    """
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    prob = first.problem
    lo, hi = prob.lower, prob.upper
    span = np.where(hi > lo, hi - lo, 1.0)
    fun, jac, scale = _scaled_objective(prob, first, lo, span)
    y0 = np.clip((first.p - lo) / span, 0.0, 1.0)
    c0 = fun(y0)
    ms = drive_force_ms(design, prob)
    f0 = ms(first.p)

    # the variables the objective hardly sees: moving one across its whole range changes the
    # objective by less than the slack (curvature from differences of its gradient)
    curv = np.empty(prob.n_p)
    for i, e in enumerate(np.eye(prob.n_p)):
        yp, ym = np.clip(y0 + 1e-4 * e, 0.0, 1.0), np.clip(y0 - 1e-4 * e, 0.0, 1.0)
        curv[i] = (jac(yp)[i] - jac(ym)[i]) / (yp[i] - ym[i])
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

    cons = [{"type": "ineq", "fun": keep, "jac": lambda a: -jac(full(a))[flat] / (slack * c0)}]
    ratio = design.dsm.max_floor_ratio
    if ratio is not None:
        floor0 = design_floor(assemble(design), design).rms
        if floor0 > 0.0:
            margin_y = _floor_margin(design, ratio, floor0, lo, span)

            def margin(a):
                return margin_y(full(a))

            cons.append(
                {"type": "ineq", "fun": margin, "jac": lambda a: _bounded_gradient(margin, a)}
            )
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
    msg = f"drive force RMS {np.sqrt(f1 / f0) * 100 - 100:+.1f} % within {slack:g} of the objective (SLSQP: {r.message})"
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
        active=_active_bounds(prob, p),
        seconds=first.seconds + time.perf_counter() - t0,
        comparison={**first.comparison, "forces": {**info, "after": f1, "reduced": True}},
        **_modified(design, p),
    )


def uniformity_modification(design: FeederDesign, eq21: DSMResult) -> DSMResult:
    """Minimise s_u * uniformity_residual(p) + |Lambda p|^2 within the bounds.

    s_u makes the uniformity term equal to Eq. 21's residual term at p = 0, so the Omega and
    Lambda of the model file keep their relative meaning.
    """
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    prob = eq21.problem
    zero = np.zeros(prob.n_p)
    u0 = uniformity_residual(prob, zero)
    span = prob.scale()[: prob.n_p]
    ucost = _uniformity_cost(prob, eq21.cost_initial)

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
            "eq21": uniformity_residual(prob, eq21.p),
            "uniformity": uniformity_residual(prob, p),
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
        active=_active_bounds(prob, p),
        seconds=eq21.seconds + time.perf_counter() - t0,
        problem=prob,
        objective="uniformity",
        comparison=comparison,
        **_modified(design, p),
    )


def homotopy_modification(
    design: FeederDesign, *, steps: int | None = None, callback=None, max_nfev: int | None = None
) -> DSMResult:
    """Solve the DSM problem of ``design`` by homotopy (Eq. 23).

    ``callback(step, lam, cost, p)`` is called after every step (progress).  ``steps``
    overrides ``design.dsm.homotopy_steps``; ``max_nfev`` bounds each step's evaluations.
    """
    t0 = time.perf_counter()
    prob = dsm_problem(design)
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
        active=_active_bounds(prob, p),
        seconds=time.perf_counter() - t0,
        problem=prob,
        **_modified(design, p),
    )
