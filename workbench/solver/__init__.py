"""Pure numerics of the feeder workbench (numpy and scipy only; no I/O, no UI).

Data flows one way (shared/DESIGN.md):
FeederDesign -> assemble() -> MechanicalSystem -> Partition -> InternalDynamics
-> Redefinition -> Inversion -> Simulation -> Metrics.
"""

from .model.assembly import MechanicalSystem, assemble, element_matrices, natural_frequencies
from .model.design import FeederDesign
from .model.reference import Harmonics, Reference
from .model.schema import DesignError
from .model.settings import (
    DesignVariable,
    DSMSettings,
    RedefinitionSettings,
    ReferenceSettings,
    SimulationSettings,
)
from .model.structure import Actuator, Beam, Damping, Support, coordinate_labels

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
