"""Yardsticks for the causal method: exact periodic inverse and best-uniformity forces.

Both are built harmonic by harmonic from the frequency response P(s)^-1 B of Eq. 1
(s = j k w_F), for a periodic reference eta_des = Re(sum_k E_k e^{j k w_F t}):

* exact periodic inverse: f_k = (S P(s_k)^-1 B)^-1 E_k makes the imposed outputs track exactly
  in steady state, non-minimum phase or not (it exists wherever s_k is not a transmission
  zero).  Enough harmonics are kept for the reference's tail to fall below a tolerance.
* best uniformity: with N_A forces, per harmonic the weighted least squares
  min_f sum_d w_d |(P(s_k)^-1 B f)_d - z_d,k^des|^2 + mu |f|^2 over all N_d coordinates of
  interest (rotations weighted as displacements over ``rotation_length``); mu >= 0 trades
  uniformity against force, and sweeping it gives the trade-off curve.

A causal start from rest multiplies the periodic forces by a smooth ramp (the quintic
10u^3 - 15u^4 + 6u^5 over a set number of periods); the forward simulation of Eq. 1 verifies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..inverse.frequency import exact_inverse, harmonic_s, receptance_B
from ..model.assembly import MechanicalSystem
from ..model.design import FeederDesign
from ..model.reference import Reference

__all__ = [
    "HarmonicForces",
    "harmonics_for_tolerance",
    "periodic_inverse_forces",
    "uniformity_weights",
    "best_uniformity_forces",
    "uniformity_cost",
    "tradeoff_curve",
    "ramp",
    "synthesize",
]


@dataclass(frozen=True)
class HarmonicForces:
    """Force phasors per harmonic (rows; k = 0 counted once) and the steady motion they give."""

    orders: np.ndarray
    s: np.ndarray
    f: np.ndarray  # [K+1 x N_A]
    z: np.ndarray  # [K+1 x N]
    method: str
    mu: float = 0.0

    def force_rms(self) -> np.ndarray:
        w = np.where(self.orders == 0, 1.0, 0.5)[:, None]
        return np.sqrt(np.sum(w * np.abs(self.f) ** 2, axis=0))


def harmonics_for_tolerance(ref: Reference, tol: float, k_max: int = 4000) -> int:
    """Fewest harmonics K whose omitted tail sum_{k>K} 2|c_k| is below ``tol``, at most
    ``k_max`` (``Reference.tolerance_harmonics``; Eq. 11's harmonics of eta_des)."""
    return ref.tolerance_harmonics(tol, k_max)


def _phasors(ref: Reference, labels, K: int):
    orders = np.arange(K + 1)
    return orders, harmonic_s(ref.omega, orders), ref.phasors(labels, orders)


def _reference(design: FeederDesign, ref: Reference | None) -> Reference:
    """``ref``, or ``design``'s reference built here when the caller has none."""
    return Reference(design.reference) if ref is None else ref


def periodic_inverse_forces(
    system: MechanicalSystem, design: FeederDesign, K: int, *, ref: Reference | None = None
) -> HarmonicForces:
    """Exact periodic inverse of the imposed outputs over harmonics 0..K.

    f_k = (S P(s_k)^-1 B)^-1 E_k at s_k = j k w_F, P(s) = M s^2 + C s + K (Eq. 1).

    Parameters
    ----------
    system : MechanicalSystem
        The assembly (Eq. 1).
    design : FeederDesign
        The design: its imposed outputs (Eq. 5) and reference.
    K : int
        The highest harmonic (``harmonics_for_tolerance``).
    ref : Reference, optional
        ``design``'s reference, when already built.

    Returns
    -------
    HarmonicForces
        The force phasors and the steady motion they give, harmonics 0..K.
    """
    ref = _reference(design, ref)
    orders, s, E = _phasors(ref, design.outputs, K)
    PB = receptance_B(system, s)
    f, z = exact_inverse(system, system.selection(design.outputs), s, E, PB)
    return HarmonicForces(orders=orders, s=s, f=f, z=z, method="periodic")


def uniformity_weights(
    design: FeederDesign, rotation_length: float | None = None
) -> tuple[list, np.ndarray]:
    """Coordinates of interest and their weights in the uniformity measure.

    Parameters
    ----------
    design : FeederDesign
        The design (coordinates of interest, beam).
    rotation_length : float, optional
        The length [m] that weighs rotations as displacements; by default the beam element's
        length.

    Returns
    -------
    labels : list of str
        The coordinates of interest, each once.
    weights : ndarray
        1 per displacement, ``rotation_length``^2 per rotation.
    """
    L = (
        rotation_length
        if rotation_length is not None
        else design.beam.length / design.beam.elements
    )
    labels = list(dict.fromkeys(design.interest))
    w = np.array([L * L if lab.startswith("phi") else 1.0 for lab in labels])
    return labels, w


def best_uniformity_forces(
    system: MechanicalSystem,
    design: FeederDesign,
    K: int,
    mu: float = 0.0,
    rotation_length=None,
    *,
    ref: Reference | None = None,
) -> HarmonicForces:
    """Per harmonic, the forces that make the coordinates of interest as uniform as possible.

    min_f sum_d w_d |(P(s_k)^-1 B f)_d - z_d,k^des|^2 + mu |f|^2 at s_k = j k w_F (Eq. 1 in
    the frequency domain), solved by its normal equations.

    Parameters
    ----------
    system : MechanicalSystem
        The assembly (Eq. 1).
    design : FeederDesign
        The design: its coordinates of interest and reference.
    K : int
        The highest harmonic.
    mu : float
        The force penalty [m^2/N^2], >= 0.
    rotation_length : float, optional
        The length [m] that weighs rotations as displacements (``uniformity_weights``).
    ref : Reference, optional
        ``design``'s reference, when already built.

    Returns
    -------
    HarmonicForces
        The force phasors and the steady motion they give, harmonics 0..K.
    """
    ref = _reference(design, ref)
    labels, w = uniformity_weights(design, rotation_length)
    orders, s, Zd = _phasors(ref, labels, K)
    PB = receptance_B(system, s)
    idx = [system.index(lab) for lab in labels]
    H = PB[:, idx, :]  # [K+1 x N_d x N_A]
    sw = np.sqrt(w)[None, :, None]
    A = H * sw
    b = Zd * np.sqrt(w)[None, :]
    na = system.n_inputs
    if mu > 0:
        A = np.concatenate([A, np.broadcast_to(np.sqrt(mu) * np.eye(na), (len(s), na, na))], axis=1)
        b = np.concatenate([b, np.zeros((len(s), na))], axis=1)
    AH = np.conj(np.transpose(A, (0, 2, 1)))
    f = np.linalg.solve(AH @ A, (AH @ b[..., None]))[..., 0]
    z = np.einsum("hij,hj->hi", PB, f)
    return HarmonicForces(orders=orders, s=s, f=f, z=z, method="uniform", mu=float(mu))


def uniformity_cost(
    system: MechanicalSystem,
    design: FeederDesign,
    hf: HarmonicForces,
    rotation_length=None,
    *,
    ref: Reference | None = None,
) -> float:
    """Steady-state weighted mean square non-uniformity sum_d w_d MS(z_d - z_d^des) [m^2].

    Parameters
    ----------
    system : MechanicalSystem
        The assembly (coordinate indices).
    design : FeederDesign
        The design (coordinates of interest).
    hf : HarmonicForces
        The forces and the steady motion they give (Eq. 1 at s = j k w_F).
    rotation_length : float, optional
        See ``uniformity_weights``.
    ref : Reference, optional
        ``design``'s reference, when already built.

    Returns
    -------
    float
        The weighted mean square over one period [m^2].
    """
    ref = _reference(design, ref)
    labels, w = uniformity_weights(design, rotation_length)
    _, _, Zd = _phasors(ref, labels, len(hf.orders) - 1)
    idx = [system.index(lab) for lab in labels]
    e = hf.z[:, idx] - Zd
    kw = np.where(hf.orders == 0, 1.0, 0.5)[:, None]
    return float(np.sum(kw * w[None, :] * np.abs(e) ** 2))


def tradeoff_curve(system, design, K: int, mus, rotation_length=None, *, ref=None) -> list:
    """Non-uniformity against force along the penalty sweep of ``best_uniformity_forces``.

    Parameters
    ----------
    system : MechanicalSystem
        The assembly (Eq. 1).
    design : FeederDesign
        The design.
    K : int
        The highest harmonic.
    mus : sequence of float
        The penalties mu [m^2/N^2].
    rotation_length : float, optional
        See ``uniformity_weights``.
    ref : Reference, optional
        ``design``'s reference, when already built.

    Returns
    -------
    list of dict
        Per mu: ``mu``, ``nonuniformity_rms`` [m] and ``force_rms`` per actuator [N].
    """
    ref = _reference(design, ref)
    out = []
    for mu in mus:
        hf = best_uniformity_forces(system, design, K, mu, rotation_length, ref=ref)
        out.append(
            {
                "mu": float(mu),
                "nonuniformity_rms": float(
                    np.sqrt(uniformity_cost(system, design, hf, rotation_length, ref=ref))
                ),
                "force_rms": [float(v) for v in hf.force_rms()],
            }
        )
    return out


def ramp(t, duration: float):
    """Smooth ramp 0 -> 1 over [0, duration]: the quintic 10u^3 - 15u^4 + 6u^5.

    Zero slope and curvature at both ends: periodic forces multiplied by it start from rest.

    Parameters
    ----------
    t : array_like
        Times [s].
    duration : float
        The ramp's length [s]; 0 or less: no ramp (1 throughout).

    Returns
    -------
    ndarray
        The ramp at ``t``.
    """
    u = (
        np.clip(np.asarray(t, float) / duration, 0.0, 1.0)
        if duration > 0
        else np.ones_like(np.asarray(t, float))
    )
    return u * u * u * (10 - 15 * u + 6 * u * u)


def synthesize(hf: HarmonicForces, omega: float, t: np.ndarray) -> np.ndarray:
    """Re(sum_k f_k e^{j k w t}) on ``t`` by recurrence over k (no big matrix).

    Parameters
    ----------
    hf : HarmonicForces
        The phasors (``hf.f``; k = 0 counted once).
    omega : float
        w_F [rad/s].
    t : ndarray
        Times [s].

    Returns
    -------
    ndarray
        [len(t) x N_A] the periodic signal.
    """
    t = np.asarray(t, float)
    z1 = np.exp(1j * omega * t)
    zk = np.ones_like(z1)
    out = np.zeros((len(t), hf.f.shape[1]))
    for k, fk in zip(hf.orders, hf.f, strict=True):
        if k > 0:
            zk = zk * z1
            if k % 64 == 0:  # re-anchor the recurrence against rounding drift
                zk = np.exp(1j * omega * k * t)
        out += np.real(np.multiply.outer(zk, fk))
    return out
