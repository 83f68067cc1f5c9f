"""One design's chain up to the redefinition, built once and passed down (Eqs. 1-7, 11).

A :class:`Plant` holds the design, its assembly (Eq. 1), reference (Eq. 11), partition
(Eqs. 2-3) and output map (Eq. 5), and computes at construction what every later step reads
as plain fields: the run's grid, the imposed outputs' columns of z, the exact internal
dynamics of Eq. 7 with the transmission zeros, the feeder's fastest pole and the reference
sampled once (the desired motion on the grid, its gains, shape coefficients and phasors).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..inverse.internal import InternalDynamics, output_dynamics
from ..inverse.partition import OutputMap, Partition
from ..model.assembly import MechanicalSystem
from ..model.design import FeederDesign
from ..model.reference import Reference, Sampled
from ..yardsticks.limits import NMPFloor, design_floor, reference_times

__all__ = ["Plant"]


def _derived():
    return field(init=False, repr=False, compare=False)


@dataclass(frozen=True)
class Plant:
    """One design's chain up to the redefinition (module docstring).

    Derived at construction: ``t`` the run's grid [s] (``simulation.steps`` steps of ``ts``),
    ``out_idx`` the imposed outputs' columns of z, ``exact`` Eq. 7 for them, ``zeros`` their
    transmission zeros with their output directions ``zero_directions``, ``fastest`` the
    feeder's fastest pole [rad/s], ``samples`` the reference
    (:class:`~workbench.solver.model.reference.Sampled`) of the outputs, the coordinates of
    interest and every vertical or rotation coordinate on ``t``, with ``eta_des``
    [len(t) x N_A], ``gains`` and ``E`` (phasors [K + 1 x N_A]) of the outputs read from it,
    and ``floor``, the outputs' NMP floor over the run (``limits.design_floor``, from the
    shape the samples hold at its quadrature times, ``limits.reference_times``)."""

    design: FeederDesign
    system: MechanicalSystem
    ref: Reference
    part: Partition
    actual: OutputMap
    t: np.ndarray = _derived()
    out_idx: list = _derived()
    exact: InternalDynamics = _derived()
    zeros: np.ndarray = _derived()
    zero_directions: np.ndarray = _derived()
    fastest: float = _derived()
    samples: Sampled = _derived()
    eta_des: np.ndarray = _derived()
    gains: np.ndarray = _derived()
    E: np.ndarray = _derived()
    floor: NMPFloor = _derived()

    def __post_init__(self):
        design, system = self.design, self.system
        sim = design.simulation
        outputs = tuple(design.outputs)
        t = np.arange(sim.steps + 1) * sim.ts
        exact, zeros, directions = output_dynamics(system, self.part, self.actual)
        labels = tuple(
            dict.fromkeys(
                list(outputs)
                + list(design.interest)
                + [lab for lab in system.labels if lab[0] in "yp"]
            )
        )
        ref = self.ref
        # the floor's quadrature grid sampled with the run's: the reference is read once
        samples = ref.sample(
            labels,
            t,
            design.redefinition.harmonics,
            design.yardsticks.tolerance,
            shape_times=reference_times(ref.period, ref.soft_start),
        )
        n = len(outputs)  # the outputs come first in ``labels``, once each
        g = samples.gains[:n]
        for name, value in (
            ("t", t),
            ("out_idx", [system.positions[o] for o in outputs]),
            ("exact", exact),
            ("zeros", zeros),
            ("zero_directions", directions),
            ("fastest", float(np.abs(np.linalg.eigvals(system.first_order[0])).max())),
            ("samples", samples),
            ("eta_des", samples.z[:n].T),
            ("gains", g),
            ("E", samples.phasors[:, :n]),
            (
                "floor",
                design_floor(
                    system,
                    design,
                    ref,
                    gains=g,
                    zeros=(zeros, directions),
                    shape_samples=samples.shape_samples,
                ),
            ),
        ):
            object.__setattr__(self, name, value)
