"""Output redefinition that makes the internal dynamics regular and stable (Eqs. 8-9).

The fictitious output is eta~ = (S + D) z: the real output plus a correction D whose
non-zero columns are the coordinates the user allows (by default the actuator strokes s_i,
which make Eq. 9 regular, and the nodal rotations phi_i).  Eq. 9 for eta~ has leading matrix
Mt~ = M_UU - M_AU^T Gamma~_A^-1 Gamma~_U, regular as soon as D "sees" the actuator masses.

The paper gives no recipe for D (SPEC §3 item 4); ours is automatic:

* The exact steady-state motion z*_k for harmonic k (forces that track eta_des exactly,
  ``frequency.exact_inverse``) satisfies the fictitious output too when D z*_k = 0; then the
  causal chain is exact at that harmonic.  D is searched in the subspace that annihilates
  the dominant harmonic's exact motion.
* Within it, D minimises the predicted steady-state tracking error of the real outputs over
  the first ``harmonics`` harmonics of eta_des (``frequency.causal_chain``: Eqs. 9, 6, 10 and
  the verification Eq. 1, harmonic by harmonic), subject to every pole of Eq. 9 having real
  part <= -sigma and modulus <= max_pole (as penalties, then checked strictly).

The result reports the poles before and after, the spillover on the stable exact poles and
the predicted error per harmonic; a failure to reach the margin is reported, not raised.

A what-if loop solves nearly the same design again and again: ``RedefinitionCache`` keeps the
redefinitions already computed, keyed by a hash of the assembled matrices (Eq. 1), the
outputs (Eq. 5), the reference's phasors and every setting, so a design seen is not solved
again; and it keeps the last fictitious output and its candidates, from which the search for
an edited design starts (warm start) before the cold starts.  ``progress`` receives one event
per start and penalty round (the solver never touches a UI).

Each evaluation of the search solves Eq. 9 for the candidate (``_Problem``).  From
N = ``REDUCED_FROM`` on it works through the null spaces of the unactuated rows of Eq. 3 and,
with Rayleigh damping (C = alpha M + beta K, Eq. 1), takes Eq. 9's 2 N_U poles from the
eigenvalues of its N_U x N_U stiffness block X (``_RayleighPoles``).  Below it the full
solves run, called as numpy and scipy call LAPACK, so the shipped sessions replay bit for bit.
"""

from __future__ import annotations

import copy
import hashlib
import time
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass, replace

import numpy as np
import scipy.linalg as sla
import scipy.optimize as so

from .assembly import MechanicalSystem
from .design import RedefinitionSettings
from .frequency import causal_chain, exact_inverse, harmonic_s, receptance_B
from .internal import InternalDynamics, internal_dynamics
from .partition import OutputMap, Partition, SingularOutputError, output_map

__all__ = [
    "POLE_SAFETY",
    "RK4_REAL_LIMIT",
    "Redefinition",
    "RedefinitionCache",
    "collocated_redefinition",
    "default_allowed",
    "drive_phasors",
    "integrator_pole_bound",
    "output_redefinition",
    "redefinition_key",
    "steady_chain",
]

# N from which _Problem evaluates through null spaces (``reduced``): beyond the shipped feeders
# and the generated family (N <= 32), whose figures stay those of the full solves
REDUCED_FROM = 34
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
    """Outcome of the output redefinition.

    ``S_tilde`` is the N_A x N physical map of the fictitious output (equal to S when no
    redefinition was needed); ``internal`` the internal dynamics used for the inversion;
    ``exact`` the exact internal dynamics (Eq. 7).  ``spillover`` lists, for every stable
    finite exact pole, the nearest stabilized pole and the distance relative to |pole|.
    ``predicted_error`` holds the steady-state error phasors of the real outputs per
    harmonic ``orders`` and ``predicted_rms`` their RMS per output [m or rad].
    ``candidates`` lists the admissible candidates found (objective, score), ``chosen`` the
    index of the one used, ``candidate_maps`` their fictitious output maps (same order; the
    warm starts of a nearby design).  ``cached``: taken from a ``RedefinitionCache``
    (``seconds`` is then the lookup's); ``warm_starts``: how many starts from a
    previous design were offered (the early stop may run fewer).  ``anchor_score``: the
    least run-from-rest score along the line of edits that continued this choice (its own
    score when it was chosen afresh, after cold starts or from a cold search): the next edit's
    early stop and its check for cold starts compare with it, so a chain of edits cannot drift
    by the tolerance each time.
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
    candidates: list = field(default_factory=list)
    chosen: int = 0
    candidate_maps: tuple = ()
    cached: bool = False
    warm_starts: int = 0
    drive: str = "outputs"
    max_pole: float = float("nan")
    bound: str = ""
    fallback: str = ""
    anchor_score: float | None = None

    @property
    def exact_poles(self) -> np.ndarray:
        return self.exact.poles

    @property
    def stabilized_poles(self) -> np.ndarray:
        return self.internal.poles if self.internal is not None else np.array([], complex)


def default_allowed(labels) -> tuple[str, ...]:
    """Coordinates that may enter the fictitious output (Eq. 8) by default.

    Parameters
    ----------
    labels : sequence of str
        The coordinates' labels (``MechanicalSystem.labels``).

    Returns
    -------
    tuple of str
        The actuator strokes s_i and the nodal rotations phi_i.
    """
    return tuple(lab for lab in labels if lab.startswith("s") or lab.startswith("phi"))


def _trsyl(T, C, trana, tranb):
    """X with op(T) X + X op(T) = C for a quasi-triangular T (LAPACK dtrsyl)."""
    x, scale, info = sla.lapack.dtrsyl(T, T, C, trana=trana, tranb=tranb, isgn=1)
    if info < 0:
        raise np.linalg.LinAlgError(f"dtrsyl: illegal argument {-info}")
    return x / scale


try:  # the work size scipy.linalg.eig computes for dgeev (see ``_eig_lr``)
    from scipy.linalg.lapack import _compute_lwork
except ImportError:  # pragma: no cover - other scipy versions
    _compute_lwork = None
_GEEV_LWORK: dict[int, int] = {}


def _eig_lr(A: np.ndarray):
    """Eigenvalues and left and right eigenvectors of a real square ``A``: LAPACK dgeev called
    exactly as ``scipy.linalg.eig(A, left=True, right=True)`` calls it (same work size, so
    the same numbers), without its per-call checks and with the complex eigenvectors of
    conjugate pairs assembled at once instead of column by column."""
    n = A.shape[0]
    if _compute_lwork is None:  # a scipy without it: its own eig
        return sla.eig(A, left=True, right=True, check_finite=False)
    geev, geev_lwork = sla.get_lapack_funcs(("geev", "geev_lwork"), (A,))
    lwork = _GEEV_LWORK.get(n)
    if lwork is None:
        lwork = _GEEV_LWORK[n] = _compute_lwork(geev_lwork, n, compute_vl=True, compute_vr=True)
    wr, wi, vl, vr, info = geev(A, lwork=lwork, compute_vl=True, compute_vr=True, overwrite_a=False)
    if info != 0:
        raise np.linalg.LinAlgError(f"dgeev: info {info}")
    w = wr + 1j * wi
    idx = _pair_starts(wi)
    disjoint = idx.size < 2 or not bool(np.any(idx[1:] - idx[:-1] == 1))
    return w, _complex_eigvecs(wi, vl, idx, disjoint), _complex_eigvecs(wi, vr, idx, disjoint)


def _singular(err, flag):
    raise np.linalg.LinAlgError("Singular matrix")


try:  # the gufunc behind np.linalg.solve (see ``_solve``)
    from numpy.linalg import _umath_linalg
except ImportError:  # pragma: no cover - other numpy versions
    _umath_linalg = None


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)`` for float64 / complex128 stacks with ``b`` of shape
    (..., M, K): the same gufunc under the same error state (so the same numbers, and
    LinAlgError for a singular matrix), without the wrapper's type checks, a quarter of a
    small solve's cost."""
    global _umath_linalg
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.solve(a, b)
    sig = "DD->D" if a.dtype.kind == "c" or b.dtype.kind == "c" else "dd->d"
    try:
        with np.errstate(
            call=_singular, invalid="call", over="ignore", divide="ignore", under="ignore"
        ):
            return _umath_linalg.solve(a, b, signature=sig)
    except TypeError:  # a numpy whose private gufunc changed: the public one
        _umath_linalg = None
        return np.linalg.solve(a, b)


_LAPACK: dict = {}


def _lapack(name: str, dtype) -> object:
    """The LAPACK routine ``scipy.linalg.get_lapack_funcs`` picks for ``name`` and ``dtype``
    (looked up once)."""
    key = (name, np.dtype(dtype).char)
    fn = _LAPACK.get(key)
    if fn is None:
        fn = _LAPACK[key] = sla.get_lapack_funcs((name,), (np.empty(0, dtype),))[0]
    return fn


def _lu_factor(a: np.ndarray):
    """``scipy.linalg.lu_factor(a, check_finite=False)``: the same LAPACK getrf call on the
    same array (so the same numbers), without the batch wrapper's per-call cost; a singular
    factor is an error here (the search's evaluations treat it as inadmissible)."""
    lu, piv, info = _lapack("getrf", a.dtype)(a, overwrite_a=False)
    if info != 0:
        raise np.linalg.LinAlgError(f"getrf: info {info}")
    return lu, piv


def _lu_solve(lu_piv, b: np.ndarray, trans: int = 0) -> np.ndarray:
    """``scipy.linalg.lu_solve(lu_piv, b, trans, check_finite=False)``: the same LAPACK
    getrs call (the same numbers), without the batch wrapper's per-call cost."""
    lu, piv = lu_piv
    dtype = np.result_type(lu.dtype, b.dtype)
    x, info = _lapack("getrs", dtype)(lu, piv, b, trans=trans, overwrite_b=False)
    if info != 0:
        raise ValueError(f"getrs: illegal value in argument {-info}")
    return x


def _pair_starts(wi: np.ndarray) -> np.ndarray:
    """The first columns j of dgeev's conjugate pairs (wi[j] > 0, wi[j + 1] < 0)."""
    m = wi > 0
    m[:-1] |= wi[1:] < 0
    return np.flatnonzero(m)


def _complex_eigvecs(
    wi: np.ndarray, vin: np.ndarray, idx: np.ndarray | None = None, disjoint: bool | None = None
) -> np.ndarray:
    """dgeev's real eigenvector columns as complex ones: for a pair (wi > 0, then < 0) the
    columns j, j+1 hold the real and imaginary parts (``scipy.linalg._decomp``'s rule; the
    same numbers bit for bit).  ``idx``: ``_pair_starts(wi)``, and ``disjoint``: whether no
    two of them are adjacent, when already known."""
    if idx is None:
        idx = _pair_starts(wi)
    v = vin.astype(complex, order="F")  # dgeev's (and scipy's) column-major layout, imag +0.0
    if idx.size == 0:
        return v
    if disjoint is None:
        disjoint = idx.size < 2 or not bool(np.any(idx[1:] - idx[:-1] == 1))
    if not disjoint:  # scipy's loop
        for i in idx:
            v.imag[:, i] = vin[:, i + 1]
            np.conj(v[:, i], v[:, i + 1])
        return v
    j = idx + 1
    im = vin[:, j]
    v.imag[:, idx] = im
    v.real[:, j] = vin[:, idx]
    v.imag[:, j] = -im  # the conjugate of column idx (its sign bit flipped, as conj)
    return v


def _spillover(exact_poles: np.ndarray, stabilized: np.ndarray) -> list:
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


class _Problem:
    """Predicted error and pole penalty of a candidate fictitious output, with gradients.

    Written in physical coordinates so that D enters linearly.  For harmonic s_k the
    fictitious inversion solves [W(s_k); S + D] z~ = [0; E_k], with W(s) = Q_U^T P(s) the
    unactuated rows of Eq. 3 (this is Eq. 9 with Eq. 6 for the fictitious map), and
    q_U = Q_U^T z~.  The rest of the chain (Eq. 6 with the actual map, Eq. 10, Eq. 1) does
    not depend on D: e_k = a_k + R_k q_U.  The poles of Eq. 9 are the finite eigenvalues of
    lambda^2 [Q_U^T M; 0] + lambda [Q_U^T C; 0] + [Q_U^T K; S + D]; their derivatives
    with respect to D follow from the left and right eigenvectors.

    The full evaluation writes each candidate into work arrays the problem keeps: one object
    per thread (``copy.copy`` gives a copy its own).
    """

    def __init__(
        self,
        system,
        part,
        actual,
        S,
        s,
        E,
        sigma,
        max_pole,
        force_weight=0.0,
        min_damping=0.3,
        fast_pole=None,
        max_force_gain=None,
        duration=None,
        reduced=None,
    ):
        self.system, self.part, self.actual, self.S = system, part, actual, S
        self.s, self.E = s, E
        n, na = system.n, S.shape[0]
        self.n, self.na = n, na
        Q = part.Q
        QA, QU = Q[:, :na], Q[:, na:]
        M, C, K = system.M, system.C, system.K
        ss = s[:, None, None]
        P = ss * ss * M + ss * C + K
        self.W = np.einsum("ji,hjk->hik", QU, P)  # [H x (N-NA) x N]
        PinvB = receptance_B(system, s)
        self.PinvB = PinvB
        # forces of a planned motion z_plan: f = B_A^-1 Q_A^T P z_plan (Eq. 10); the outputs
        # they produce: S P^-1 B f (Eq. 1).  z_plan = base E + ZU q_U by Eq. 6 (actual map).
        Fp = np.einsum("kl,ml,hmn->hkn", np.linalg.inv(part.B_A), QA, P)
        Y = np.einsum("ij,hjk,hkn->hin", S, PinvB, Fp)
        GAi = np.linalg.inv(actual.Gamma_A)
        base = QA @ GAi
        ZU = (QU - QA @ GAi @ actual.Gamma_U) @ QU.T  # acting on z~ directly
        a_e = E - np.einsum("hij,jk,hk->hi", Y, base, E)
        R_e = -np.einsum("hij,jk->hik", Y, ZU)
        f_star, _ = exact_inverse(system, S, s, E, PinvB)
        a_f = np.einsum("hij,jk,hk->hi", Fp, base, E) - f_star
        R_f = np.einsum("hij,jk->hik", Fp, ZU)
        self.norm = float(np.sum(np.abs(E) ** 2))
        self.force_norm = float(np.sum(np.abs(f_star) ** 2)) or 1.0
        ce = 1.0 / np.sqrt(self.norm)
        cf = np.sqrt(force_weight / self.force_norm)
        # stacked residual r_k = a_k + R_k z~_k: relative output error, then weighted relative
        # deviation of the forces from the exact periodic ones
        self.a = np.concatenate([a_e * ce, a_f * cf], axis=1)
        self.R = np.concatenate([R_e * ce, R_f * cf], axis=1)
        # s -> infinity: f = s^2 G_inf eta~; G_inf is the high-frequency "effective mass" of
        # the fictitious inversion (columns for eta~ = e_i), bounded so that sampled forces
        # stay free of near-impulsive content
        Fi = np.linalg.inv(part.B_A) @ QA.T @ M
        eye = np.eye(na)
        self.W_inf = np.broadcast_to(QU.T @ M, (na, n - na, n)).astype(complex)
        self.E_inf = eye.astype(complex)
        self.a_inf = (Fi @ base @ eye).T.astype(complex)
        self.R_inf = np.broadcast_to(Fi @ ZU, (na, na, n)).astype(complex)
        # [W(s_k); S~] z~ = [0; E_k] has z~ = Z_k (S~ Z_k)^-1 E_k with Z_k the null space of
        # W(s_k) (N x N_A, independent of D): every evaluation then solves N_A x N_A systems
        # (the reduced evaluation from N = REDUCED_FROM on, ``reduced``; below it the full
        # solves, whose rounding the shipped sessions' recomputation reproduces exactly)
        self.reduced = n >= REDUCED_FROM if reduced is None else bool(reduced)
        self._full_systems = {}  # the full solves' constant rows, by "h" / "inf" (``_residual``)
        # with proportional damping the reduced evaluation takes Eq. 9's poles from the
        # N_U x N_U matrix X instead of the 2 N_U companion (``_rayleigh``, ``poles``)
        self.rayleigh = _rayleigh(system) if self.reduced else None
        self.Z = self.RZ = self.Z_inf = self.RZ_inf = None
        if self.reduced:
            self.Z, self.RZ = _null_space(self.W, self.R)
            self.Z_inf, self.RZ_inf = _null_space(self.W_inf[:1], self.R_inf[:1])
        if self.Z_inf is not None:
            self.Z_inf = np.broadcast_to(self.Z_inf, (na, n, na))
            self.RZ_inf = self.R_inf @ self.Z_inf
        self.total_mass = (
            float(M[system.index("xt"), system.index("xt")])
            if "xt" in system.labels
            else float(np.trace(M))
        )
        self.max_gain = (
            float(max_force_gain) if max_force_gain is not None else 50.0 * self.total_mass
        )
        # start-up transient (see ``transient``): the cascade of Eq. 9, the plan (Eqs. 6, 10)
        # and the plant (Eq. 1), and the maps from z~_k to its periodic state at t = 0
        self._Fp, self._ZU, self._base = Fp, ZU, base
        self.duration = None
        if duration is not None:
            self._setup_transient(duration)
        self.sigma, self.max_pole = float(sigma), float(max_pole)
        self.min_damping = float(min_damping)
        self.fast_pole = float(fast_pole) if fast_pole is not None else 0.1 * self.max_pole
        self.evaluations = 0

    def __copy__(self) -> _Problem:
        """A shallow copy with work arrays of its own (``_residual`` and ``_companion`` write
        each candidate into them): one object per thread, so a start run beside this one (say
        in a thread) takes ``copy.copy`` of it, as ``run_start`` does."""
        other = object.__new__(type(self))
        other.__dict__.update(self.__dict__)
        other._full_systems = {}
        return other

    def _setup_transient(self, duration: float) -> None:
        """The cascade of Eq. 9, the plan (Eqs. 6, 10) and the plant (Eq. 1), and the maps
        from z~_k to its periodic state at t = 0 (see ``transient``)."""
        system, part, actual, S, s, E = self.system, self.part, self.actual, self.S, self.s, self.E
        n, na = self.n, self.na
        QU = part.Q[:, na:]
        self.duration = duration
        Ap, Bp = system.state_space()
        self.Ap = Ap
        T = np.linalg.inv(actual.Gamma_A) @ actual.Gamma_U
        Maa, Mau, _ = part.M
        Caa, Cau, _ = part.C
        Kaa, Kau, _ = part.K
        self.BpBinv = Bp @ np.linalg.inv(part.B_A)
        self.Pm, self.Pkc = Mau - Maa @ T, np.hstack([Kau - Kaa @ T, Cau - Caa @ T])
        self.Cc = np.hstack([np.zeros((na, 2 * (n - na))), -S, np.zeros_like(S)])
        PF = np.einsum("hij,hjk->hik", self.PinvB, self._Fp)  # z_k = PF (base E + ZU z~)
        ss_ = s[:, None, None]
        QUT = np.broadcast_to(QU.T, (len(s), n - na, n))
        PFZ = PF @ self._ZU
        self.L0 = np.concatenate([QUT, ss_ * QUT, PFZ, ss_ * PFZ], axis=1)  # [H x 2(nu+n) x N]
        zb = np.einsum("hij,jk,hk->hi", PF, self._base, E)
        self.c0 = np.real(
            np.sum(
                np.concatenate([np.zeros((len(s), 2 * (n - na))), zb, s[:, None] * zb], axis=1),
                axis=0,
            )
        )
        self.signal_ms = float(np.sum(np.where(np.abs(s) == 0, 1.0, 0.5)[:, None] * np.abs(E) ** 2))

    def with_transient(self, duration: float) -> _Problem:
        """The same problem with the start-up transient over ``duration`` in its cost (the
        frequency-domain data are shared, not recomputed)."""
        other = copy.copy(self)
        other._setup_transient(duration)
        other.evaluations = 0
        return other

    # ------------------------------------------------------------------ pieces
    def _residual(self, W, E, a, R, St, grad, Z=None, RZ=None, tag=None):
        """sum |a + R z~|^2 with [W; St] z~ = [0; E] per row, and its gradient in D.

        With the null spaces Z of W (``_null_space``), z~ = Z y with (St Z) y = E, so the
        residual is a + (R Z) y and its adjoint mu solves (St Z)^H mu = (R Z)^H r: N_A x N_A
        systems.  Without them (W rank-deficient at some s_k), the full N x N solves, whose
        constant rows are kept under ``tag``.
        """
        if Z is not None:
            G = St @ Z  # [H x NA x NA]
            y = _solve(G, E[..., None])
            r = a + (RZ @ y)[..., 0]
            J = float(np.sum(r.real**2 + r.imag**2))
            if not grad:
                return J, None
            g = np.conj(np.swapaxes(RZ, 1, 2)) @ r[..., None]
            mu = _solve(np.conj(np.swapaxes(G, 1, 2)), g)[..., 0]
            zt = (Z @ y)[..., 0]
            return J, -2.0 * np.real(mu.T.conj() @ zt)
        h, nu = W.shape[0], W.shape[1]
        pre = self._full_systems.get(tag) if tag is not None else None
        if pre is None:  # [W; .], its conjugate transpose, [0; E] and R^H: the same every time
            A = np.empty((h, self.n, self.n), complex)
            A[:, :nu] = W
            A[:, nu:] = 0.0
            # the adjoint's matrix conj(A)^T: its last columns are St^T, real, so their
            # imaginary parts stay -0.0 (what np.conj gives them) and only the real ones change
            AH = np.conj(np.transpose(A, (0, 2, 1)))
            rhs = np.zeros((h, self.n), complex)
            rhs[:, nu:] = E
            pre = (A, AH, rhs[..., None], R.conj())
            if tag is not None:  # this problem's work arrays (``__copy__``: a copy has its own)
                self._full_systems[tag] = pre
        A, AH, rhs, Rc = pre
        A[:, nu:] = St
        zt = _solve(A, rhs)[..., 0]
        r = a + np.einsum("hij,hj->hi", R, zt)
        J = float(np.sum(np.abs(r) ** 2))
        if not grad:
            return J, None
        g = np.einsum("hji,hj->hi", Rc, r)  # R^H r
        AH.real[:, :, nu:] = St.T
        mu = _solve(AH, g[..., None])[..., 0]
        dJ = -2.0 * np.real(np.einsum("hi,hj->ij", mu[:, nu:].conj(), zt))
        return J, dJ

    def error(self, St, grad=False):
        """J = relative predicted error energy plus the weighted force term, and dJ/dD."""
        return self._residual(self.W, self.E, self.a, self.R, St, grad, self.Z, self.RZ, "h")

    def force_gain(self, St, grad=False):
        """||G_inf||_F [kg]: high-frequency gain from eta~'' to the forces, and its gradient."""
        J, dJ = self._residual(
            self.W_inf, self.E_inf, self.a_inf, self.R_inf, St, grad, self.Z_inf, self.RZ_inf, "inf"
        )
        g = np.sqrt(J)
        return g, (None if dJ is None else dJ / (2 * max(g, 1e-300)))

    def _eq9(self, St, need_y=True):
        """Gamma~_A, T~ = Gamma~_A^-1 Gamma~_U, LU of Mt~ and X = -Mt~^-1 Kt~,
        Y = -Mt~^-1 Ct~ (Eq. 9; Y is None without ``need_y``)."""
        G = St @ self.part.Q
        GA, GU = G[:, : self.na], G[:, self.na :]
        T = _solve(GA, GU)
        _, Mau, Muu = self.part.M
        _, Kau, Kuu = self.part.K
        lu = _lu_factor(Muu - Mau.T @ T)
        if not need_y:
            return GA, T, lu, -_lu_solve(lu, Kuu - Kau.T @ T), None
        _, Cau, Cuu = self.part.C
        nu = Muu.shape[0]
        XY = -_lu_solve(lu, np.hstack([Kuu - Kau.T @ T, Cuu - Cau.T @ T]))
        return GA, T, lu, XY[:, :nu], XY[:, nu:]

    def _backprop_eq9(self, GA9, eq9):
        """dphi/dD for a scalar phi of Eq. 9's state matrix, given G = dphi/d[X, Y] (nu x 2 nu),
        or G = dphi/dX (nu x nu) for a phi of X alone.

        X = -Mt~^-1 Kt~, Y = -Mt~^-1 Ct~ with Mt~ = M_UU - M_AU^T T~ (and likewise Kt~, Ct~),
        T~ = Gamma~_A^-1 Gamma~_U and Gamma~ = (S + D) Q: the adjoint of that chain.
        """
        na = self.na
        nu = self.n - na
        GA, T, lu, X, Y = eq9
        _, Mau, _ = self.part.M
        _, Cau, _ = self.part.C
        _, Kau, _ = self.part.K
        H = _lu_solve(lu, GA9, trans=1)
        if GA9.shape[1] == nu:  # a function of X alone (``_RayleighPoles``)
            Tbar = Mau @ H @ X.T + Kau @ H
        else:
            Hx, Hy = H[:, :nu], H[:, nu:]
            Tbar = Mau @ Hx @ X.T + Kau @ Hx + Mau @ Hy @ Y.T + Cau @ Hy
        Ubar = _solve(GA.T, Tbar)
        QA, QU = self.part.Q[:, :na], self.part.Q[:, na:]
        return Ubar @ QU.T - Ubar @ T.T @ QA.T

    def _companion(self, St, work=False):
        """Eq. 9's companion matrix [[0, I], [X, Y]] and ``_eq9``; with ``work`` written into
        this problem's work array (valid until the next call: for a caller that copies it)."""
        nu = self.n - self.na
        eq9 = self._eq9(St)
        Ac = self._full_systems.get("companion") if work else None
        if Ac is None:
            Ac = np.zeros((2 * nu, 2 * nu))
            Ac[:nu, nu:] = np.eye(nu)
            if work:
                self._full_systems["companion"] = Ac
        Ac[nu:, :nu] = eq9[3]
        Ac[nu:, nu:] = eq9[4]
        return Ac, eq9

    def poles(self, St, grad=False):
        """Finite poles of Eq. 9 for eta~ = St z (eigenvalues of its companion form) and,
        with ``grad``, the eigenvectors for ``pole_sensitivity``: left and right ones of
        every pole, or with ``reduced`` an ``_Eigenvectors`` that computes those of the
        poles a sensitivity is asked of only (with proportional damping a ``_RayleighPoles``,
        whose poles come from X's eigenvalues)."""
        if self.rayleigh is not None:
            eq9 = self._eq9(St, need_y=False)
            rp = _RayleighPoles(eq9[3], *self.rayleigh)
            if not np.all(np.isfinite(rp.lam)):
                raise np.linalg.LinAlgError("singular internal dynamics")
            return (rp.lam, None, None) if not grad else (rp.lam, rp, eq9)
        # the full path's dgeev copies it: the work array serves (not the reduced path, whose
        # ``_Eigenvectors`` keeps the matrix it is given)
        Ac, eq9 = self._companion(St, work=grad and not self.reduced)
        if not grad or self.reduced:
            lam = np.linalg.eigvals(Ac)
            if not np.all(np.isfinite(lam)):
                raise np.linalg.LinAlgError("singular internal dynamics")
            return (lam, None, None) if not grad else (lam, _Eigenvectors(Ac, lam), eq9)
        lam, vl, vr = _eig_lr(Ac)
        if not np.all(np.isfinite(lam)):
            raise np.linalg.LinAlgError("singular internal dynamics")
        return lam, (vl, vr), eq9

    def pole_sensitivity(self, w, vecs, eq9):
        """d Re(sum_k w_k lambda_k) / dD for complex weights w_k.

        A simple eigenvalue of the companion matrix A_c moves by dlambda = u^H dA_c v /
        (u^H v) (u, v its left and right eigenvectors); only A_c's lower block [X, Y]
        depends on D, and ``_backprop_eq9`` carries the sensitivity to D.
        """
        nu = self.n - self.na
        if isinstance(vecs, _RayleighPoles):
            return self._backprop_eq9(vecs.sensitivity(w), eq9)
        if isinstance(vecs, _Eigenvectors):  # only the poles with w_k != 0 need vectors
            w = np.asarray(w, complex)
            active = np.flatnonzero(w)
            G = np.zeros((nu, 2 * nu))
            if active.size:
                U, V = vecs.pairs(active)  # u_k^H v_k = 1
                G = np.real((U[nu:].conj() * w[active]) @ V.T)
            return self._backprop_eq9(G, eq9)
        vl, vr = vecs
        c = w / np.einsum("ik,ik->k", vl.conj(), vr)
        G = np.real((vl[nu:].conj() * c) @ vr.T)  # sum_k c_k conj(u_k) v_k^T, lower rows
        return self._backprop_eq9(G, eq9)

    def penalty(self, St, grad=False, margin=1.05):
        lam, vecs, eq9 = self.poles(St, grad)
        sig = self.sigma * margin
        scale = max(self.sigma, 1.0)
        rho = self.max_pole / margin
        h1 = np.maximum(0.0, (lam.real + sig) / scale)
        absl = np.maximum(np.abs(lam), 1e-300)
        h2 = np.maximum(0.0, absl / rho - 1.0)
        fast = absl > self.fast_pole
        h3 = np.where(fast, np.maximum(0.0, self.min_damping * margin + lam.real / absl), 0.0)
        pen = float(np.sum(h1**2 + h2**2 + h3**2))
        if not grad:
            return pen, lam, None
        if pen == 0.0:
            return pen, lam, np.zeros_like(St)
        # d pen / d lambda as a real gradient over (Re, Im): d pen = Re(sum (ga - i gb) dlambda)
        a, b = lam.real, lam.imag
        h2r, h3x2, absl3 = 2 * h2 / rho, 2 * h3, absl**3  # each computed once
        ga = 2 * h1 / scale + h2r * a / absl + h3x2 * b * b / absl3
        gb = h2r * b / absl - h3x2 * a * b / absl3
        return pen, lam, self.pole_sensitivity(ga - 1j * gb, vecs, eq9)

    def transient(self, St, grad=False):
        """Mean square of the start-up transient of the outputs' error over the run, relative.

        Starting from rest instead of the periodic steady state x_ss(0) leaves, in the
        cascade x' = A_c x (Eq. 9, then the plan of Eqs. 6 and 10 driving Eq. 1), the error
        e_tr(t) = -C_c e^{A_c t} x_ss(0); its energy is x_ss(0)^T W x_ss(0) with W the
        observability Gramian (A_c^T W + W A_c + C_c^T C_c = 0).  Divided by the duration and
        the reference's mean square.  The gradient uses the adjoint Lyapunov equation.
        """
        n, na = self.n, self.na
        nu = n - na
        h = len(self.s)
        if self.Z is not None:
            Gz = St @ self.Z
            zt = (self.Z @ _solve(Gz, self.E[..., None]))[..., 0]
        else:
            A = np.empty((h, n, n), complex)
            A[:, :nu] = self.W
            A[:, nu:] = St
            rhs = np.zeros((h, n), complex)
            rhs[:, nu:] = self.E
            zt = _solve(A, rhs[..., None])[..., 0]
        x0 = self.c0 + np.real(np.einsum("hij,hj->i", self.L0, zt))
        GA, T, lu, X, Y = self._eq9(St)
        A9b = np.hstack([X, Y])
        m = 2 * nu + 2 * n
        Ac = np.zeros((m, m))
        Ac[:nu, nu : 2 * nu] = np.eye(nu)
        Ac[nu : 2 * nu, : 2 * nu] = A9b
        Ac[2 * nu :, : 2 * nu] = self.BpBinv @ (self.Pkc + self.Pm @ A9b)
        Ac[2 * nu :, 2 * nu :] = self.Ap
        if np.linalg.eigvals(Ac[: 2 * nu, : 2 * nu]).real.max() >= 0:
            # no Gramian for an unstable cascade: a flat, large value (the pole penalty acts)
            return 1.0, (np.zeros_like(St) if grad else None)
        CtC = self.Cc.T @ self.Cc
        # both Lyapunov equations share one real Schur form A_c = U T U^T (LAPACK trsyl)
        Ts, U = sla.schur(Ac, output="real", check_finite=False)
        Wg = U @ _trsyl(Ts, -(U.T @ CtC @ U), "T", "N") @ U.T
        scale = 1.0 / (self.duration * self.signal_ms)
        J = float(x0 @ Wg @ x0) * scale
        if not grad:
            return J, None
        # d/dA_c of x0^T W x0 is 2 W P with A_c P + P A_c^T + x0 x0^T = 0
        y0 = U.T @ x0
        P = U @ _trsyl(Ts, -np.outer(y0, y0), "N", "T") @ U.T
        GAc = 2.0 * Wg @ P
        GA9 = GAc[nu : 2 * nu, : 2 * nu] + (self.BpBinv @ self.Pm).T @ GAc[2 * nu :, : 2 * nu]
        dD = self._backprop_eq9(GA9, (GA, T, lu, X, Y))
        # through x0 = c0 + Re sum_k L_k z~_k, z~_k = A_k^-1 [0; E_k]
        g = 2.0 * Wg @ x0
        b = np.einsum("hji,j->hi", self.L0.conj(), g)
        if self.Z is not None:
            b = (np.conj(np.swapaxes(self.Z, 1, 2)) @ b[..., None])[..., 0]
            mu = _solve(np.conj(np.swapaxes(Gz, 1, 2)), b[..., None])[..., 0]
        else:
            mu = _solve(np.conj(np.transpose(A, (0, 2, 1))), b[..., None])[..., 0]
            mu = mu[:, nu:]
        dD = dD - np.real(np.einsum("hi,hj->ij", mu.conj(), zt))
        return J, dD * scale

    def cost(self, St, grad=False, weight=1e3):
        self.evaluations += 1
        try:
            J, dJ = self.error(St, grad)
            if self.duration is not None:
                Jt, dJt = self.transient(St, grad)
                J += Jt
                dJ = None if dJ is None else dJ + dJt
            pen, _, dP = self.penalty(St, grad)
            g, dg = self.force_gain(St, grad)
        except (np.linalg.LinAlgError, ValueError):
            return (1e6, np.zeros_like(St)) if grad else 1e6
        hg = max(0.0, g / (self.max_gain / 1.05) - 1.0)
        c = 1e6 * J + weight * (pen + hg * hg)
        if not grad:
            return c
        return c, 1e6 * dJ + weight * (dP + 2 * hg / (self.max_gain / 1.05) * dg)

    # ------------------------------------------------------------- reporting
    def evaluate(self, S_tilde):
        """Fictitious map, its internal dynamics (Eq. 9) and the chain response, or None."""
        try:
            fmap = output_map(self.part, S_tilde, what="fictitious output")
            idyn = internal_dynamics(self.part, fmap)
        except (SingularOutputError, np.linalg.LinAlgError):
            return None
        if not idyn.regular or not np.all(np.isfinite(idyn.poles)):
            return None
        chain = causal_chain(
            self.system, self.part, self.actual, idyn, fmap, self.s, self.E, self.PinvB
        )
        return fmap, idyn, chain

    def describe(self, idyn, St) -> str:
        """The constraint figures of a candidate, for messages."""
        p = idyn.poles
        r = np.abs(p)
        fast = r > self.fast_pole
        zeta = float(np.min(-p.real[fast] / r[fast])) if fast.any() else 1.0
        return (
            f"max real part {idyn.max_real:.4g} 1/s (required <= {-self.sigma:g}), "
            f"max |pole| {r.max():.4g} rad/s (bound {self.max_pole:g}), "
            f"least damping ratio {zeta:.3g} above {self.fast_pole:g} rad/s "
            f"(required >= {self.min_damping:g}), "
            f"force gain {self.force_gain(St)[0]:.4g} kg (bound {self.max_gain:.4g})"
        )

    def feasible(self, idyn, St=None) -> bool:
        p = idyn.poles
        r = np.abs(p)
        damped = np.all((r <= self.fast_pole) | (-p.real >= self.min_damping * r))
        ok = idyn.regular and p.real.max() <= -self.sigma and r.max() <= self.max_pole and damped
        return bool(ok and (St is None or self.force_gain(St)[0] <= self.max_gain))


def _null_space(W: np.ndarray, R: np.ndarray):
    """Null spaces Z_k (N x N_A, orthonormal) of W_k [H x (N - N_A) x N] and R_k Z_k, or
    (None, None) when some W_k is rank-deficient (the callers then solve the full systems)."""
    nu, n = W.shape[1], W.shape[2]
    _, sv, Vh = np.linalg.svd(W)
    if sv.size == 0 or np.any(sv[:, -1] <= 1e-12 * sv[:, 0]):
        return None, None
    Z = np.conj(np.swapaxes(Vh[:, nu:, :], 1, 2))  # [H x N x N_A]
    if Z.shape[2] != n - nu:
        return None, None
    return Z, R @ Z


def _rayleigh(system, rtol: float = 1e-10):
    """(alpha, beta) when C = alpha M + beta K to ``rtol`` (Rayleigh damping, as
    ``assembly.assemble`` builds it), else None."""
    M, C, K = system.M, system.C, system.K
    cn = float(np.linalg.norm(C))
    if cn == 0.0:
        return 0.0, 0.0
    A = np.stack([M.ravel(), K.ravel()], axis=1)
    (alpha, beta), *_ = np.linalg.lstsq(A, C.ravel(), rcond=None)
    if np.linalg.norm(C - alpha * M - beta * K) > rtol * cn:
        return None
    return float(alpha), float(beta)


class _RayleighPoles:
    """Eq. 9's poles from the N_U x N_U matrix X = -Mt~^-1 Kt~ when C = alpha M + beta K.

    Then Ct~ = alpha Mt~ + beta Kt~ (the same T~ enters all three), so Y = -alpha I + beta X
    and every eigenvalue mu of X (omega = -mu, Kt~ v = omega Mt~ v) gives the two roots of
    lambda^2 + (alpha + beta omega) lambda + omega = 0 (taken as q = -(b + sqrt(b^2 - 4 omega))
    / 2 with the root's sign that avoids cancellation, and omega / q): the 2 N_U poles of the
    companion form from an eigenproblem of half its size, an eighth of the work.  A
    sensitivity d Re(sum w_k lambda_k) carries through each root pair's dlambda / domega
    (``sensitivity``) to the eigenvalue derivatives of X (left and right vectors by
    ``_Eigenvectors`` for the poles asked of only)."""

    def __init__(self, X: np.ndarray, alpha: float, beta: float):
        mu = np.linalg.eigvals(X)
        om = -mu
        b = alpha + beta * om
        sq = np.sqrt(b * b - 4.0 * om + 0j)
        sq = np.where(np.real(np.conj(b) * sq) < 0, -sq, sq)
        q = -(b + sq) / 2.0
        safe = np.where(q == 0, 1.0, q)
        lam2 = np.where(q == 0, 0.0, om / safe)
        self.X, self.mu, self.beta = X, mu, beta
        self.lam = np.concatenate([q, lam2])  # lam[j], lam[j + N_U] belong to mu[j]
        self._vecs = None

    def sensitivity(self, w) -> np.ndarray:
        """G = d Re(sum_k w_k lambda_k) / dX (N_U x N_U).

        A root pair (lambda_1, lambda_2) of one omega moves by dlambda_1 = -(1 + beta
        lambda_1) / (lambda_1 - lambda_2) domega and dlambda_2 = (1 + beta lambda_2) /
        (lambda_1 - lambda_2) domega (from lambda_1 + lambda_2 = -b, lambda_1 lambda_2 =
        omega), so w_1 dlambda_1 + w_2 dlambda_2 = (w_2 (1 + beta lambda_2) - w_1 (1 + beta
        lambda_1)) / (lambda_1 - lambda_2) domega; at a double root (critical damping, where
        each root alone is not differentiable) the pair's weights are equal and that is
        -beta (w_1 + w_2) / 2 domega."""
        nu = self.mu.size
        w = np.asarray(w, complex)
        l1, l2, w1, w2 = self.lam[:nu], self.lam[nu:], w[:nu], w[nu:]
        diff = l1 - l2
        close = np.abs(diff) <= 1e-12 * np.maximum(np.maximum(np.abs(l1), np.abs(l2)), 1.0)
        num = w2 * (1.0 + self.beta * l2) - w1 * (1.0 + self.beta * l1)
        Wom = np.where(close, -self.beta * (w1 + w2) / 2.0, num / np.where(close, 1.0, diff))
        Wm = -Wom  # d/dmu, as omega = -mu
        active = np.flatnonzero(Wm)
        if active.size == 0:
            return np.zeros((nu, nu))
        if self._vecs is None:
            self._vecs = _Eigenvectors(self.X, self.mu)
        U, V = self._vecs.pairs(active)  # u_k^H v_k = 1
        return np.real((U.conj() * Wm[active]) @ V.T)


class _Eigenvectors:
    """Right and left eigenvectors of the companion matrix ``Ac`` for chosen eigenvalues of
    ``lam``, normalised so that u_k^H v_k = 1.

    A few poles (the active constraints): inverse iteration, one complex LU of Ac - lambda_k I
    per conjugate pair (the pair's second member is the conjugate); many: one full
    eigendecomposition, the left vectors from V^-1."""

    def __init__(self, Ac: np.ndarray, lam: np.ndarray):
        self.Ac, self.lam = Ac, lam
        self._full = None
        self._one = {}

    def _inverse_iteration(self, k):
        lam, m = self.lam[k], self.Ac.shape[0]
        scale = max(np.abs(lam), 1.0)
        shifted = self.Ac - (lam + 1e-12 * scale * (1 + 1j)) * np.eye(m)
        lu = sla.lu_factor(shifted, check_finite=False)
        start = np.full(m, 1.0 / np.sqrt(m), complex) + 1e-3j * np.arange(m) / m
        v, u = start, start
        for _ in range(2):
            v = sla.lu_solve(lu, v, check_finite=False)
            v /= np.linalg.norm(v)
            u = sla.lu_solve(lu, u, trans=2, check_finite=False)
            u /= np.linalg.norm(u)
        return u / np.conj(np.vdot(u, v)), v

    def pairs(self, idx):
        """(U, V): columns u_k, v_k for the eigenvalues ``idx``."""
        idx = np.asarray(idx)
        m = self.Ac.shape[0]
        if self._full is None and idx.size > max(4, m // 8):
            lam, V = np.linalg.eig(self.Ac)
            # match the ordering of self.lam (np.linalg.eig and eigvals agree; guard anyway)
            order = [int(np.argmin(np.abs(lam - x))) for x in self.lam]
            V = V[:, order]
            Ui = np.linalg.inv(V).conj().T  # columns u_k with u_k^H v_k = 1
            self._full = (Ui, V)
        if self._full is not None:
            return self._full[0][:, idx], self._full[1][:, idx]
        U = np.empty((m, idx.size), complex)
        V = np.empty((m, idx.size), complex)
        for j, k in enumerate(idx):
            k = int(k)
            if k not in self._one:
                lam = self.lam[k]
                if lam.imag < 0:
                    partner = int(np.argmin(np.abs(self.lam - np.conj(lam))))
                    if partner not in self._one:
                        self._one[partner] = self._inverse_iteration(partner)
                    u, v = self._one[partner]
                    self._one[k] = (np.conj(u), np.conj(v))
                else:
                    self._one[k] = self._inverse_iteration(k)
            U[:, j], V[:, j] = self._one[k]
        return U, V


def _feed(h, obj) -> None:
    """Feed ``obj``'s content to the hash ``h``: arrays by their bytes, dataclasses field by
    field, mappings sorted by key, sequences item by item, scalars by ``repr`` (exact for
    floats), each tagged by its type so that different structures cannot collide."""
    if isinstance(obj, np.ndarray) or isinstance(obj, np.generic):
        a = np.ascontiguousarray(obj)
        h.update(f"<a{a.dtype.str}{a.shape}>".encode())
        h.update(a.tobytes())
    elif is_dataclass(obj) and not isinstance(obj, type):
        h.update(f"<d{type(obj).__qualname__}>".encode())
        for f in fields(obj):
            h.update(f.name.encode())
            _feed(h, getattr(obj, f.name))
    elif isinstance(obj, Mapping):
        h.update(f"<m{len(obj)}>".encode())
        for k in sorted(obj, key=repr):
            _feed(h, k)
            _feed(h, obj[k])
    elif isinstance(obj, (list, tuple)):
        h.update(f"<s{len(obj)}>".encode())
        for item in obj:
            _feed(h, item)
    else:
        h.update(f"<{type(obj).__name__}:{obj!r}>".encode())


def redefinition_key(
    system: MechanicalSystem,
    S: np.ndarray,
    omega: float,
    gains,
    shape_coefficients,
    settings: dict,
    context=None,
) -> str:
    """Content hash of everything a redefinition (Eqs. 8-9) depends on.

    Parameters
    ----------
    system : MechanicalSystem
        M, C, K, B and the labels (Eq. 1).
    S : ndarray [N_A x N]
        The outputs' map (Eq. 5).
    omega, gains, shape_coefficients
        The reference's fundamental [rad/s], amplitudes and shape coefficients (Eq. 11).
    settings : dict
        The search's settings.
    context : object, optional
        What a caller's time-domain ``select`` depends on (e.g. the reference and the
        run's grid).

    Returns
    -------
    str
        SHA-256, hex: arrays by their bytes, dataclasses field by field, floats exactly.
    """
    h = hashlib.sha256()
    _feed(
        h,
        (
            system.M,
            system.C,
            system.K,
            system.B,
            system.labels,
            system.forces,
            S,
            float(omega),
            np.asarray(gains, float),
            np.asarray(shape_coefficients),
            settings,
            context,
        ),
    )
    return h.hexdigest()


class RedefinitionCache:
    """Redefinitions already computed (at most ``size``, the least recently used dropped),
    and the last one computed, whose fictitious output and candidates seed the next search
    (``warm_starts``).  In memory only; one per process (the dashboard's worker keeps one
    between jobs).  ``hits`` and ``misses`` count the lookups.  ``view(lineage)``: the same
    store with its own ``last``, for a caller that solves several lines of designs in turn
    (a study's original and modified designs: each warm-starts from its own previous one)."""

    def __init__(self, size: int = 64, warm: bool = True):
        self.size, self.warm = int(size), bool(warm)
        self._store: OrderedDict[str, Redefinition] = OrderedDict()
        self.last: Redefinition | None = None
        self.hits = self.misses = 0
        self._views: dict[str, RedefinitionCache] = {}
        # beside the redefinitions, the study's DSM selections by design (``study``): the DSM
        # has no warm start, so a design met again has the same modification
        self.modifications: OrderedDict[str, object] = OrderedDict()

    def view(self, lineage: str) -> RedefinitionCache:
        """A cache sharing this one's store, with its own ``last`` (and counters); the same
        object for the same ``lineage``."""
        v = self._views.get(lineage)
        if v is None:
            v = RedefinitionCache(self.size, self.warm)
            v._store = self._store
            v.modifications = self.modifications
            self._views[lineage] = v
        return v

    def __len__(self) -> int:
        return len(self._store)

    # the study's DSM selections (``study.cached_selection``), by the design's content hash
    SELECTIONS = 16

    def get_selection(self, key: str):
        """The DSM selection kept for the design whose content hash is ``key``, or None."""
        hit = self.modifications.get(key)
        if hit is not None:
            self.modifications.move_to_end(key)
        return hit

    def has_selection(self, key: str) -> bool:
        return key in self.modifications

    def put_selection(self, key: str, selection) -> None:
        """Keep ``selection`` (at most ``SELECTIONS``, the least recently used dropped)."""
        self.modifications[key] = selection
        self.modifications.move_to_end(key)
        while len(self.modifications) > self.SELECTIONS:
            self.modifications.popitem(last=False)

    def get(self, key: str) -> Redefinition | None:
        red = self._store.get(key)
        if red is None:
            self.misses += 1
            return None
        self.hits += 1
        self._store.move_to_end(key)
        return red

    def put(self, key: str, red: Redefinition) -> None:
        self._store[key] = red
        self._store.move_to_end(key)
        while len(self._store) > self.size:
            self._store.popitem(last=False)
        if red.success:
            self.last = red

    def keys(self) -> list:
        """The keys held, least recently used first."""
        return list(self._store)

    def entries(self, exclude=()) -> list:
        """(key, redefinition) pairs held, least recently used first, but those in
        ``exclude`` (say the keys a forked helper's copy held at its start)."""
        skip = set(exclude)
        return [(k, r) for k, r in self._store.items() if k not in skip]

    def absorb(self, entries) -> None:
        """Store ``entries`` ((key, redefinition) pairs, e.g. a helper's new ones) in order,
        as ``put`` does (the last successful one becomes ``last``)."""
        for k, r in entries:
            self.put(k, r)

    def last_score(self) -> float | None:
        """The ``select`` score of the last successful redefinition's choice, if it has one
        (never without ``warm``: every search then runs as a cold one)."""
        last = self.last
        if (
            not self.warm
            or last is None
            or not last.candidates
            or not (0 <= last.chosen < len(last.candidates))
        ):
            return None
        sc = last.candidates[last.chosen].get("score")
        return None if sc is None else float(sc)

    def last_anchor(self) -> float | None:
        """The last successful redefinition's ``anchor_score`` (None without ``warm``, and for
        the collocated fallback, whose warm starts are its search's candidates, not a choice)."""
        last = self.last
        if not self.warm or last is None or last.anchor_score is None or last.drive == "motion":
            return None
        return float(last.anchor_score)

    def warm_starts(self, shape) -> list:
        """The last successful redefinition's chosen map first, then its other candidates
        (only when the shape N_A x N matches; empty without ``warm``)."""
        last = self.last
        if not self.warm or last is None or last.S_tilde.shape != tuple(shape):
            return []
        if last.drive == "motion":  # the collocated fallback: the candidates its search had found
            maps = list(last.candidate_maps)
        else:
            maps = [last.S_tilde] + [
                m for i, m in enumerate(last.candidate_maps) if i != last.chosen
            ]
        return [np.array(m, float) for m in maps if m.shape == tuple(shape)]


def collocated_redefinition(
    system: MechanicalSystem,
    part: Partition,
    actual: OutputMap,
    omega: float,
    gains: np.ndarray,
    shape_coefficients: np.ndarray,
    *,
    sigma: float = 30.0,
    max_pole: float = 5e4,
    harmonics: int = 12,
    reason: str = "",
) -> Redefinition:
    """The collocated fictitious output eta~ = B^T z, driven by the exact periodic motion.

    B^T z is each actuator mass's displacement along its throw (the coordinate its force
    does work on: s_i + sin(theta) y_node + cos(theta) x_t with the force on the frame).  With
    B = Q_A R (the QR of Eq. 2), B^T Q_U = 0, so Gamma~_U = 0 and Eq. 9 becomes the structure
    with the actuator coordinates held, Mt~ = M_UU = Q_U^T M Q_U (likewise C, K): symmetric
    positive definite, hence always regular, and stable whenever C restricted to that
    subspace is positive definite (Rayleigh damping with alpha or beta > 0).  Its poles need
    not reach -sigma (an overdamped slow mode lies near -omega_i^2 / alpha).

    Driven by eta~_des = B^T z*(t) (z* the exact periodic motion for eta_des, Eq. 3 in the
    frequency domain, ramped by the reference's soft start; ``drive = "motion"``), the
    chain's unique periodic steady state is z*, so the real outputs are tracked exactly in
    steady state (``predicted_error`` ~ 0 up to rounding); only the start-up transient,
    which settles with the slowest pole, remains.  The map uses the coordinates s_i, the
    actuator nodes' y and x_t, beyond the default ``allowed`` ones.

    Parameters
    ----------
    system, part, actual : MechanicalSystem, Partition, OutputMap
        Eq. 1, its partition (Eqs. 2-3) and the real outputs (Eq. 5).
    omega, gains, shape_coefficients
        The reference's fundamental [rad/s], amplitudes and shape coefficients (Eq. 11).
    sigma : float
        The margin [1/s] the poles are reported against (not required of this output).
    max_pole : float
        Bound on |pole| [rad/s]; a faster pole fails.
    harmonics : int
        Harmonics of the predicted steady error.
    reason : str
        Why the fallback is taken (for the message).

    Returns
    -------
    Redefinition
        ``drive = "motion"``, S~ = B^T, Eq. 9 for it, the predicted error (about zero) and
        ``success`` False with the reason when its internal dynamics is not stable.
    """
    t0 = time.perf_counter()
    exact = internal_dynamics(part, actual)
    orders = np.arange(0, harmonics + 1)
    c = np.asarray(shape_coefficients)[: harmonics + 1]
    E = np.outer(np.where(orders == 0, 1.0, 2.0) * c, gains)
    s = harmonic_s(omega, orders)
    St = np.array(system.B, float).T
    head = (
        "collocated fallback (eta~ = B^T z, driven by the exact periodic motion; uses s_i, "
        "the actuator nodes' y and x_t)"
    )
    if reason:
        head += f" after {reason}"

    def out(success, message, fmap=None, idyn=None, chain=None):
        err = np.full_like(E, np.nan) if chain is None else chain.error
        rms = np.full(E.shape[1], np.nan) if chain is None else chain.error_rms()
        poles = idyn.poles if idyn is not None else np.array([], complex)
        return Redefinition(
            success=success,
            message=message,
            mode="auto",
            S_tilde=St,
            fictitious_map=fmap,
            internal=idyn,
            exact=exact,
            orders=orders,
            predicted_error=err,
            predicted_rms=rms,
            spillover=_spillover(exact.poles, poles),
            seconds=time.perf_counter() - t0,
            drive="motion",
            max_pole=float(max_pole),
            fallback=reason or "collocated",
        )

    try:
        fmap = output_map(part, St, what="collocated output")
        idyn = internal_dynamics(part, fmap)
    except (SingularOutputError, np.linalg.LinAlgError) as exc:
        return out(False, f"no stabilizing redefinition: the collocated output is singular ({exc})")
    if not idyn.regular or not np.all(np.isfinite(idyn.poles)):
        return out(
            False,
            "no stabilizing redefinition: the collocated output's internal dynamics is singular",
            fmap,
            idyn,
        )
    p = idyn.poles
    re_max, fastest = (
        float(p.real.max()) if p.size else -np.inf,
        float(np.abs(p).max()) if p.size else 0.0,
    )
    figures = f"max real part {re_max:.4g} 1/s, max |pole| {fastest:.4g} rad/s (bound {max_pole:g})"
    if re_max >= -1e-9 * max(fastest, 1.0):
        why = (
            "the feeder is undamped (C = 0): the zeros of any position output then come in "
            "pairs +-s, so no "
            "fictitious output can be stabilizing"
            if not np.any(system.C)
            else "the structure held at its actuators is undamped in some mode, or has a free "
            "rigid-body motion"
        )
        return out(
            False,
            "no stabilizing redefinition: the search found none and the collocated output, "
            "whose internal "
            f"dynamics is stable whenever the structure is damped, leaves {figures}: {why}",
            fmap,
            idyn,
        )
    PinvB = receptance_B(system, s)
    _, zstar = exact_inverse(system, actual.S, s, E, PinvB)
    chain = causal_chain(system, part, fmap, idyn, fmap, s, zstar @ St.T, PinvB)
    chain = replace(chain, E=E, eta=chain.z @ actual.S.T)  # the real outputs against eta_des
    if fastest > max_pole:
        return out(
            False,
            f"{head}: its fastest pole exceeds the bound: {figures}; the feeder's own fastest "
            "pole is "
            "about as fast: shorten simulation.ts",
            fmap,
            idyn,
            chain,
        )
    note = (
        ""
        if re_max <= -sigma
        else (
            f"; the margin -{sigma:g} 1/s is not reached (the start-up settles with a time "
            f"constant of {1.0 / -re_max:.3g} s; the steady state is exact)"
        )
    )
    return out(True, f"{head}: {figures}{note}", fmap, idyn, chain)


def drive_phasors(
    system: MechanicalSystem, actual: OutputMap, red: Redefinition, s, E, PinvB=None
) -> np.ndarray:
    """Phasors of what the fictitious output follows, harmonic by harmonic.

    Parameters
    ----------
    system : MechanicalSystem
        Eq. 1.
    actual : OutputMap
        The real outputs (Eq. 5).
    red : Redefinition
        Its ``drive`` and S~ (Eq. 8).
    s : array_like [H]
        Harmonic frequencies [1/s].
    E : array_like [H x N_A]
        The real outputs' phasors.
    PinvB : ndarray, optional
        P(s_k)^-1 B, when already computed (``frequency.receptance_B``).

    Returns
    -------
    ndarray [H x N_A]
        E itself for ``drive = "outputs"``; S~ z*_k (z* the exact periodic motion, Eq. 3 in
        the frequency domain) for ``"motion"``.
    """
    if red.drive != "motion":
        return np.asarray(E, complex)
    _, zstar = exact_inverse(
        system, actual.S, np.asarray(s, complex), np.asarray(E, complex), PinvB
    )
    return zstar @ red.S_tilde.T


def steady_chain(
    system: MechanicalSystem,
    part: Partition,
    actual: OutputMap,
    red: Redefinition,
    s,
    E,
    PinvB=None,
):
    """The causal chain's periodic steady state (Eqs. 9, 6, 10 and 1, harmonic by harmonic).

    Parameters
    ----------
    system, part, actual : MechanicalSystem, Partition, OutputMap
        Eq. 1, its partition (Eqs. 2-3) and the real outputs (Eq. 5).
    red : Redefinition
        The fictitious output (Eq. 8), its internal dynamics (Eq. 9) and its drive.
    s : array_like [H]
        Harmonic frequencies [1/s].
    E : array_like [H x N_A]
        The real outputs' desired phasors.
    PinvB : ndarray, optional
        P(s_k)^-1 B, when already computed.

    Returns
    -------
    frequency.ChainResponse
        ``frequency.causal_chain``'s result for ``red``'s drive; its ``eta`` and ``error``
        are those of the real outputs against ``E``.
    """
    if red.drive != "motion":
        return causal_chain(system, part, actual, red.internal, red.fictitious_map, s, E, PinvB)
    Et = drive_phasors(system, actual, red, s, E, PinvB)
    ch = causal_chain(
        system, part, red.fictitious_map, red.internal, red.fictitious_map, s, Et, PinvB
    )
    return replace(ch, E=np.asarray(E, complex), eta=ch.z @ actual.S.T)


def output_redefinition(
    system: MechanicalSystem,
    part: Partition,
    actual: OutputMap,
    omega: float,
    gains: np.ndarray,
    shape_coefficients: np.ndarray,
    settings: RedefinitionSettings | None = None,
    *,
    max_pole: float | None = None,
    duration: float | None = None,
    select=None,
    initial=None,
    initial_score: float | None = None,
    anchor_score: float | None = None,
    cache: RedefinitionCache | None = None,
    cache_context=None,
    progress=None,
    spawn=None,
) -> Redefinition:
    """Choose the fictitious output eta~ = S~ z (Eq. 8) that makes Eq. 9 regular and stable.

    Parameters
    ----------
    system, part, actual : MechanicalSystem, Partition, OutputMap
        The feeder (Eq. 1), its QR partition (Eqs. 2-3) and the real outputs' map
        eta = Gamma_A q_A + Gamma_U q_U (Eq. 5).
    omega : float
        The reference's fundamental [rad/s].
    gains : ndarray [N_A]
        Amplitude of each output's desired motion.
    shape_coefficients : ndarray
        Fourier coefficients c_0..c_H of the reference shape (Eq. 11); the output phasors
        are E_k = 2 gains c_k (E_0 = gains c_0), the first ``settings.harmonics`` of them
        enter the predicted error.
    settings : RedefinitionSettings, optional
        ``mode`` ("auto", "none", "manual" with ``matrix``), the margin ``sigma``, the
        coordinates ``allowed`` in D, ``harmonics``, ``force_weight``, ``min_damping``,
        ``fast_pole``, ``max_force_gain``, ``transient``, the search effort (``candidates``,
        ``max_iterations``, ``polish_iterations``) and ``score_tolerance``; the defaults
        of ``RedefinitionSettings`` when None.  ``fallback``, ``steady_tolerance`` and
        ``run_tolerance`` are the pipeline's (not used here).
    max_pole : float, optional
        Bound on |pole| of Eq. 9 [rad/s]; None: ``settings.max_pole``, which must then be
        set (the pipeline passes the integrator's bound, ``integrator_pole_bound``).
    duration : float, optional
        Length of the run from rest [s]: the start-up transient's horizon in the objective
        (with ``settings.transient``) and in the refinement (``polish_iterations``).
    select : callable, optional
        ``select(S_tilde, chain) -> (score, force mean square)`` of an admissible candidate,
        typically from a time-domain run from rest: of the candidates scoring within
        (1 + ``score_tolerance``) of the best (lower is better), the one with the least
        force is taken.  Without it the objective decides.
    initial : ndarray or sequence of ndarray, optional
        N_A x N maps tried first (say the fictitious output of a nearby design); of the
        tied candidates the one continued from the first of them is taken when it is among
        them (an edit then moves the forces a little).
    initial_score : float, optional
        The ``select`` score of the design ``initial`` came from; when none of the warm
        candidates scores within (1 + ``score_tolerance``) of it (and of ``anchor_score``),
        the cold starts add ``candidates`` more before the choice.
    anchor_score : float, optional
        The ``anchor_score`` of the design ``initial`` came from.  With it and
        ``initial_score``, when the first warm start (the previous choice, continued) ends
        admissible and scores within (1 + ``score_tolerance``) of both, it is taken without
        running the other starts (and without a helper for the next one).
    cache : RedefinitionCache, optional
        A design already solved with the same settings and ``cache_context`` (what
        ``select`` depends on) is returned from it; otherwise its last redefinition's maps
        are the first starts (after ``initial``; they begin with the stiff penalty and a
        fifth of the iterations) and the result is stored.
    progress : callable, optional
        ``progress(event)`` receives a dict per start and penalty round: ``stage``
        ("start", "iterate" every 100 evaluations, "round", "select" or "done"),
        ``run``/``runs``, ``weight``, ``found``/``needed`` (admissible candidates),
        ``evaluations``, ``fraction`` (an estimate of the share done, never decreasing)
        and ``text``.
    spawn : callable, optional
        ``spawn(fn, *args) -> handle`` with ``handle.result()`` returning ``fn(*args)``
        (re-raising its exception): the next start runs through it beside this one when
        it is needed anyway (the same result as the sequential search, which ``None``
        runs: inline).  A handle whose ``result()`` fails is run inline again; a handle
        with ``pending`` and ``poke()`` (``forking.when_parent_idle``) is poked while this
        process runs a start, and run here, reported, when still pending once needed.

    Returns
    -------
    Redefinition
        S~ (Eq. 8), the internal dynamics of Eq. 9 for it and the exact one (Eq. 7), the
        predicted steady-state error per harmonic (Eqs. 9, 6, 10 and 1 in the frequency
        domain), the spillover on the stable exact poles, the candidates and the search's
        figures.  A failure to reach the margin is reported (``success`` False), not
        raised.

    Notes
    -----
    With ``polish_iterations`` and ``duration`` the chosen candidate is refined once more
    with the start-up transient over that run added to the objective
    (``_Problem.transient``); the refinement is kept when it stays admissible and
    ``select`` scores it better.
    """
    t0 = time.perf_counter()
    st = settings if settings is not None else RedefinitionSettings()
    if max_pole is None:
        max_pole = st.max_pole
    if max_pole is None:
        raise ValueError(
            "redefinition.max_pole: not set; pass the bound the integrator follows "
            "(redefinition.integrator_pole_bound)"
        )
    max_pole = float(max_pole)
    mode, sigma, allowed, matrix = st.mode, st.sigma, st.allowed, st.matrix
    harmonics, force_weight, min_damping = st.harmonics, st.force_weight, st.min_damping
    fast_pole, max_force_gain = st.fast_pole, st.max_force_gain
    candidates, max_iterations = st.candidates, st.max_iterations
    polish_iterations, score_tolerance = st.polish_iterations, st.score_tolerance
    polish_duration = duration
    duration = duration if st.transient else None
    key = None
    if cache is not None:
        used = dict(
            mode=mode,
            sigma=sigma,
            max_pole=max_pole,
            allowed=None if allowed is None else tuple(allowed),
            matrix=None if matrix is None else np.asarray(matrix, float),
            harmonics=harmonics,
            force_weight=force_weight,
            min_damping=min_damping,
            fast_pole=fast_pole,
            max_force_gain=max_force_gain,
            duration=duration,
            candidates=candidates,
            max_iterations=max_iterations,
            polish_duration=polish_duration,
            polish_iterations=polish_iterations,
            score_tolerance=score_tolerance,
            select=select is not None,
            initial=_as_maps(initial),
        )
        coeffs = np.asarray(shape_coefficients)[: harmonics + 1]
        key = redefinition_key(system, actual.S, omega, gains, coeffs, used, cache_context)
        hit = cache.get(key)
        if hit is not None:
            if progress is not None:
                progress(
                    {
                        "stage": "done",
                        "fraction": 1.0,
                        "evaluations": 0,
                        "text": "redefinition: this design was solved before (cache)",
                    }
                )
            return replace(hit, cached=True, seconds=time.perf_counter() - t0)
        red = output_redefinition(
            system,
            part,
            actual,
            omega,
            gains,
            shape_coefficients,
            st,
            max_pole=max_pole,
            duration=polish_duration,
            select=select,
            initial=[*_as_maps(initial), *cache.warm_starts(actual.S.shape)] or None,
            initial_score=initial_score if initial is not None else cache.last_score(),
            anchor_score=anchor_score if initial is not None else cache.last_anchor(),
            progress=progress,
            spawn=spawn,
        )
        cache.put(key, red)
        return red

    done = [0.0]

    def report(stage, **kw):
        if progress is not None:
            done[0] = max(done[0], kw.get("fraction", 0.0))  # the share done never goes back
            progress({"stage": stage, **kw, "fraction": done[0]})

    exact = internal_dynamics(part, actual)
    orders = np.arange(0, harmonics + 1)
    c = np.asarray(shape_coefficients)[: harmonics + 1]
    E = np.outer(np.where(orders == 0, 1.0, 2.0) * c, gains)  # [H+1 x N_A]
    s = harmonic_s(omega, orders)
    S = actual.S
    prob = _Problem(
        system,
        part,
        actual,
        S,
        s,
        E,
        sigma,
        max_pole,
        force_weight,
        min_damping,
        fast_pole,
        max_force_gain,
        duration,
    )

    def result(success, message, S_tilde, ev):
        if ev is None:
            fmap, idyn, err, rms = None, None, np.full_like(E, np.nan), np.full(E.shape[1], np.nan)
        else:
            fmap, idyn, chain = ev
            err, rms = chain.error, chain.error_rms()
        return Redefinition(
            success=success,
            message=message,
            mode=mode,
            S_tilde=S_tilde,
            fictitious_map=fmap,
            internal=idyn,
            exact=exact,
            orders=orders,
            predicted_error=err,
            predicted_rms=rms,
            spillover=_spillover(exact.poles, idyn.poles if idyn is not None else np.array([])),
            seconds=time.perf_counter() - t0,
            evaluations=prob.evaluations,
        )

    if mode == "none" or (mode == "auto" and exact.regular and prob.feasible(exact)):
        ev = prob.evaluate(S)
        if ev is None:
            return result(
                False,
                "the exact internal dynamics is singular (a descriptor system); an exact causal "
                "inversion "
                "is impossible: use redefinition.mode = 'auto'",
                S,
                ev,
            )
        if not prob.feasible(ev[1]):
            return result(
                False,
                "the exact internal dynamics misses the settings: "
                + prob.describe(ev[1], S)
                + "; use redefinition.mode = 'auto' or relax them",
                S,
                ev,
            )
        return result(
            True,
            "exact inversion: the internal dynamics is regular and stable with the required margin",
            S,
            ev,
        )

    if mode == "manual":
        St = np.asarray(matrix, float)
        ev = prob.evaluate(St)
        if ev is None:
            return result(
                False, "the given fictitious output leaves the internal dynamics singular", St, None
            )
        ok = prob.feasible(ev[1], St)
        head = (
            "the given fictitious output is admissible: "
            if ok
            else "the given fictitious output does not reach the margin: "
        )
        return result(ok, head + prob.describe(ev[1], St), St, ev)

    labels = system.labels
    allowed = tuple(allowed) if allowed is not None else default_allowed(labels)
    cols = [labels.index(lab) for lab in allowed]
    if not cols:
        return result(
            False,
            "redefinition.allowed is empty: no coordinate may enter the fictitious output",
            S,
            None,
        )
    n_a = S.shape[0]
    # basis of the corrections D (restricted to the allowed columns) that annihilate the
    # exact steady-state motion of the dominant harmonic
    k_dom = int(np.argmax(np.abs(E[1:]).sum(axis=1))) + 1
    kk = slice(1, min(len(s), 6))
    _, zstar = exact_inverse(system, S, s[kk], E[kk], prob.PinvB[kk])
    # parameters are scaled so that x_ij = 1 means "output i moves by its own amplitude
    # through coordinate j's typical motion"
    w = np.sqrt(np.sum(np.abs(zstar[:, cols]) ** 2, axis=0))
    w = np.maximum(w, 1e-2 * np.median(w[w > 0]) if np.any(w > 0) else 1.0)
    amp = np.sqrt(np.sum(np.abs(E[kk]) ** 2, axis=0))
    amp = np.maximum(amp, 1e-3 * amp.max())
    zd = zstar[k_dom - 1, cols] / w
    Z = np.stack([zd.real, zd.imag], axis=1)
    bases = []
    U, sv, _ = np.linalg.svd(Z)
    rank = int(np.sum(sv > 1e-12 * sv.max())) if sv.size else 0
    if U.shape[1] - rank > 0:
        bases.append(U[:, rank:])
    bases.append(np.eye(len(cols)))
    # regularising starts: each fictitious output also sees "its" actuator stroke
    starts = (3e-2, 1e-1, 1e-2, -3e-2)
    s_cols = [labels.index(f"s{i + 1}") for i in range(n_a) if f"s{i + 1}" in labels]

    feasible, best_infeasible = [], None
    eye = np.eye(len(cols))
    # each run: (basis, start D); a warm start (a nearby design's fictitious output) first
    runs = []
    warm = [m for m in _as_maps(initial) if m.shape == S.shape]
    for m in warm:
        runs.append((eye, m - S, True))
    for Nb in bases:
        for eps in starts:
            D0 = np.zeros_like(S)
            for i, j in enumerate(s_cols[:n_a]):
                D0[i, j] = eps
            runs.append((Nb, D0, False))

    need, checked, scored, lineage = candidates, False, {}, None
    # what the previous choice, continued, must track within the tolerance of to be kept at once
    # (and what the warm candidates must, else cold starts run too): the lineage's least score
    keep_limit = initial_score
    if initial_score is not None and anchor_score is not None:
        keep_limit = min(initial_score, anchor_score)
    early = warm and select is not None and initial_score is not None and anchor_score is not None
    cold_added = False

    def score_of(k):
        """(score, force mean square) of candidate k by ``select`` (each scored once)."""
        if k not in scored:
            J, St, ev = feasible[k]
            scored[k] = select(St, ev[2]) if select is not None else (J, None)
        return scored[k]

    def share(done_rounds=0.0):
        return min(0.95, (len(feasible) + done_rounds) / max(candidates, 1))

    def run_start(r_i, live=True):
        """The penalty rounds of start ``r_i``: its final coordinates and evaluations used
        (``live``: in this process, with progress; else in a helper, silent)."""
        Nb, D0, is_warm = runs[r_i]
        # a start run through ``spawn`` counts its evaluations on its own copy (a thread
        # would otherwise share the counter); the arrays are only read
        pr = prob if live else copy.copy(prob)
        par = _Parametrization(S, cols, amp, w, Nb)
        fun = par.objective(pr)
        if progress is not None and live:
            fun = _ticking(fun, pr, report, r_i + 1, len(runs), share)
        if live and any(hasattr(h, "poke") for h in helpers.values()):
            fun = _poking(fun, helpers)
        x = par.coordinates(S + D0)
        ev0 = pr.evaluations
        if is_warm:
            # a nearby design's map that still meets every constraint is taken as it is: a
            # small edit then moves the forces by as little (a penalty round from it would
            # end wherever its path meets admissibility, measured 5-8 % of the force RMS
            # away after a change of 1e-8 of a spring)
            St = par.build(x)
            ev = pr.evaluate(St)
            if ev is not None and pr.feasible(ev[1], St):
                return x, pr.evaluations - ev0
        # exterior penalty, tightened until the candidate meets every constraint; a warm start
        # (a nearby design's admissible map) begins stiff so that it stays admissible
        weights = (1e5, 1e7) if is_warm else (1e3, 1e5, 1e7)
        iters = max(10, max_iterations // WARM_ITERATION_SHARE) if is_warm else max_iterations
        for k_w, weight in enumerate(weights):
            x = _lbfgsb(fun, x, args=(weight,), maxiter=iters)
            St = par.build(x)
            ev = pr.evaluate(St)
            ok = ev is not None and pr.feasible(ev[1], St)
            if live:
                report(
                    "round",
                    run=r_i + 1,
                    runs=len(runs),
                    warm=is_warm,
                    weight=weight,
                    admissible=ok,
                    found=len(feasible) + ok,
                    needed=need,
                    evaluations=pr.evaluations,
                    fraction=share((k_w + 1) / len(weights) * 0.9),
                    text=f"redefinition: start {r_i + 1}, penalty round {k_w + 1} "
                    f"(weight {weight:g}): {'admissible' if ok else 'not yet admissible'}, "
                    f"{pr.evaluations} evaluations",
                )
            if ok or ev is None:
                break
        return x, pr.evaluations - ev0

    # with ``spawn`` the next start runs beside this one (say in a forked helper) when it is
    # needed even if this one succeeds; the results are taken in order, so the outcome is the
    # sequential one
    helpers = {}
    try:
        for r_i in range(len(runs)):
            Nb, D0, is_warm = runs[r_i]
            report(
                "start",
                run=r_i + 1,
                runs=len(runs),
                warm=is_warm,
                found=len(feasible),
                needed=need,
                evaluations=prob.evaluations,
                fraction=share(),
                text=f"redefinition: {'warm ' if is_warm else ''}start {r_i + 1} of at most "
                f"{len(runs)}, {len(feasible)} of {need} candidates, "
                f"{prob.evaluations} evaluations",
            )
            nxt = r_i + 1
            if (
                spawn is not None
                and nxt < len(runs)
                and nxt not in helpers
                and len(feasible) + 1 < need
                and not (early and r_i == 0)  # the early stop may leave it unneeded
            ):
                helpers[nxt] = spawn(run_start, nxt, False)
            got = None
            if r_i in helpers:
                h = helpers.pop(r_i)
                try:
                    # a helper that never found a free core: this start runs here, reported
                    got = None if getattr(h, "pending", False) else h.result()
                except Exception:  # noqa: BLE001 - the helper failed or died: run it here
                    got = None
            if got is None:
                x, _ = run_start(r_i)
            else:
                x, used = got
                prob.evaluations += used
                report(
                    "round",
                    run=r_i + 1,
                    runs=len(runs),
                    warm=is_warm,
                    found=len(feasible),
                    needed=need,
                    evaluations=prob.evaluations,
                    fraction=share(0.9),
                    text=f"redefinition: start {r_i + 1} (run beside the previous one): "
                    f"{prob.evaluations} evaluations",
                )
            St = _Parametrization(S, cols, amp, w, Nb).build(x)
            ev = prob.evaluate(St)
            ok = ev is not None and prob.feasible(ev[1], St)
            if ev is not None:
                J = prob.error(St)[0]
                if ok:
                    if is_warm and r_i == 0:
                        lineage = len(feasible)  # the continuation of the previous design's choice
                    feasible.append((J, St, ev))
                elif best_infeasible is None or J < best_infeasible[0]:
                    best_infeasible = (J, St, ev)
            if (
                early
                and lineage is not None
                and r_i == 0
                and score_of(lineage)[0] <= (1.0 + score_tolerance) * keep_limit
            ):
                # the previous design's choice, continued, tracks within the tolerance of its
                # score there: it is kept without running the other warm starts (the tie rule
                # below keeps it too unless one of them tracked better by more than the
                # tolerance; an edit is to move the forces a little)
                break
            if len(feasible) >= need:
                if warm and not checked:
                    # the warm starts are done: keep them only when one tracks about as well as
                    # the previous design's choice did; else collect as many cold ones besides
                    checked = True
                    best = min(score_of(k)[0] for k in range(len(feasible)))
                    if (
                        initial_score is not None
                        and select is not None
                        and best > (1.0 + score_tolerance) * keep_limit
                    ):
                        need = len(feasible) + candidates
                        cold_added = True
                        report(
                            "start",
                            run=r_i + 1,
                            runs=len(runs),
                            warm=False,
                            found=len(feasible),
                            needed=need,
                            evaluations=prob.evaluations,
                            fraction=share(),
                            text="redefinition: the warm starts track worse than before "
                            f"({best:.3g} against "
                            f"{keep_limit:.3g}): cold starts too",
                        )
                        continue
                break
    finally:
        for h in helpers.values():  # started but not needed: stopped when the handle can be
            cancel = getattr(h, "cancel", None)
            if cancel is not None:
                cancel()
    if not feasible:
        if best_infeasible is None:
            return result(
                False,
                "no fictitious output over the allowed coordinates makes the internal "
                "dynamics regular",
                S,
                None,
            )
        _, St, ev = best_infeasible
        return result(
            False, "cannot reach the margin: best found has " + prob.describe(ev[1], St), St, ev
        )
    # candidates from different starts differ mostly in their start-up transient, which the
    # steady-state objective does not see: the caller's time-domain score picks among them
    report(
        "select",
        found=len(feasible),
        needed=candidates,
        evaluations=prob.evaluations,
        fraction=0.95,
        text=f"redefinition: scoring {len(feasible)} candidates by a run from rest",
    )
    scores, forces = zip(*[score_of(k) for k in range(len(feasible))], strict=True)
    i = int(np.argmin(scores))
    if forces[i] is not None and score_tolerance > 0:
        tied = [k for k, sc in enumerate(scores) if sc <= (1.0 + score_tolerance) * scores[i]]
        # after an edit, the continuation of the previous choice when it is as good: a small
        # edit then moves the forces a little instead of jumping to another local optimum
        i = lineage if lineage in tied else min(tied, key=lambda k: forces[k])
    J, St, ev = feasible[i]
    polished = None
    if polish_iterations > 0 and polish_duration is not None and duration is None:
        pt = prob.with_transient(polish_duration)
        St_p, ev_p = _polish(
            pt, _Parametrization(S, cols, amp, w, np.eye(len(cols))), St, polish_iterations
        )
        prob.evaluations += pt.evaluations
        if ev_p is not None:
            sc = select(St_p, ev_p[2])[0] if select is not None else pt.cost(St_p)
            polished = {
                "objective": float(prob.error(St_p)[0]),
                "score": float(sc),
                "accepted": bool(sc < scores[i]),
            }
            if sc < scores[i]:
                St, ev = St_p, ev_p
    res = result(
        True,
        "stabilized: "
        + prob.describe(ev[1], St)
        + (" (transient-aware refinement kept)" if polished and polished["accepted"] else ""),
        St,
        ev,
    )
    cands = [
        {
            "objective": float(c[0]),
            "score": float(sc),
            **({} if fo is None else {"force_ms": float(fo)}),
        }
        for c, sc, fo in zip(feasible, scores, forces, strict=True)
    ]
    maps = [c[1] for c in feasible]
    if polished is not None:
        cands.append({**polished, "refinement_of": i})
        maps.append(St if polished["accepted"] else feasible[i][1])
    report(
        "done",
        found=len(feasible),
        needed=candidates,
        evaluations=prob.evaluations,
        fraction=1.0,
        text=f"redefinition: done, {len(feasible)} candidates, {prob.evaluations} evaluations",
    )
    chosen = len(cands) - 1 if polished and polished["accepted"] else i
    # the previous choice continued: the lineage's anchor goes on (a polish kept can only
    # lower it); chosen afresh, or after cold starts (as good as a cold search): its own score
    anchor = cands[chosen]["score"]
    if i == lineage and keep_limit is not None and not cold_added:
        anchor = min(keep_limit, anchor)
    return replace(
        res,
        candidates=cands,
        chosen=chosen,
        candidate_maps=tuple(np.array(m) for m in maps),
        warm_starts=len(warm),
        anchor_score=float(anchor),
    )


try:  # scipy's L-BFGS-B routine itself (``_minimize_lbfgsb`` drives it; see ``_lbfgsb``)
    from scipy.optimize import _lbfgsb as _LBFGSB
except ImportError:  # pragma: no cover - other scipy versions
    _LBFGSB = None


def _lbfgsb(fun, x0, args=(), maxiter=15000, maxfun=15000):
    """``scipy.optimize.minimize(fun, x0, args, jac=True, method="L-BFGS-B", options={
    "maxiter": maxiter, "maxfun": maxfun}).x``, unbounded, with scipy's default options.

    The same routine (``setulb``) driven by the same loop as scipy's ``_minimize_lbfgsb``,
    on the same arrays, so the same iterates bit for bit (``test_redefinition``), and the
    same stops: ``maxiter`` iterations, or more than ``maxfun`` distinct evaluations (a point
    asked for again is not evaluated again, as scipy's memoisation does).  What it saves is
    the wrapper's bookkeeping around each evaluation, about 60 us of the 0.8 ms of one of the
    redefinition's.  A scipy without ``_lbfgsb.setulb`` (or whose ``setulb`` takes other
    arguments) takes scipy's own.  ``x0`` is taken as float64 (scipy would keep a float32
    one's precision); a point with NaNs is evaluated once where scipy's memoisation evaluates
    it twice (the same iterates)."""
    global _LBFGSB
    if _LBFGSB is None or not hasattr(_LBFGSB, "setulb"):  # pragma: no cover
        return so.minimize(
            fun,
            x0,
            args=args,
            jac=True,
            method="L-BFGS-B",
            options={"maxiter": maxiter, "maxfun": maxfun},
        ).x
    m, factr, pgtol, maxls = 10, 1e7, 1e-5, 20  # scipy's maxcor, ftol / eps, gtol, maxls
    x = np.array(np.asarray(x0).ravel(), dtype=np.float64)
    n = x.size
    nbd = np.zeros(n, np.int32)
    low = np.zeros(n, np.float64)
    up = np.zeros(n, np.float64)
    f = np.array(0.0, dtype=np.float64)
    g = np.zeros((n,), dtype=np.float64)
    wa = np.zeros(2 * m * n + 5 * n + 11 * m * m + 8 * m, np.float64)
    iwa = np.zeros(3 * n, dtype=np.int32)
    task = np.zeros(2, dtype=np.int32)
    ln_task = np.zeros(2, dtype=np.int32)
    lsave = np.zeros(4, dtype=np.int32)
    isave = np.zeros(44, dtype=np.int32)
    dsave = np.zeros(29, dtype=np.float64)
    last_x, last = None, None
    nfev = iterations = 0
    while True:
        g = g.astype(np.float64)
        try:
            _LBFGSB.setulb(
                m,
                x,
                low,
                up,
                nbd,
                f,
                g,
                factr,
                pgtol,
                wa,
                iwa,
                task,
                lsave,
                isave,
                dsave,
                maxls,
                ln_task,
            )
        except TypeError:  # a scipy whose private routine changed
            if nfev:
                raise
            _LBFGSB = None  # before any evaluation: scipy's own driver, from the start
            return _lbfgsb(fun, x0, args, maxiter, maxfun)
        if task[0] == 3:  # evaluate at x
            if last_x is None or not np.array_equal(x, last_x):
                last_x = x.copy()
                c, grad = fun(x.copy(), *args)
                nfev += 1
                if not np.isscalar(c):
                    c = np.asarray(c).item()
                last = (c, np.atleast_1d(grad))
            f, g = last
        elif task[0] == 1:  # a new iterate
            iterations += 1
            if iterations >= maxiter:
                task[0], task[1] = 5, 504
            elif nfev > maxfun:
                task[0], task[1] = 5, 502
        else:
            return x


def _poking(fun, helpers, every: int = 10):
    """``fun`` that also pokes the pending ``helpers`` (``forking.when_parent_idle``'s handles)
    every ``every`` evaluations, so a start waiting for a free core begins once there is one."""
    count = [0]

    def wrapped(x, weight):
        count[0] += 1
        if count[0] % every == 0:
            for h in helpers.values():
                if getattr(h, "pending", False):
                    h.poke()
        return fun(x, weight)

    return wrapped


def _ticking(fun, prob, report, run, runs, share, every: int = 100):
    """``fun`` that also reports an "iterate" event every ``every`` evaluations."""

    def g(x, weight):
        out = fun(x, weight)
        if prob.evaluations % every == 0:
            report(
                "iterate",
                run=run,
                runs=runs,
                weight=weight,
                evaluations=prob.evaluations,
                fraction=share(0.3),
                text=f"redefinition: start {run}, weight {weight:g}: "
                f"{prob.evaluations} evaluations",
            )
        return out

    return g


WARM_ITERATION_SHARE = 5  # a warm start (a nearby optimum) runs max_iterations / this per round


def _as_maps(initial) -> list:
    """``initial`` as a list of N_A x N maps (None: none; one map; or a sequence of them)."""
    if initial is None:
        return []
    if isinstance(initial, np.ndarray) and initial.ndim == 2:
        return [np.asarray(initial, float)]
    if isinstance(initial, (list, tuple)) and initial and np.ndim(initial[0]) == 1:
        return [np.asarray(initial, float)]
    return [np.asarray(m, float) for m in initial]


@dataclass(frozen=True)
class _Parametrization:
    """D restricted to the allowed columns ``cols`` and spanned by the basis ``Nb``, scaled
    so that x = 1 means "output i moves by its amplitude ``amp_i`` through column j's typical
    motion ``w_j``": S~ = S + D(x)."""

    S: np.ndarray
    cols: list
    amp: np.ndarray
    w: np.ndarray
    Nb: np.ndarray

    def build(self, x):
        D = np.zeros_like(self.S)
        D[:, self.cols] = (
            self.amp[:, None] * (x.reshape(self.S.shape[0], self.Nb.shape[1]) @ self.Nb.T)
        ) / self.w[None, :]
        return self.S + D

    def coordinates(self, St):
        """x of a map St (its projection on the basis)."""
        return (
            ((St - self.S)[:, self.cols] * self.w[None, :] / self.amp[:, None]) @ self.Nb
        ).ravel()

    def objective(self, prob):
        """(x, penalty weight) -> cost and gradient in x, for L-BFGS-B."""

        def fun(x, weight):
            c, g = prob.cost(self.build(x), grad=True, weight=weight)
            return c, ((self.amp[:, None] * g[:, self.cols] / self.w[None, :]) @ self.Nb).ravel()

        return fun


def _polish(prob: _Problem, par: _Parametrization, St, iterations: int):
    """L-BFGS-B from ``St`` on ``prob`` (with its transient term) in the parametrization
    ``par``; the result and its evaluation when it is admissible, else (St, None)."""
    # from an admissible start a stiff penalty keeps the refinement admissible in one round
    x = _lbfgsb(
        par.objective(prob),
        par.coordinates(St),
        args=(1e5,),
        maxiter=iterations,
        maxfun=2 * iterations,
    )
    St_new = par.build(x)
    ev = prob.evaluate(St_new)
    if ev is None or not prob.feasible(ev[1], St_new):
        return St, None
    return St_new, ev
