"""Immutable, validated description of a linear vibratory feeder (SPEC §1, §2, §5).

A :class:`FeederDesign` holds every quantity of the paper's model (Section "Dynamic
Model" and Table 1): the Euler-Bernoulli tray, its supports, the suspended actuators with
their leaf springs and throw angle, nodal lumped masses, Rayleigh damping, the outputs to
impose (Eq. 5), the coordinates of interest with their desired motion (Eq. 20), the DSM
design variables with bounds and Tikhonov weights (Eq. 21, Table 1), and the reference,
redefinition and simulation settings.

The records come from ``structure`` (mechanics) and ``settings`` (the method's settings),
their fields defined in ``schema``.  The whole is checked on construction across records; a
bad value raises :class:`DesignError` naming the field.  Modified copies are made
with :meth:`FeederDesign.with_changes` and :meth:`FeederDesign.with_modification`, never
by mutation.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

from .schema import DesignError, _finite
from .settings import (
    SETTINGS_TABLES,
    ConveyingSettings,
    DesignVariable,
    DSMSettings,
    RedefinitionSettings,
    ReferenceSettings,
    SimulationSettings,
    YardstickSettings,
)
from .structure import Actuator, Beam, Damping, Support, coordinate_labels

__all__ = ["FeederDesign", "TABLES"]

#: every table with field definitions: name -> (class, an array of tables?)
TABLES = {
    "beam": (Beam, False),
    "supports": (Support, True),
    "actuators": (Actuator, True),
    "damping": (Damping, False),
    **{k: (c, False) for k, c in SETTINGS_TABLES.items()},
    "dsm.variables": (DesignVariable, True),
}


@dataclass(frozen=True)
class FeederDesign:
    """A whole feeder: mechanics, outputs, coordinates of interest and settings.

    ``published_table2`` holds a publication's Table-2 figures for this feeder (row key ->
    (original, modified), in m, deg or N), shown beside the study's own; empty for a feeder
    nobody published."""

    name: str
    beam: Beam
    supports: tuple[Support, ...]
    actuators: tuple[Actuator, ...]
    damping: Damping
    outputs: tuple[str, ...]
    interest: tuple[str, ...]
    nodal_masses: tuple[float, ...] = ()
    reference: ReferenceSettings = field(default_factory=ReferenceSettings)
    redefinition: RedefinitionSettings = field(default_factory=RedefinitionSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    dsm: DSMSettings = field(default_factory=DSMSettings)
    yardsticks: YardstickSettings = field(default_factory=YardstickSettings)
    description: str = ""
    conveying: ConveyingSettings = field(default_factory=ConveyingSettings)
    published_table2: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    #: coordinate labels of z in the SPEC §1 order (derived at construction)
    labels: tuple[str, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(
            self, "labels", coordinate_labels(self.beam.elements, len(self.actuators))
        )
        for key, pair in self.published_table2.items():
            if isinstance(pair, (str, bytes)) or not hasattr(pair, "__len__") or len(pair) != 2:
                raise DesignError(f"published.table2.{key}", "expected [original, modified]")
            _finite(f"published.table2.{key}[1]", pair[0])
            _finite(f"published.table2.{key}[2]", pair[1])
        nodes = self.beam.nodes
        if not self.actuators:
            raise DesignError("actuators", "at least one actuator is needed")
        names = [a.name for a in self.actuators]
        if len(set(names)) != len(names):
            raise DesignError("actuators", "actuator names must be unique")
        for a in self.actuators:
            if a.node > nodes:
                raise DesignError(
                    f"actuators.{a.name}.node",
                    f"node {a.node} does not exist (the tray has {nodes} nodes)",
                )
        snames = [s.name for s in self.supports]
        if len(set(snames)) != len(snames):
            raise DesignError("supports", "support names must be unique")
        for s in self.supports:
            if s.node is not None and s.node > nodes:
                raise DesignError(
                    f"supports.{s.name}.node",
                    f"node {s.node} does not exist (the tray has {nodes} nodes)",
                )
        if self.nodal_masses:
            if len(self.nodal_masses) != nodes:
                raise DesignError(
                    "nodal_masses",
                    f"needs {nodes} values (one per node), got {len(self.nodal_masses)}",
                )
            for i, m in enumerate(self.nodal_masses):
                _finite(f"nodal_masses[{i + 1}]", m, nonnegative=True)
        else:
            object.__setattr__(self, "nodal_masses", (0.0,) * nodes)
        soft = self.reference.soft_start_periods / self.reference.frequency_hz
        period = 1.0 / self.reference.frequency_hz
        # (a run shorter than one period is refused on its own, by the budget check)
        if (
            soft > 0
            and self.simulation.duration >= period
            and soft + period > self.simulation.duration + 1e-12
        ):
            raise DesignError(
                "reference.soft_start_periods",
                f"the soft start ({soft:.4g} s) must end at least one period before the end "
                "of the simulated run "
                f"(simulation.duration = {self.simulation.duration:g} s)",
            )
        labels = self.labels
        if len(self.outputs) != len(self.actuators):
            raise DesignError(
                "outputs",
                f"needs as many outputs as actuators ({len(self.actuators)}), "
                f"got {len(self.outputs)}",
            )
        for o in self.outputs:
            if o not in labels:
                raise DesignError(
                    "outputs", f"{o!r} names no coordinate (coordinates: {', '.join(labels)})"
                )
        if len(set(self.outputs)) != len(self.outputs):
            raise DesignError("outputs", "an output is listed twice")
        for c in self.interest:
            if c not in labels:
                raise DesignError(
                    "interest", f"{c!r} names no coordinate (coordinates: {', '.join(labels)})"
                )
        for label in self.reference.desired:
            if label not in labels:
                raise DesignError(f"reference.desired.{label}", "names no coordinate")
        for o in tuple(self.outputs) + tuple(self.interest):
            self.reference.gain(o)
        if self.redefinition.matrix is not None:
            m = self.redefinition.matrix
            if len(m) != len(self.actuators) or any(len(r) != len(labels) for r in m):
                raise DesignError(
                    "redefinition.matrix", f"must be {len(self.actuators)} x {len(labels)}"
                )
        if len(self.dsm.omega) < 1:
            raise DesignError("dsm.omega", "needs at least one weight")
        tols = self.yardsticks.output_tolerances
        if tols is not None and len(tols) != len(self.outputs):
            raise DesignError(
                "yardsticks.output_tolerances",
                f"needs one value per imposed output ({len(self.outputs)}), got {len(tols)}",
            )
        for v in self.dsm.variables:
            self._check_variable(v)
        self._check_conveying()

    def _check_conveying(self) -> None:
        """The conveying settings against the tray and the run (``ConveyingSettings``)."""
        for i, n in enumerate(self.conveying.nodes):
            if n > self.beam.nodes:
                raise DesignError(
                    f"conveying.nodes[{i}]",
                    f"node {n} does not exist (the tray has {self.beam.nodes} nodes)",
                )

    def _check_variable(self, v: DesignVariable) -> None:
        p = f"dsm.variables.{v.name}.target"
        if v.kind in ("actuator_mass", "actuator_stiffness"):
            if v.target not in [a.name for a in self.actuators]:
                raise DesignError(p, f"{v.target!r} names no actuator")
            a = self.actuators[self.actuator_index(v.target)]
            base = a.mass if v.kind == "actuator_mass" else a.stiffness
            if v.kind == "actuator_mass" and base + v.lower <= 0:
                raise DesignError(
                    f"dsm.variables.{v.name}.lower", f"would make the mass of {a.name} non-positive"
                )
            if v.kind == "actuator_stiffness" and base + v.lower < 0:
                raise DesignError(
                    f"dsm.variables.{v.name}.lower",
                    f"would make the stiffness of {a.name} negative",
                )
        elif v.kind == "nodal_mass":
            if (
                isinstance(v.target, bool)
                or not isinstance(v.target, int)
                or not 1 <= v.target <= self.beam.nodes
            ):
                raise DesignError(p, f"{v.target!r} is not a tray node (1..{self.beam.nodes})")
            if self.nodal_masses[v.target - 1] + v.lower < 0:
                raise DesignError(
                    f"dsm.variables.{v.name}.lower", "would make a nodal mass negative"
                )
        elif v.kind == "support_stiffness":
            if v.target not in [s.name for s in self.supports]:
                raise DesignError(p, f"{v.target!r} names no support")
            s = next(s for s in self.supports if s.name == v.target)
            if s.stiffness + v.lower < 0:
                raise DesignError(
                    f"dsm.variables.{v.name}.lower",
                    f"would make the stiffness of {s.name} negative",
                )
        elif v.kind == "EI":
            if self.beam.EI + v.lower <= 0:
                raise DesignError(f"dsm.variables.{v.name}.lower", "would make EI non-positive")
        elif v.kind == "rhoA":
            if self.beam.rhoA + v.lower <= 0:
                raise DesignError(f"dsm.variables.{v.name}.lower", "would make rhoA non-positive")

    # ------------------------------------------------------------------ views
    @property
    def n_dofs(self) -> int:
        return len(self.labels)

    def actuator_index(self, name: str) -> int:
        return [a.name for a in self.actuators].index(name)

    # -------------------------------------------------------------- modified copies
    def with_changes(self, **changes) -> FeederDesign:
        """A validated copy with some top-level fields replaced."""
        return replace(self, **changes)

    def with_floor_ratio(self, ratio: float | None) -> FeederDesign:
        """A copy whose DSM keeps the NMP floor within ``ratio`` x the original's (None: no
        bound)."""
        return replace(
            self, dsm=replace(self.dsm, max_floor_ratio=None if ratio is None else float(ratio))
        )

    def with_modification(self, p) -> FeederDesign:
        """The design after the DSM changes ``p`` (one per ``dsm.variables``, Eq. 22)."""
        variables = self.dsm.variables
        if len(p) != len(variables):
            raise DesignError("p", f"expected {len(variables)} design variables, got {len(p)}")
        acts = list(self.actuators)
        sups = list(self.supports)
        nodal = list(self.nodal_masses)
        beam = self.beam
        for v, dv in zip(variables, p, strict=False):
            dv = float(dv)
            if v.kind == "actuator_mass":
                i = self.actuator_index(v.target)
                acts[i] = replace(acts[i], mass=acts[i].mass + dv)
            elif v.kind == "actuator_stiffness":
                i = self.actuator_index(v.target)
                acts[i] = replace(acts[i], stiffness=acts[i].stiffness + dv)
            elif v.kind == "nodal_mass":
                nodal[v.target - 1] += dv
            elif v.kind == "support_stiffness":
                i = [s.name for s in sups].index(v.target)
                sups[i] = replace(sups[i], stiffness=sups[i].stiffness + dv)
            elif v.kind == "EI":
                beam = replace(beam, EI=beam.EI + dv)
            elif v.kind == "rhoA":
                beam = replace(beam, rhoA=beam.rhoA + dv)
        # Only values change: each changed record checked its own (``replace``) and the nodal
        # masses are checked here; what ``__post_init__`` checks of the whole (names, nodes,
        # outputs, settings) holds as it did.  The DSM's floor constraint asks for a modified
        # design at every step, and the whole check took most of that.
        for i, m in enumerate(nodal):
            _finite(f"nodal_masses[{i + 1}]", m, nonnegative=True)
        new = copy.copy(self)
        for name, value in (
            ("actuators", tuple(acts)),
            ("supports", tuple(sups)),
            ("nodal_masses", tuple(nodal)),
            ("beam", beam),
        ):
            object.__setattr__(new, name, value)
        return new

    def parameter_value(self, v: DesignVariable) -> float:
        """Current value of the model parameter that variable ``v`` changes."""
        if v.kind == "actuator_mass":
            return self.actuators[self.actuator_index(v.target)].mass
        if v.kind == "actuator_stiffness":
            return self.actuators[self.actuator_index(v.target)].stiffness
        if v.kind == "nodal_mass":
            return self.nodal_masses[v.target - 1]
        if v.kind == "support_stiffness":
            return next(s for s in self.supports if s.name == v.target).stiffness
        if v.kind == "EI":
            return self.beam.EI
        return self.beam.rhoA
