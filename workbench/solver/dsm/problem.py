"""The DSM problem (Eqs. 11-21): the modification basis, the harmonic sub-problems and Omega."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from ..inverse.partition import partition
from ..model.assembly import MechanicalSystem, assemble
from ..model.design import FeederDesign
from ..model.reference import Reference
from ..model.schema import DesignError

__all__ = ["DSMProblem", "ModificationBasis", "default_omega", "dsm_problem", "modification_basis"]


@dataclass(frozen=True)
class ModificationBasis:
    """Delta M and Delta K for a unit change of each design variable (Eqs. 15-16).

    The assembly is linear in every modifiable parameter, so M(p) = M + sum_j p_j dM_j and
    K(p) = K + sum_j p_j dK_j (Eq. 22).  ``system`` is the original design's assembly.
    """

    system: MechanicalSystem
    dM: np.ndarray  # [N_p x N x N]
    dK: np.ndarray  # [N_p x N x N]


def modification_basis(design: FeederDesign, system: MechanicalSystem) -> ModificationBasis:
    """The unit modifications of ``design``'s DSM variables (Eqs. 15-16).

    Parameters
    ----------
    design : FeederDesign
        The original design; its ``dsm.variables`` are the N_p design variables.
    system : MechanicalSystem
        Its assembly (Eq. 1).

    Returns
    -------
    ModificationBasis
        dM_j = M(e_j) - M, dK_j = K(e_j) - K for each unit vector e_j.
    """
    _variable_bounds(design)  # refused before the assemblies
    n = len(design.dsm.variables)
    dM, dK = [], []
    for j in range(n):
        e = np.zeros(n)
        e[j] = 1.0
        s1 = assemble(design.with_modification(e))
        dM.append(s1.M - system.M)
        dK.append(s1.K - system.K)
    return ModificationBasis(system=system, dM=np.array(dM), dK=np.array(dK))


def _variable_bounds(design: FeederDesign) -> tuple[np.ndarray, np.ndarray]:
    """The variables' lower and upper changes; a one-line error when there is nothing to vary."""
    variables = design.dsm.variables
    if not variables:
        raise DesignError("dsm.variables", "no design variable is defined")
    lower = np.array([v.lower for v in variables])
    upper = np.array([v.upper for v in variables])
    if np.all(lower == upper):
        raise DesignError(
            "dsm.variables", "every design variable is frozen (lower == upper): nothing to modify"
        )
    return lower, upper


@dataclass(frozen=True)
class DSMProblem:
    """Data of the harmonic DSM problem (Eqs. 17-21): everything the cost needs, nothing else."""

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

    Parameters
    ----------
    reference : ReferenceSettings or Reference
        The reference settings (or the sampled reference built from them).

    Returns
    -------
    tuple of float
        One weight Omega_k per dominant harmonic k (Eqs. 11, 21).
    """
    ref = reference if isinstance(reference, Reference) else Reference(reference)
    orders = ref.dominant_orders()
    return tuple(float(1e5 * (orders[0] / k) ** 4) for k in orders)


def dsm_problem(
    design: FeederDesign,
    n_harmonics: int | None = None,
    *,
    ref: Reference | None = None,
    basis: ModificationBasis | None = None,
) -> DSMProblem:
    """Build the harmonic DSM problem of ``design`` (Eqs. 11-21).

    The N_H harmonics are the reference's dominant ones (``reference.harmonics``, by count
    or energy; Eq. 11); ``dsm.omega`` must give one weight for each (Eq. 21).

    Parameters
    ----------
    design : FeederDesign
        The original design: its ``dsm`` settings and variables, outputs and coordinates of
        interest.
    n_harmonics : int, optional
        The number of dominant harmonics N_H instead of the reference's own choice.
    ref : Reference, optional
        ``design``'s reference, when the caller has built it already.
    basis : ModificationBasis, optional
        The unit modifications (Eqs. 15-16) and the original assembly, when already built.

    Returns
    -------
    DSMProblem
        G_k = Q_U^T (K - w_k^2 M) and dG_k,j = Q_U^T (dK_j - w_k^2 dM_j) (Eqs. 17-20), the
        desired amplitudes z_s,k^des, the bounds and weights of Eq. 21.

    Raises
    ------
    DesignError
        No design variable, all of them frozen, a weight count that differs from N_H, or no
        coordinates of interest.
    """
    settings = design.dsm
    variables = settings.variables
    lower, upper = _variable_bounds(design)
    ref = Reference(design.reference) if ref is None else ref
    orders = (
        ref.dominant_orders(count=n_harmonics) if n_harmonics is not None else ref.dominant_orders()
    )
    if len(settings.omega) != len(orders):
        raise DesignError(
            "dsm.omega",
            f"needs one weight per harmonic: {len(orders)} harmonics, "
            f"{len(settings.omega)} weights",
        )
    interest = list(dict.fromkeys(design.interest))
    if basis is None:
        basis = modification_basis(design, assemble(design))
    base = basis.system
    part = partition(base)
    na = base.n_inputs
    QU = part.Q[:, na:]
    w = ref.omega * orders
    dM, dK = basis.dM, basis.dK
    G = np.array([QU.T @ (base.K - wk * wk * base.M) for wk in w])
    dG = np.array([np.einsum("ij,pjk->pik", QU.T, dK - wk * wk * dM) for wk in w])
    labels = base.labels
    if not interest:
        raise DesignError("interest.coordinates", "the DSM needs coordinates of interest")
    amp = desired_amplitudes(ref, orders)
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
    )


def desired_amplitudes(ref: Reference, orders) -> np.ndarray:
    """2 |c_k| of the reference's shape h(t) at harmonics ``orders`` (Eq. 11).

    Every desired motion is gain * h(t), so harmonic k of all of them shares one phase, which
    drops out of the undamped problem: amplitudes only.

    Parameters
    ----------
    ref : Reference
        The reference.
    orders : array_like of int
        The harmonics k.

    Returns
    -------
    ndarray
        [len(orders)] the amplitudes of h's harmonics (h's peak is 1).
    """
    c = ref.shape_coefficients(int(np.max(orders)))[orders]
    return 2.0 * np.abs(c)
