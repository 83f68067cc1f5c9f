"""The fictitious output by zero assignment in closed form (Eqs. 8-9, SPEC §3 item 4).

With Rayleigh damping the poles of Eq. 9 for eta~ = S~ z depend on ker S~ alone (``zeros``),
so the kernel is built from kernel vectors that assign admissible w:

1. the exact output's admissible zeros stay (their eigenvectors are in the kernel);
2. each inadmissible finite zero w_0 moves to w = |w_0| with its own input direction u_0
   ((K - w_0 M) q_0 = B u_0): a right-half-plane zero (w_0 < 0) to its mirror in w; a value
   beyond an end of the admissible interval [w_lo, w_hi] is mirrored about that end in log w
   (``zeros.mirror``: a too-fast zero w_0 > w_hi to w_hi^2 / w_0); a complex pair to |w_0| and
   ``zero_spread`` |w_0| with the real and imaginary parts of u_0 (``ZeroStructure.targets``);
3. the infinite zeros (the descriptor case of Eq. 7) all to one w_inf, with the kernel
   vectors (K - w_inf M)^-1 B U_inf, U_inf the span of their input directions (a subspace:
   no basis enters);
4. S~: the orthonormal rows spanning the complement of that kernel nearest to S's
   (``complement_map``): no basis enters either;
5. w_inf is the largest value whose high-frequency force gain ``motion_gain`` meets
   ``max_force_gain`` (a root of a continuous function, ``scipy.optimize.brentq`` in log w),
   or w_hi when the bound holds there.

The chain is then made exact harmonic by harmonic by the drive, not by the kernel:
eta~_des = S~ z*(t), z* the exact periodic motion over the first ``harmonics`` harmonics
(``causal.motion_drive``): the steady state of Eqs. 9, 6, 10 is z* whatever the kernel, and the
kernel sets the start-up (the poles) and the forces' high-frequency content (the gain).

Every step is a function of the design (no start, no path), a small edit moves the result a
little, and the whole construction costs a few eigen- and least-squares problems.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...model.assembly import MechanicalSystem
from ..partition import OutputMap, Partition
from .zeros import PoleLimits, ZeroStructure

__all__ = [
    "Assignment",
    "AssignmentError",
    "assign_zeros",
    "complement_map",
    "kernel_block",
    "motion_gain",
]


class AssignmentError(ValueError):
    """The zeros cannot be assigned for this design (the reason is the message)."""


def motion_gain(system: MechanicalSystem, S_tilde) -> float:
    """||(S~ M^-1 B)^-1||_F [kg]: the high-frequency gain from eta~'' to the forces when
    Eq. 6 uses the fictitious map itself (the motion drive: f = s^2 (S~ M^-1 B)^-1 eta~ as
    s -> infinity, since the planned motion is then the fictitious one), inf when singular."""
    G = np.asarray(S_tilde) @ np.linalg.solve(system.M, system.B)
    try:
        return float(np.linalg.norm(np.linalg.inv(G)))
    except np.linalg.LinAlgError:
        return float("inf")


def kernel_block(system: MechanicalSystem, w: float) -> np.ndarray:
    """(K - w M)^-1 B scaled to unit 2-norm: its columns u give the kernel vectors that
    assign w (N x N_A)."""
    G = np.linalg.solve(system.K - float(w) * system.M, system.B)
    return G / np.linalg.norm(G, 2)


@dataclass(frozen=True)
class Assignment:
    """A constructed fictitious output: S~, the assigned w with their origin, the force gain."""

    S_tilde: np.ndarray
    zeros: tuple
    force_gain: float
    w_infinite: float | None
    evaluations: int
    gain_relaxed: bool = False
    modes: np.ndarray | None = None
    modal_w: np.ndarray | None = None


def complement_map(S: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """The orthonormal map onto the complement of span(kernel) nearest to S's rows.

    With V an orthonormal basis of the complement, S~ = (V Q)^T, Q the orthogonal polar
    factor of V^T S^T: no basis of V enters (V -> V O gives the same S~), and S~ = S itself
    when S has orthonormal rows that annihilate the kernel.

    Raises
    ------
    AssignmentError
        When the kernel is rank-deficient or S sees too little of the complement.
    """
    n, m = kernel.shape
    U, sv, _ = np.linalg.svd(kernel / np.linalg.norm(kernel, axis=0))
    if sv.size and sv[-1] <= 1e-9 * sv[0]:
        raise AssignmentError(
            f"the assigned kernel has {int(np.sum(sv > 1e-9 * sv[0]))} independent directions, "
            f"{m} needed"
        )
    V = U[:, m:]
    W, s, Zh = np.linalg.svd(V.T @ S.T)
    if s[-1] <= 1e-12 * s[0]:
        raise AssignmentError("the real outputs do not see the complement of the assigned kernel")
    return (V @ W @ Zh).T


def _kernel(system, structure: ZeroStructure, moved, w_inf):
    cols = [structure.kept_basis]
    cols += [kernel_block(system, w) @ u[:, None] for w, _, _, u in moved]
    if structure.n_infinite:
        cols.append(kernel_block(system, w_inf) @ structure.infinite_directions)
    return np.hstack(cols)


def assign_zeros(
    system: MechanicalSystem,
    part: Partition,
    actual: OutputMap,
    structure: ZeroStructure,
    alpha: float,
    beta: float,
    limits: PoleLimits,
    max_gain: float,
) -> Assignment:
    """The fictitious output of the module's construction for one design.

    Parameters
    ----------
    system, part, actual : MechanicalSystem, Partition, OutputMap
        Eq. 1, its QR partition (Eqs. 2-3) and the real outputs (Eq. 5).
    structure : ZeroStructure
        The exact output's zeros, the admissible interval of w and where the moved zeros go
        (``zeros.exact_zeros``, with the same ``alpha``, ``beta`` and ``limits``).
    alpha, beta : float
        The Rayleigh damping (C = alpha M + beta K).
    limits : PoleLimits
        What every pole of Eq. 9 must meet.
    max_gain : float
        Bound on the high-frequency force gain ``motion_gain`` [kg].

    Returns
    -------
    Assignment
        S~ (Eq. 8) and the assigned w.

    Raises
    ------
    AssignmentError
        When the admissible interval is empty or the kernel cannot be built.
    """
    lo, hi = structure.interval
    if not lo <= hi:
        raise AssignmentError(
            f"no real w meets the pole limits (sigma {limits.sigma:g} 1/s, max_pole "
            f"{limits.max_pole:g} rad/s) with alpha = {alpha:g} 1/s, beta = {beta:g} s"
        )
    n_inf = structure.n_infinite
    if n_inf and structure.infinite_directions.shape[1] != n_inf:
        raise AssignmentError(
            f"the exact output's {n_inf} infinite zeros have no first-order directions "
            "(M q in range B); the assignment does not cover them"
        )
    lo, hi = structure.inner
    moved = structure.targets
    ws = [m[0] for m in moved]
    if len(ws) > 1 and np.min(np.diff(np.sort(ws))) <= 1e-9 * max(ws):
        raise AssignmentError("two moved zeros would share one w")
    if structure.outside is not None:
        w, p = structure.outside
        raise AssignmentError(
            f"the assigned w = {w:.4g} (rad/s)^2 gives poles {np.round(p, 3)} outside the "
            "limits (fast poles need min_damping)"
        )
    evaluations = [0]

    built = {}  # w_inf -> S~: the root's last iterate is the map returned

    def build(w_inf):
        if w_inf not in built:
            evaluations[0] += 1
            built[w_inf] = complement_map(actual.S, _kernel(system, structure, moved, w_inf))
        return built[w_inf]

    def gain_at(w):
        try:
            return motion_gain(system, build(w))
        except (AssignmentError, np.linalg.LinAlgError):
            return np.inf

    w_inf, relaxed = None, False
    if n_inf:
        w_inf = hi
        g_top = gain_at(hi)
        if not g_top <= max_gain:
            # the largest w whose gain meets the bound: step down, then a root in log w
            scanned = [(g_top, hi)]
            above, below, w, floor = hi, None, hi, lo * (1 + 1e-6)
            while w > floor:
                w = max(w / 4.0, floor)
                g = gain_at(w)
                scanned.append((g, w))
                if g <= max_gain:
                    below = w
                    break
                above = w
            if below is None:
                # the bound cannot be met: the least gain of the scan, said in the result
                w_inf, relaxed = min(scanned)[1], True
            else:
                from scipy.optimize import brentq  # scipy.optimize's import is heavy: here only

                w_inf = float(
                    np.exp(
                        brentq(
                            lambda lw: np.log(gain_at(np.exp(lw)) / max_gain),
                            np.log(below),
                            np.log(above),
                            xtol=1e-12,
                            rtol=1e-12,
                        )
                    )
                )
                if not gain_at(w_inf) <= max_gain * (1 + 1e-9):
                    w_inf = below
    St = build(w_inf)
    # the eigenvectors of Eq. 9's pencil and their w, one per kernel vector: its modes
    cols = [structure.kept_modes]
    ws = list(structure.kept_w)
    for w, _, _, u in moved:
        v = kernel_block(system, w) @ u
        cols.append((v / np.linalg.norm(v))[:, None])
        ws.append(complex(w))
    if n_inf:
        blk = kernel_block(system, w_inf) @ structure.infinite_directions
        cols.append(blk / np.linalg.norm(blk, axis=0))
        ws += [complex(w_inf)] * n_inf
    modes = np.hstack([c.astype(complex) for c in cols])
    zeros = [{"exact": w, "assigned": w, "kind": "kept"} for w in structure.kept_w]
    zeros += [{"exact": m[2], "assigned": complex(m[0]), "kind": "moved"} for m in moved]
    zeros += [{"exact": None, "assigned": complex(w_inf), "kind": "infinite"}] * n_inf
    return Assignment(
        S_tilde=St,
        zeros=tuple(zeros),
        force_gain=motion_gain(system, St),
        w_infinite=w_inf,
        evaluations=evaluations[0],
        gain_relaxed=relaxed,
        modes=modes,
        modal_w=np.array(ws, complex),
    )
