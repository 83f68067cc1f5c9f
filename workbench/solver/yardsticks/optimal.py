"""Least-squares forces from rest: the best open-loop forces for the imposed outputs over the run.

A yardstick for the causal inverse dynamics (Eqs. 9, 6, 10), beside the exact periodic inverse
and the best-uniformity forces (``periodic``).  The whole reference is known before the
feeder starts, so open-loop forces may be planned over the whole run at once: among forces
that start from rest (f(0) = 0, z(0) = z'(0) = 0) and are piecewise linear on knots every
``knot_spacing``, find the ones that minimise

    J(f) = int_0^H |W (eta_des(t) - S z(t))|^2 dt / int_0^H |W eta_des(t)|^2 dt
           + mu int_0^H |f(t)|^2 dt / (H f_scale^2)

with z from Eq. 1 (exact discretization, first-order hold: a piecewise-linear force is held
exactly), H the run plus one period (so the run's last period carries no end effect of the
finite horizon), W the per-output weights and mu (``yardsticks.optimal_force_weight``) a
Tikhonov weight against the force scale f_scale (the RMS of the exact periodic inverse forces),
optionally with every force within +-``force_bound`` (a box-constrained quadratic program,
``box_qp``).
The problem is linear least squares: the output response to each knot's hat is the response
to the first hat shifted in time (Eq. 1 is time-invariant), so three simulations of the model
give the whole matrix.

No causal forces from rest get below the non-minimum-phase floor (``limits``); these
approach it as the knots get denser and mu smaller, which the tests check.  The causal chain
with output redefinition is one particular causal inverse; the gap between its run and this
one is what a better redefinition could still gain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..inverse.simulation import simulate
from ..model.assembly import MechanicalSystem

__all__ = ["OptimalForces", "box_qp", "optimal_forces", "phasors_of_last_period"]


@dataclass(frozen=True)
class OptimalForces:
    """Knot times ``t_knots`` (from 0) and forces ``f_knots`` [knots x N_A] (f(0) = 0); the
    relative error term ``error_term`` and force term ``force_term`` of J at the optimum."""

    t_knots: np.ndarray
    f_knots: np.ndarray
    horizon: float
    knot_spacing: float
    force_weight: float
    error_term: float
    force_term: float
    on_bound: int = 0

    def at(self, t) -> np.ndarray:
        """The forces at times ``t`` [len(t) x N_A] (linear between knots, 0 after the horizon)."""
        t = np.asarray(t, float)
        return np.stack(
            [
                np.interp(t, self.t_knots, self.f_knots[:, a], right=0.0)
                for a in range(self.f_knots.shape[1])
            ],
            axis=1,
        )


def optimal_forces(
    system: MechanicalSystem,
    outputs,
    eta_fn,
    duration: float,
    period: float,
    *,
    knot_spacing: float,
    force_weight: float,
    substeps: int = 5,
    force_scale: float = 1.0,
    weights=None,
    force_bound: float | None = None,
) -> OptimalForces:
    """Least-squares forces from rest for ``outputs`` to follow ``eta_fn(t)``.

    Minimises J(f) of the module's docstring (the error of eta = S z, z from Eq. 1 from rest,
    plus the Tikhonov force term) over piecewise-linear forces on knots every ``knot_spacing``
    with f(0) = 0, over the horizon H = ``duration`` + ``period``.

    Parameters
    ----------
    system : MechanicalSystem
        The assembly (Eq. 1).
    outputs : sequence of str
        The imposed outputs (Eq. 5).
    eta_fn : callable
        ``eta_fn(t)`` -> [len(outputs) x len(t)] the desired outputs.
    duration : float
        The run's length [s].
    period : float
        The reference's period T [s]: the horizon runs one period past the run.
    knot_spacing : float
        The knots' spacing [s] (the setting ``yardsticks.knot_spacing``).
    substeps : int
        Error samples per knot interval (the error integral is sampled every
        ``knot_spacing / substeps``).
    force_weight : float
        mu, the force term's weight (the setting ``yardsticks.optimal_force_weight``).
    force_scale : float
        f_scale [N], the force that ``force_weight`` refers to.
    weights : array_like, optional
        W, one weight per output (e.g. 1 / tolerance).
    force_bound : float, optional
        Every force within +- this [N] (``box_qp``).

    Returns
    -------
    OptimalForces
        The knot forces and the two terms of J at the optimum.

    Raises
    ------
    ValueError
        Too many unknowns (more than 6000) for the knot spacing.
    numpy.linalg.LinAlgError
        A singular least squares (some force pattern moves no imposed output, mu = 0).
    """
    if knot_spacing <= 0 or not np.isfinite(knot_spacing):
        raise ValueError(f"yardsticks.knot_spacing: must be a positive time, got {knot_spacing!r}")
    nb = int(np.ceil((float(duration) + float(period)) / knot_spacing - 1e-9))
    horizon = nb * float(knot_spacing)
    na_ = system.n_inputs
    if na_ * nb > 6000:
        raise ValueError(
            f"yardsticks.knot_spacing: {knot_spacing:g} s gives {nb} knots per actuator over "
            f"{horizon:g} s, {na_ * nb} unknowns with {na_} actuators; at most 6000 (a longer "
            "spacing or a shorter run)"
        )
    he = knot_spacing / substeps
    ne = nb * substeps
    te = np.arange(ne + 1) * he
    S = system.selection(tuple(outputs))
    na, no = system.n_inputs, S.shape[0]
    w = np.ones(no) if weights is None else np.asarray(weights, float)
    # response of the outputs to a unit hat centred at the first knot, per actuator
    hat = np.zeros(ne + 1)
    k = np.arange(2 * substeps + 1)
    hat[: 2 * substeps + 1] = 1.0 - np.abs(k - substeps) / substeps
    resp = np.empty((na, ne + 1, no))
    for a in range(na):
        f = np.zeros((ne + 1, na))
        f[:, a] = hat
        resp[a] = simulate(system, f, he, integrator="exact", hold="foh").z @ S.T
    rw = resp * w[None, None, :]
    bw = (
        np.asarray(eta_fn(te), float).T * w[None, :]
    )  # [ne+1 x no]; sample 0 (rest) carries no error
    bw[0] = 0.0
    N, g = _normal_equations(rw, bw, nb, substeps)
    e_norm = float(np.sum(bw**2)) or 1.0
    f_norm = (
        horizon * float(force_scale) ** 2 / knot_spacing
    )  # sum of f_j^2 ~ int f^2 dt / knot_spacing
    mu = float(force_weight) * e_norm / f_norm
    N[np.diag_indices_from(N)] += mu
    c, active = box_qp(N, g, None if force_bound is None else float(force_bound))
    r = bw - _response(rw, c.reshape(na, nb), substeps)
    fk = np.vstack([np.zeros(na), c.reshape(na, nb).T])
    return OptimalForces(
        t_knots=np.arange(nb + 1) * knot_spacing,
        f_knots=fk,
        horizon=horizon,
        knot_spacing=float(knot_spacing),
        force_weight=float(force_weight),
        error_term=float(np.sum(r**2)) / e_norm,
        force_term=mu * float(c @ c) / e_norm,
        on_bound=active,
    )


def _normal_equations(rw, bw, nb: int, sub: int):
    """A^T A and A^T b of the least squares without forming A.

    Column (a, j) of A is actuator a's hat response ``rw[a]`` delayed by j knots (sh_j = j sub
    samples), over samples 0..ne.  For i <= j and lag L = (j - i) sub the entry is
    sum_{u=0}^{ne - sh_j} rw[a][u + L] . rw[b][u]: one running sum per lag and actuator pair.
    """
    na, n1, _ = rw.shape
    ne = n1 - 1
    N = np.zeros((na, nb, na, nb))
    for k in range(nb):
        L = k * sub
        P = np.einsum("auo,buo->abu", rw[:, L:, :], rw[:, : n1 - L, :])
        C = np.cumsum(P, axis=2)
        i = np.arange(nb - k)
        vals = C[:, :, ne - (i + k) * sub]  # [a, b, i]: N[(a, i), (b, i + k)]
        N[:, i, :, i + k] = np.transpose(vals, (2, 0, 1))
        if k:
            N[:, i + k, :, i] = np.transpose(vals, (2, 1, 0))
    g = np.empty((na, nb))
    for j in range(nb):
        sh = j * sub
        g[:, j] = np.einsum("auo,uo->a", rw[:, : n1 - sh, :], bw[sh:, :])
    return N.reshape(na * nb, na * nb), g.ravel()


def _response(rw, c, sub: int):
    """The weighted outputs [ne+1 x no] under knot values ``c`` [na x nb]: each actuator's
    knot train convolved with its hat response."""
    na, n1, no = rw.shape
    y = np.zeros((n1, no))
    for a in range(na):
        train = np.zeros(n1)
        train[np.arange(c.shape[1]) * sub] = c[a]
        y += _fftconvolve0(train[:, None], rw[a])[:n1]
    return y


def _fftconvolve0(a, b):
    """``scipy.signal.fftconvolve(a, b, axes=0)`` (full) for real arrays, done as it does it
    (``scipy.fft`` at its fast length), without importing ``scipy.signal`` (about a second,
    in every process that runs the optimal forces)."""
    import scipy.fft as sfft

    n = a.shape[0] + b.shape[0] - 1
    m = sfft.next_fast_len(n, True)
    out = sfft.irfft(sfft.rfft(a, m, axis=0) * sfft.rfft(b, m, axis=0), m, axis=0)
    return out[:n]


def box_qp(N, g, bound: float | None, max_iterations: int = 100):
    """min 1/2 c^T N c - g^T c subject to |c_i| <= bound (N symmetric positive definite).

    Primal-dual active set: guess which c_i sit on a bound, solve the free ones exactly, then
    move to the bound every free one beyond it and free every bound one whose multiplier has the
    wrong sign, until the sets repeat (the KKT conditions then hold exactly).

    Parameters
    ----------
    N : ndarray
        The normal matrix.
    g : ndarray
        The right-hand side.
    bound : float or None
        The box; None: unconstrained.
    max_iterations : int
        The most active-set changes.

    Returns
    -------
    c : ndarray
        The minimiser.
    on_bound : int
        How many c_i are on a bound.
    """
    try:
        c = sla.cho_solve(sla.cho_factor(N, check_finite=False), g, check_finite=False)
    except np.linalg.LinAlgError:
        raise np.linalg.LinAlgError(
            "yardsticks.optimal_force_weight: the least squares is singular (some force pattern "
            "moves no imposed output); use a positive force weight"
        ) from None
    if bound is None or np.abs(c).max() <= bound:
        return c, 0
    lower, upper = c < -bound, c > bound
    for _ in range(max_iterations):
        fixed = lower | upper
        free = ~fixed
        cb = np.where(upper, bound, np.where(lower, -bound, 0.0))
        c = cb.copy()
        if free.any():
            rhs = g[free] - N[np.ix_(free, fixed)] @ cb[fixed]
            c[free] = sla.cho_solve(
                sla.cho_factor(N[np.ix_(free, free)], check_finite=False), rhs, check_finite=False
            )
        r = (
            N @ c - g
        )  # the multipliers of the bound ones: r >= 0 at the lower bound, r <= 0 at the upper
        new_lower = (free & (c < -bound)) | (lower & (r >= 0))
        new_upper = (free & (c > bound)) | (upper & (r <= 0))
        if np.array_equal(new_lower, lower) and np.array_equal(new_upper, upper):
            return c, int(fixed.sum())
        lower, upper = new_lower, new_upper
    raise np.linalg.LinAlgError(
        f"force bound: the active-set iteration did not settle in {max_iterations} steps"
    )


def phasors_of_last_period(t, z, omega: float, orders) -> np.ndarray:
    """Fourier phasors Z_k of the samples ``z`` over the last full period of ``t``.

    z ~ Re sum_k Z_k e^{j k omega t}, Z_0 the mean (trapezoidal rule): the steady state of a run
    that is not periodic by construction, for the steady figures.

    Parameters
    ----------
    t : ndarray
        The time grid [s].
    z : ndarray
        [len(t) x n] the samples.
    omega : float
        w_F [rad/s].
    orders : array_like of int
        The harmonics k.

    Returns
    -------
    ndarray
        [len(orders) x n] complex phasors.
    """
    t = np.asarray(t, float)
    T = 2 * np.pi / omega
    sel = t >= t[-1] - T - 1e-12
    tt, zz = t[sel], np.asarray(z)[sel]
    dt = np.diff(tt)
    wq = np.zeros(len(tt))
    wq[:-1] += dt / 2
    wq[1:] += dt / 2
    span = float(tt[-1] - tt[0])
    orders = np.asarray(orders)
    E = np.exp(-1j * omega * np.multiply.outer(orders, tt)) * wq[None, :]
    Z = (E @ zz) / span
    Z[orders != 0] *= 2.0
    return Z
