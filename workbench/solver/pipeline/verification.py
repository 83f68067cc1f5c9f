"""What every solve method shares: the result, the verification's figures (SPEC §4, Table 2).

Whatever made the forces (the causal chain, Eqs. 9, 6, 10, or a yardstick), the forward
simulation of Eq. 1 from rest is the verification; its run gives the tracking metrics of the
paper's Table 2 (``metrics``), the non-minimum-phase floor they are measured against
(``limits``), the last simulated period against the frequency-domain prediction of the steady
state, and the steady-state figures (error RMS, static offset and vibration of each coordinate
of interest, the weighted non-uniformity).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..inverse.frequency import harmonic_s
from ..inverse.inversion import Inversion
from ..inverse.partition import OutputMap, Partition
from ..inverse.redefinition import Redefinition
from ..inverse.simulation import SimulationResult
from ..model.assembly import MechanicalSystem
from ..model.design import FeederDesign
from ..model.reference import Reference
from ..yardsticks.limits import NMPFloor, design_floor
from ..yardsticks.periodic import uniformity_weights
from .metrics import Metrics, tracking_metrics

__all__ = [
    "SolveResult",
    "chain_figures",
    "last_period_check",
    "rk4_stable",
    "steady_from_errors",
    "steady_state_figures",
    "verified_figures",
]


@dataclass(frozen=True)
class SolveResult:
    """Everything one solve produced, built once.  ``success`` False means ``message`` says why.

    ``reference`` the sampled reference the solve used; ``conveying`` the parts' conveying
    figures (``conveying.ConveyingResult``), added once per run by ``runs.attach_conveying``
    through ``dataclasses.replace``.
    """

    design: FeederDesign
    success: bool
    message: str
    system: MechanicalSystem | None = None
    reference: Reference | None = None
    partition: Partition | None = None
    output_map: OutputMap | None = None
    redefinition: Redefinition | None = None
    inversion: Inversion | None = None
    simulation: SimulationResult | None = None
    metrics: Metrics | None = None
    transmission_zeros: np.ndarray | None = None
    desired: dict = field(default_factory=dict)
    last_period: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    method: str = "causal"
    steady: dict = field(default_factory=dict)
    harmonic_forces: object = None
    floor: NMPFloor | None = None
    conveying: object = None


def rk4_stable(A: np.ndarray, h: float) -> tuple[bool, float]:
    """Whether RK4 with step ``h`` is stable on x' = A x (Eq. 1 or Eq. 9 in state space).

    Parameters
    ----------
    A : ndarray
        The state matrix.
    h : float
        The step [s].

    Returns
    -------
    stable : bool
        max |R(h lambda)| <= 1 over the eigenvalues lambda of A, R the RK4 stability function.
    growth : float
        That maximum.
    """
    z = h * np.linalg.eigvals(A)
    R = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
    rho = float(np.max(np.abs(R)))
    return rho <= 1.0 + 1e-12, rho


def verified_figures(
    design: FeederDesign,
    system: MechanicalSystem,
    ref: Reference,
    simulation: SimulationResult,
    f: np.ndarray,
    *,
    samples=None,
    floor: NMPFloor | None = None,
    series: bool = True,
) -> dict:
    """The desired motion, the Table-2 metrics and the NMP floor of a verification run.

    Parameters
    ----------
    design : FeederDesign
        The design (outputs, coordinates of interest, run duration).
    system : MechanicalSystem
        Its assembly (Eq. 1).
    ref : Reference
        Its reference (eta_des, SPEC §2).
    simulation : SimulationResult
        The forward simulation of Eq. 1 from rest under the forces ``f``.
    f : ndarray
        The forces [len(t) x N_A].
    samples : Sampled, optional
        The reference sampled on the run's grid for these labels (``Reference.sample``).
    floor : NMPFloor, optional
        The design's floor, when already computed.
    series : bool
        The metrics with their error series and histories (False: the figures alone).

    Returns
    -------
    dict
        ``desired`` (label -> desired motion on the run's grid, for the outputs, the
        coordinates of interest and every vertical or tray coordinate), ``metrics``
        (``metrics.tracking_metrics``, Table 2) and ``floor`` (``limits.design_floor``), as
        :class:`SolveResult` fields.
    """
    t = simulation.t
    labels = tuple(
        dict.fromkeys(
            list(design.outputs)
            + list(design.interest)
            + [lab for lab in system.labels if lab[0] in "yp"]
        )
    )  # the plant samples the same (``pipeline.plant``)
    if samples is not None and samples.labels == labels and np.array_equal(samples.t, t):
        desired = {lab: samples.z[i] for i, lab in enumerate(labels)}  # the same products
    else:
        # the positions alone (``Reference.desired``'s first row, to the bit): gain times h_cmd
        g, h = ref.gains(labels), ref.shape(t)[0]
        desired = {lab: g[i] * h for i, lab in enumerate(labels)}
    metrics = tracking_metrics(
        t,
        simulation.z,
        system.labels,
        desired,
        design.outputs,
        design.interest,
        f,
        system.forces,
        ref.period,
        series=series,
    )
    if floor is None:
        floor = design_floor(system, design, ref)
    return {"desired": desired, "metrics": metrics, "floor": floor}


def last_period_check(
    system: MechanicalSystem,
    outputs,
    ref: Reference,
    simulation: SimulationResult,
    desired: dict,
    orders,
    predicted_error: np.ndarray,
    s=None,
) -> dict:
    """Error RMS of each imposed output over the last simulated period, simulated and predicted.

    Parameters
    ----------
    system : MechanicalSystem
        The assembly (coordinate indices).
    outputs : sequence of str
        The imposed outputs.
    ref : Reference
        The reference (period T, w_F).
    simulation : SimulationResult
        The verification run.
    desired : dict
        label -> desired motion on the run's grid.
    orders : array_like of int
        The harmonics k of the prediction.
    predicted_error : ndarray
        [len(orders) x len(outputs)] the frequency-domain steady error phasors (the causal
        chain's ``Redefinition.predicted_error``, Eqs. 9, 6, 10 at s = j k w_F), k = 0 once.
    s : ndarray, optional
        Those s = j k w_F, when already computed.

    Returns
    -------
    dict
        output -> ``simulated_rms``, ``predicted_rms`` and ``max_difference`` [m or rad] over
        the last period; empty when the run is shorter than a period.
    """
    t = simulation.t
    T = ref.period
    sel = t >= t[-1] - T + 1e-12
    if t[-1] < T:
        return {}
    s = harmonic_s(ref.omega, orders) if s is None else s
    tt = t[sel]
    # e(t) = Re(sum_k e_k exp(s_k t)) with the k = 0 phasor counted once
    pred = np.real(np.exp(np.multiply.outer(tt, s)) @ predicted_error)
    out = {}
    for j, lab in enumerate(outputs):
        sim_e = desired[lab][sel] - simulation.z[sel, system.positions[lab]]
        out[lab] = {
            "simulated_rms": float(np.sqrt(np.mean(sim_e**2))),
            "predicted_rms": float(np.sqrt(np.mean(pred[:, j] ** 2))),
            "max_difference": float(np.max(np.abs(sim_e - pred[:, j]))),
        }
    return out


def steady_state_figures(
    system: MechanicalSystem, design: FeederDesign, ref: Reference, orders, z, samples=None
) -> dict:
    """Steady-state figures of the outputs and coordinates of interest from motion phasors.

    Parameters
    ----------
    system : MechanicalSystem
        The assembly (coordinate indices).
    design : FeederDesign
        The design (outputs, coordinates of interest, ``yardsticks.rotation_length``).
    ref : Reference
        Its reference.
    orders : array_like of int
        The harmonics k of ``z``.
    z : ndarray
        [len(orders) x N] the steady motion phasors at s = j k w_F (Eq. 1 in the frequency
        domain), k = 0 counted once.
    samples : Sampled, optional
        The reference sampled for these labels (``Reference.sample``): its phasors.

    Returns
    -------
    dict
        ``steady_from_errors`` of the error phasors desired - ``z``.
    """
    labels = list(dict.fromkeys(list(design.outputs) + list(design.interest)))
    orders = np.asarray(orders)
    if samples is not None and orders.max() < len(samples.phasors):
        Zd = samples.phasors[orders][:, [samples.rows[lab] for lab in labels]]
    else:
        Zd = ref.phasors(labels, orders)
    return steady_from_errors(
        design, labels, orders, Zd - z[:, [system.positions[lab] for lab in labels]]
    )


def chain_figures(
    plant, simulation: SimulationResult, f: np.ndarray, red, series: bool = True
) -> dict:
    """The figures of a causal run, from its plant (``pipeline.plant.Plant``): the
    ``verified_figures`` (desired motion, Table 2, floor), the ``last_period_check`` of the
    redefinition ``red``'s prediction and the ``steady_state_figures`` of the chain's steady
    motion (``red.steady_z`` at ``red.orders``), as :class:`SolveResult` fields
    (``desired``, ``metrics``, ``floor``, ``last_period``, ``steady``); ``series``: the
    metrics' error series and histories kept (False: the figures alone)."""
    design, system, ref = plant.design, plant.system, plant.ref
    out = verified_figures(
        design, system, ref, simulation, f, samples=plant.samples, floor=plant.floor, series=series
    )
    out["last_period"] = last_period_check(
        system,
        design.outputs,
        ref,
        simulation,
        out["desired"],
        red.orders,
        red.predicted_error,
        s=red.steady_s,
    )
    out["steady"] = steady_state_figures(
        system, design, ref, red.orders, red.steady_z, samples=plant.samples
    )
    return out


def steady_from_errors(design: FeederDesign, labels, orders, e) -> dict:
    """Steady-state figures from the error phasors ``e`` = desired - achieved (SPEC §2, §7).

    Parameters
    ----------
    design : FeederDesign
        The design (coordinates of interest and ``yardsticks.rotation_length`` for the
        uniformity weights).
    labels : sequence of str
        The coordinates of the columns of ``e``; they include the coordinates of interest.
    orders : array_like of int
        The harmonics k of the rows of ``e``.
    e : ndarray
        [len(orders) x len(labels)] error phasors, k = 0 counted once.

    Returns
    -------
    dict
        ``errors_rms`` (each coordinate's steady error RMS), ``static_offset`` (its mean, the
        order-0 phasor), ``vibration_rms`` (the RMS with the mean removed, orders >= 1), in m
        or deg for rotations, and ``nonuniformity_rms`` [m], the weighted RMS over the
        coordinates of interest.
    """
    orders = np.asarray(orders)
    kw = np.where(orders == 0, 1.0, 0.5)[:, None]
    ms = np.sum(kw * np.abs(e) ** 2, axis=0)
    ms_vib = np.sum(np.where(orders == 0, 0.0, 0.5)[:, None] * np.abs(e) ** 2, axis=0)
    mean = np.real(e[orders == 0].sum(axis=0)) if np.any(orders == 0) else np.zeros(len(labels))
    deg = np.array([np.degrees(1.0) if lab.startswith("phi") else 1.0 for lab in labels])
    labs, w = uniformity_weights(design, design.yardsticks.rotation_length)
    nonu = float(np.sqrt(sum(wi * ms[labels.index(lab)] for lab, wi in zip(labs, w, strict=True))))
    return {
        "errors_rms": {
            lab: float(np.sqrt(m) * d) for lab, m, d in zip(labels, ms, deg, strict=True)
        },
        "static_offset": {lab: float(v * d) for lab, v, d in zip(labels, mean, deg, strict=True)},
        "vibration_rms": {
            lab: float(np.sqrt(m) * d) for lab, m, d in zip(labels, ms_vib, deg, strict=True)
        },
        "nonuniformity_rms": nonu,
    }
