"""The whole inverse-dynamics chain for one design (SPEC §3-4, Fig. 2 of the paper).

design -> assemble (Eq. 1) -> QR partition (Eqs. 2-3) -> output map (Eq. 5) -> internal
dynamics and poles (Eq. 7) -> output redefinition (Eqs. 8-9) -> causal inversion
(Eqs. 9, 6, 10) -> verification simulation (Eq. 1) -> metrics (Table 2) and the
frequency-domain prediction of the steady state.

``solve`` never raises for a design that is valid but cannot be inverted (singular output
map, unreachable margin, too long a step): it returns a result with ``success`` False and
the reason in ``message``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .assembly import MechanicalSystem, assemble
from .design import FeederDesign
from .frequency import harmonic_s
from .internal import internal_dynamics, transmission_zeros
from .inversion import Inversion, causal_inversion
from .metrics import Metrics, tracking_metrics
from .partition import OutputMap, Partition, SingularOutputError, output_map, partition
from .redefinition import Redefinition, output_redefinition
from .reference import Reference
from .simulation import SimulationResult, simulate

__all__ = ["SolveResult", "rk4_stable", "solve"]


@dataclass
class SolveResult:
    """Everything one inversion produced.  ``success`` False means ``message`` says why."""

    design: FeederDesign
    success: bool
    message: str
    system: MechanicalSystem | None = None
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


def rk4_stable(A: np.ndarray, h: float) -> tuple[bool, float]:
    """Whether RK4 with step h is stable on x' = A x: max |R(h lambda)| <= 1."""
    z = h * np.linalg.eigvals(A)
    R = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
    rho = float(np.max(np.abs(R)))
    return rho <= 1.0 + 1e-12, rho


def solve(design: FeederDesign, *, integrator: str | None = None, redefinition: Redefinition | None = None, warm_start=None) -> SolveResult:
    """Run the causal inverse dynamics of ``design`` and verify it by simulation.

    ``redefinition`` reuses a computed one; ``warm_start`` (a fictitious output map, e.g. the
    original design's) seeds the automatic redefinition of a nearby design.
    """
    timings = {}
    t0 = time.perf_counter()
    system = assemble(design)
    sim = design.simulation
    integrator = integrator or sim.integrator
    res = SolveResult(design=design, success=False, message="", system=system, timings=timings)
    try:
        part = partition(system)
        actual = output_map(part, system.selection(design.outputs), what="outputs")
    except SingularOutputError as exc:
        res.message = str(exc)
        return res
    res.partition, res.output_map = part, actual
    res.transmission_zeros = transmission_zeros(system, actual.S)
    ref = Reference(design.reference)
    rd = design.redefinition
    h = sim.ts
    n_steps = sim.steps
    t = np.arange(n_steps + 1) * h

    def eta_fn(tt):
        return ref.desired(design.outputs, tt)

    out_idx = [system.index(o) for o in design.outputs]
    eta_des = eta_fn(t)[0].T

    def time_domain_score(S_tilde, chain):
        """Mean square error of the imposed outputs over the simulated run from rest."""
        fmap = output_map(part, S_tilde, what="fictitious output")
        inv = causal_inversion(part, actual, internal_dynamics(part, fmap), eta_fn, t, integrator="exact")
        z = simulate(system, inv.f, h, integrator="exact", hold=sim.hold).z
        return float(np.mean((eta_des - z[:, out_idx]) ** 2))

    if redefinition is None:
        redefinition = output_redefinition(
            system,
            part,
            actual,
            ref.omega,
            ref.gains(design.outputs),
            ref.shape_coefficients(rd.harmonics),
            mode=rd.mode,
            sigma=rd.sigma,
            max_pole=rd.max_pole,
            allowed=rd.allowed,
            matrix=rd.matrix,
            harmonics=rd.harmonics,
            force_weight=rd.force_weight,
            min_damping=rd.min_damping,
            fast_pole=rd.fast_pole,
            max_force_gain=rd.max_force_gain,
            duration=sim.duration if rd.transient else None,
            select=time_domain_score,
            initial=warm_start,
        )
    res.redefinition = redefinition
    timings["redefinition_s"] = redefinition.seconds
    if not redefinition.success:
        res.message = f"output redefinition: {redefinition.message}"
        return res

    A_int, _ = redefinition.internal.state_matrices()
    A_sys, _ = system.state_space()
    if integrator == "rk4":
        for what, A in (("the stabilized internal dynamics (Eq. 9)", A_int), ("the feeder model (Eq. 1)", A_sys)):
            ok, rho = rk4_stable(A, h)
            if not ok:
                fastest = float(np.abs(np.linalg.eigvals(A)).max())
                res.message = (f"simulation.ts: {h:g} s is too long for {what}: its fastest pole is {fastest:.4g} rad/s "
                               f"and RK4 is unstable there (growth {rho:.4g} per step); use ts <= {2.5 / fastest:.3g} s")
                return res

    t1 = time.perf_counter()
    inv = causal_inversion(part, actual, redefinition.internal, eta_fn, t, integrator=integrator)
    t2 = time.perf_counter()
    timings["inversion_s"] = t2 - t1
    if not np.all(np.isfinite(inv.f)):
        res.message = "the inversion produced non-finite forces"
        return res
    res.inversion = inv
    simres = simulate(system, inv.f, h, integrator=integrator, hold=sim.hold)
    t3 = time.perf_counter()
    timings["simulation_s"] = t3 - t2
    res.simulation = simres
    if not np.all(np.isfinite(simres.z)):
        res.message = "the verification simulation diverged"
        return res

    labels = tuple(dict.fromkeys(list(design.outputs) + list(design.interest) + [lab for lab in system.labels if lab[0] in "yp"]))
    dz, _, _ = ref.desired(labels, t)
    desired = {lab: dz[i] for i, lab in enumerate(labels)}
    res.desired = desired
    res.metrics = tracking_metrics(t, simres.z, system.labels, desired, design.outputs, design.interest, inv.f, system.forces)
    res.last_period = last_period_check(res, ref)
    timings["metrics_s"] = time.perf_counter() - t3
    timings["total_s"] = time.perf_counter() - t0
    res.success = True
    res.message = redefinition.message
    return res


def last_period_check(res: SolveResult, ref: Reference) -> dict:
    """Error RMS of each imposed output over the last simulated period, simulated and predicted.

    The prediction is the frequency-domain steady state of the whole chain
    (``redefinition.predicted_error``), evaluated on the same time samples.
    """
    t = res.simulation.t
    T = ref.period
    sel = t >= t[-1] - T + 1e-12
    if t[-1] < T:
        return {}
    rd = res.redefinition
    s = harmonic_s(ref.omega, rd.orders)
    tt = t[sel]
    # e(t) = Re(sum_k e_k exp(s_k t)) with the k = 0 phasor counted once
    pred = np.real(np.exp(np.multiply.outer(tt, s)) @ rd.predicted_error)
    out = {}
    for j, lab in enumerate(res.design.outputs):
        sim_e = res.desired[lab][sel] - res.simulation.z[sel, res.system.index(lab)]
        out[lab] = {"simulated_rms": float(np.sqrt(np.mean(sim_e**2))), "predicted_rms": float(np.sqrt(np.mean(pred[:, j] ** 2))),
                    "max_difference": float(np.max(np.abs(sim_e - pred[:, j])))}
    return out
