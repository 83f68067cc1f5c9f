"""Pure numerics of the feeder workbench (numpy and scipy only; no I/O, no UI).

Data flows one way (shared/DESIGN.md):
FeederDesign -> assemble() -> MechanicalSystem -> Partition -> InternalDynamics
-> Redefinition -> Inversion -> Simulation -> Metrics.
"""

from .assembly import MechanicalSystem, assemble, element_matrices, natural_frequencies
from .design import (
    Actuator,
    Beam,
    Damping,
    DesignError,
    DesignVariable,
    DSMSettings,
    FeederDesign,
    RedefinitionSettings,
    ReferenceSettings,
    SimulationSettings,
    Support,
    coordinate_labels,
)
from .reference import Harmonics, Reference

__all__ = [
    "Actuator",
    "Beam",
    "DSMSettings",
    "Damping",
    "DesignError",
    "DesignVariable",
    "FeederDesign",
    "Harmonics",
    "MechanicalSystem",
    "RedefinitionSettings",
    "Reference",
    "ReferenceSettings",
    "SimulationSettings",
    "Support",
    "assemble",
    "coordinate_labels",
    "element_matrices",
    "natural_frequencies",
]
