"""The damped model of a modification (Eqs. 1, 15-16, 22): M(p), K(p), Rayleigh C, figures."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.assembly import MechanicalSystem, assemble
from ..model.design import FeederDesign
from ..model.reference import Reference
from ..yardsticks.periodic import uniformity_weights
from .problem import DSMProblem, ModificationBasis, desired_amplitudes, modification_basis

__all__ = [
    "DampedModel",
    "damped_model",
    "drive_force_ms",
    "uniformity_cost",
    "uniformity_residual",
    "uniformity_residuals",
]


@dataclass(frozen=True)
class DampedModel:
    """What the refinements need besides the DSM problem: the damped model of Eq. 1 as a
    function of p (Eqs. 15-16, 22), the coordinates of interest with their uniformity weights
    and signed desired amplitudes, and the imposed outputs' selection and phasors."""

    problem: DSMProblem
    basis: ModificationBasis
    ref: Reference
    alpha: float
    beta: float
    interest_idx: np.ndarray
    interest_weights: np.ndarray
    zs_signed: np.ndarray  # [N_H x N_d] desired amplitudes of the coordinates of interest
    S: np.ndarray  # [N_A x N] selection of the imposed outputs
    E: np.ndarray  # [N_H x N_A] their desired phasors at the DSM's harmonics

    @property
    def system(self) -> MechanicalSystem:
        return self.basis.system

    @property
    def M0(self) -> np.ndarray:
        return self.basis.system.M

    @property
    def K0(self) -> np.ndarray:
        return self.basis.system.K

    @property
    def B(self) -> np.ndarray:
        return self.basis.system.B

    @property
    def dM(self) -> np.ndarray:
        return self.basis.dM

    @property
    def dK(self) -> np.ndarray:
        return self.basis.dK

    @property
    def w(self) -> np.ndarray:
        return self.problem.w

    @property
    def Omega(self) -> np.ndarray:
        return self.problem.Omega

    @property
    def Lambda(self) -> np.ndarray:
        return self.problem.Lambda

    @property
    def n_p(self) -> int:
        return self.problem.n_p


def damped_model(
    design: FeederDesign,
    problem: DSMProblem,
    *,
    ref: Reference | None = None,
    basis: ModificationBasis | None = None,
) -> DampedModel:
    """The damped model of ``design`` beside its DSM problem ``problem``.

    Parameters
    ----------
    design : FeederDesign
        The original design (damping alpha, beta of Eq. 1; outputs, coordinates of interest).
    problem : DSMProblem
        Its DSM problem (``dsm.dsm_problem``): the harmonics w_k, weights Omega and Lambda.
    ref : Reference, optional
        ``design``'s reference, when already built.
    basis : ModificationBasis, optional
        The original assembly and the unit modifications (Eqs. 15-16), when already built.

    Returns
    -------
    DampedModel
    """
    ref = Reference(design.reference) if ref is None else ref
    basis = modification_basis(design, assemble(design)) if basis is None else basis
    system = basis.system
    interest = list(dict.fromkeys(design.interest))
    gains = ref.gains(interest)
    amp = desired_amplitudes(ref, problem.orders)
    return DampedModel(
        problem=problem,
        basis=basis,
        ref=ref,
        alpha=design.damping.alpha,
        beta=design.damping.beta,
        interest_idx=np.array([system.labels.index(lab) for lab in interest]),
        interest_weights=uniformity_weights(design, design.yardsticks.rotation_length)[1],
        zs_signed=np.array([[gains[i] * a for i in range(len(interest))] for a in amp]),
        S=system.selection(design.outputs),
        E=ref.phasors(design.outputs, problem.orders).astype(complex),
    )


def uniformity_residual(model: DampedModel, p, grad: bool = False):
    """What the best-uniformity forces leave of the desired motion, for the design at p.

    sum_k Omega_k min_f sum_d w_d |(P_k(p)^-1 B f)_d - z_d,k^des|^2 with the damped model
    P_k(p) = (1 + j w_k beta) K(p) + (j w_k alpha - w_k^2) M(p) (Eqs. 1, 15-16, 22) at
    s = j k w_F, Omega_k the weights of Eq. 21.  Its gradient in p is by the envelope theorem (f
    optimal): dJ_k/dp_j = -2 Re(y^H dP_j x), x = P^-1 B f, y = P^-H S_d^T (w_d r),
    dP_j = (1 + j w beta) dK_j + (j w alpha - w^2) dM_j.

    Parameters
    ----------
    model : DampedModel
        The damped model and the DSM problem (``damped_model``).
    p : ndarray
        The changes, one per design variable.
    grad : bool
        Also return the gradient.

    Returns
    -------
    float, or (float, ndarray)
        The residual [m^2, weighted], and with ``grad`` its gradient in p.
    """
    M = model.M0 + np.tensordot(p, model.dM, axes=1)
    K = model.K0 + np.tensordot(p, model.dK, axes=1)
    total = 0.0
    g = np.zeros(len(p))
    sw = np.sqrt(model.interest_weights)
    idx = model.interest_idx
    for k, w in enumerate(model.w):
        P = (1 + 1j * w * model.beta) * K + (1j * w * model.alpha - w * w) * M
        PB = np.linalg.solve(P, model.B)
        H = PB[idx] * sw[:, None]
        b = model.zs_signed[k] * sw
        f, *_ = np.linalg.lstsq(H, b.astype(complex), rcond=None)
        r = H @ f - b
        total += model.Omega[k] * float(np.vdot(r, r).real)
        if grad:
            x = PB @ f
            rhs = np.zeros(P.shape[0], complex)
            rhs[idx] = sw * r
            y = np.linalg.solve(P.conj().T, rhs)
            yK = np.einsum("i,jik,k->j", y.conj(), model.dK, x)
            yM = np.einsum("i,jik,k->j", y.conj(), model.dM, x)
            g += (
                model.Omega[k]
                * -2.0
                * np.real((1 + 1j * w * model.beta) * yK + (1j * w * model.alpha - w * w) * yM)
            )
    return (total, g) if grad else total


def _raise_lstsq(err, flag):
    raise np.linalg.LinAlgError("SVD did not converge in Linear Least Squares")


def _stacked_lstsq(H: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.lstsq(H[..., :, :], b[..., :], rcond=None)[0]`` for every matrix of the
    stack ``H`` and right-hand side of ``b`` (broadcast): the same LAPACK call per matrix
    (numpy's gufunc, as ``lstsq`` makes it), so the same numbers."""
    try:
        from numpy.linalg import _umath_linalg
    except ImportError:  # another numpy's layout: one matrix at a time
        _umath_linalg = None
    b = np.broadcast_to(b.astype(complex), H.shape[:-1])
    if _umath_linalg is None or not hasattr(_umath_linalg, "lstsq"):
        return np.array(
            [
                np.linalg.lstsq(h, r, rcond=None)[0]
                for h, r in zip(
                    H.reshape(-1, *H.shape[-2:]), b.reshape(-1, H.shape[-2]), strict=True
                )
            ]
        ).reshape(*H.shape[:-2], H.shape[-1])
    m, n = H.shape[-2:]
    rcond = np.finfo(np.complex128).eps * max(n, m)
    with np.errstate(
        call=_raise_lstsq, invalid="call", over="ignore", divide="ignore", under="ignore"
    ):
        x = _umath_linalg.lstsq(H, b[..., None], rcond, signature="DDd->Ddid")[0]
    return x[..., 0].astype(complex, copy=True)


def uniformity_residuals(model: DampedModel, ps) -> np.ndarray:
    """``uniformity_residual(model, p)`` for every row p of ``ps``, the same numbers: the
    linear solves and least squares of every point and harmonic in one stacked call each
    (finite differences ask for many points at once; one call per point is mostly overhead).

    Parameters
    ----------
    model : DampedModel
        The damped model and the DSM problem (``damped_model``).
    ps : ndarray
        [N_points x N_p] the changes, a row per point.

    Returns
    -------
    ndarray
        [N_points] the residuals [m^2, weighted].
    """
    ps = np.asarray(ps, float)
    n = model.M0.shape[0]
    dM = model.dM.reshape(len(model.dM), -1)
    dK = model.dK.reshape(len(model.dK), -1)
    # as np.tensordot(p, dM, axes=1) computes it, point by point (a stacked product rounds
    # otherwise)
    Ms = np.array([model.M0 + np.dot(p.reshape(1, -1), dM).reshape(n, n) for p in ps])
    Ks = np.array([model.K0 + np.dot(p.reshape(1, -1), dK).reshape(n, n) for p in ps])
    sw = np.sqrt(model.interest_weights)
    P = np.array(
        [(1 + 1j * w * model.beta) * Ks + (1j * w * model.alpha - w * w) * Ms for w in model.w]
    )
    PB = np.linalg.solve(P, model.B)  # [N_H x N_points x N x N_A]
    H = PB[:, :, model.interest_idx] * sw[:, None]
    bs = np.array([model.zs_signed[k] * sw for k in range(len(model.w))])
    fs = _stacked_lstsq(H, bs[:, None, :])
    out = np.empty(len(ps))
    for i in range(len(ps)):
        total = 0.0
        for k in range(len(model.w)):
            r = H[k, i] @ fs[k, i] - bs[k]
            total += model.Omega[k] * float(np.vdot(r, r).real)
        out[i] = total
    return out


def uniformity_cost(model: DampedModel, eq21_cost_at_zero: float):
    """p -> s_u * uniformity_residual(p) + |Lambda p|^2, with s_u making the uniformity term
    equal to Eq. 21's residual term at p = 0 (so Omega and Lambda keep their meaning);
    ``cost.many(ps)`` the same for every row of ``ps`` (the same numbers)."""
    u0 = uniformity_residual(model, np.zeros(model.n_p))
    s_u = eq21_cost_at_zero / u0 if u0 > 0 else 1.0

    def reg(p):
        return float(np.sum((model.Lambda * p) ** 2))

    def cost(p, grad=False):
        if not grad:  # (the stacked residual of one point: the same number, less overhead)
            return s_u * uniformity_residuals(model, np.asarray(p, float)[None])[0] + reg(p)
        u, gu = uniformity_residual(model, p, grad=True)
        return s_u * u + reg(p), s_u * gu + 2.0 * model.Lambda**2 * p

    def many(ps):
        # (a row's sum is the one-point sum: the same pairwise reduction over its entries)
        regs = np.sum((model.Lambda * ps) ** 2, axis=1)
        return [
            s_u * u + float(g) for u, g in zip(uniformity_residuals(model, ps), regs, strict=True)
        ]

    cost.many = many
    return cost


def drive_force_ms(model: DampedModel):
    """The drive force's mean square as a function of p, with its gradient.

    F(p) [N^2] is the mean square of the forces that impose the outputs exactly in steady state
    (the periodic inverse of the damped model, Eq. 1 at s = j k w_F) over the DSM's dominant
    harmonics: f_k = G_k^-1 E_k with G_k = S P_k^-1 B and P_k = (1 + j w_k beta) K(p) +
    (j w_k alpha - w_k^2) M(p) (Eqs. 15-16, 22); dF/dp_j = sum_k Re(v_k^H dP_k,j x_k) with
    x_k = P_k^-1 B f_k and v_k = P_k^-H S^T G_k^-H f_k.

    Parameters
    ----------
    model : DampedModel
        The damped model, with the outputs' selection S and phasors E.

    Returns
    -------
    callable
        ``ms(p, grad=False)`` -> F, or (F, dF/dp) with ``grad``.
    """
    S, E = model.S, model.E

    def ms(p, grad=False):
        M = model.M0 + np.tensordot(p, model.dM, axes=1)
        K = model.K0 + np.tensordot(p, model.dK, axes=1)
        total, g = 0.0, np.zeros(model.n_p)
        for k, w in enumerate(model.w):
            a, b = 1 + 1j * w * model.beta, 1j * w * model.alpha - w * w
            P = a * K + b * M
            X = np.linalg.solve(P, model.B)
            G = S @ X
            f = np.linalg.solve(G, E[k])
            total += 0.5 * float(np.vdot(f, f).real)
            if grad:
                v = np.linalg.solve(P.conj().T, S.T @ np.linalg.solve(G.conj().T, f))
                xf = X @ f
                g += np.real(np.einsum("i,jik,k->j", v.conj(), a * model.dK + b * model.dM, xf))
        return (total, g) if grad else total

    return ms
