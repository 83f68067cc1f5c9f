"""A seeded family of realistic feeders, for tests and studies beyond the paper's (SPEC §1, §5).

``random_feeder(seed)`` draws one feeder of the model format's generality: 4-12 Hermite
elements over 2-6 m, EI and rho*A of steel trays, vertical supports at the two end nodes
(sometimes one more in between), a horizontal support, 2-5 actuators at distinct nodes
hanging on leaf springs at a common throw angle, a few nodal masses, Rayleigh damping, and
the rise-drop reference (zero-mean, soft-started: SPEC §2).  The imposed outputs are x_t and
the vertical motion of N_A - 1 actuator nodes (the paper's pattern: eta = {y_2, y_4, x_t}
with actuators at 2, 3, 4); every tray node is of interest.  The DSM variables follow
Table 1's kinds with bounds relative to the drawn values.

The verification uses the exact discretization: 13 of seeds 0-19 have a mode beyond RK4's
stability limit at the family's step (2.8e5 rad/s at 1e-5 s), which the solver refuses.
The same seed always gives the same feeder (``numpy.random.default_rng``).
"""

from __future__ import annotations

import numpy as np

from .design import FeederDesign
from .settings import DesignVariable, DSMSettings, ReferenceSettings, SimulationSettings
from .structure import Actuator, Beam, Damping, Support

__all__ = ["random_feeder"]


def random_feeder(
    seed: int, *, elements: tuple[int, int] = (4, 12), actuators: tuple[int, int] = (2, 5)
) -> FeederDesign:
    """One feeder of the model of Eq. 1 drawn with ``seed`` (module docstring).

    Parameters
    ----------
    seed : int
        Seed of ``numpy.random.default_rng``: the same seed always gives the same feeder.
    elements : (int, int), optional
        Inclusive range of the number of beam elements N_b.
    actuators : (int, int), optional
        Inclusive range of the number of actuators N_A (at most N_b - 1: at distinct inner
        nodes).

    Returns
    -------
    FeederDesign
        Named ``family-<seed>``: imposed outputs x_t and N_A - 1 actuator nodes' y (the
        paper's pattern for Gamma_A of Eq. 5), every tray coordinate of interest (Eqs. 12-19), the
        rise-drop reference with its static part free and a soft start, the exact
        discretization, and Table 1's kinds of DSM variables with bounds relative to the
        drawn values.

    Raises
    ------
    ValueError
        Naming ``elements`` or ``actuators`` when a range is empty or asks for more
        actuators than some drawn tray has inner nodes.
    """
    if not 2 <= elements[0] <= elements[1]:
        raise ValueError(f"elements: {elements} is not a range of at least 2 elements")
    if not 1 <= actuators[0] <= actuators[1]:
        raise ValueError(f"actuators: {actuators} is not a range of at least 1 actuator")
    if actuators[0] > elements[0] - 1:
        raise ValueError(
            f"actuators: {actuators[0]} actuators at distinct inner nodes need at least "
            f"{actuators[0] + 1} elements, and elements starts at {elements[0]}"
        )
    rng = np.random.default_rng(seed)
    nb = int(rng.integers(elements[0], elements[1] + 1))
    nodes = nb + 1
    na = int(rng.integers(actuators[0], min(actuators[1], nb - 1) + 1))
    length = float(np.round(rng.uniform(0.45, 0.6) * nb, 2))
    beam = Beam(
        elements=nb,
        length=length,
        EI=float(np.round(rng.uniform(1.2e5, 4.0e5), -3)),
        rhoA=float(np.round(rng.uniform(18.0, 32.0), 2)),
    )
    k_support = float(np.round(rng.uniform(1.2e5, 3.0e5), -3))
    supports = [Support("kl", "y", k_support, 1), Support("kr", "y", k_support, nodes)]
    if nb >= 8 and rng.random() < 0.4:
        supports.append(Support("km", "y", float(np.round(0.5 * k_support, -3)), nodes // 2 + 1))
    supports.append(Support("kx", "x", float(np.round(rng.uniform(1.2e5, 3.0e5), -3))))
    # actuators spread along the inner nodes, as evenly as the count allows
    inner = np.arange(2, nodes)
    at = sorted({int(inner[int(round(i))]) for i in np.linspace(0, len(inner) - 1, na)})
    throw = float(np.round(rng.uniform(15.0, 30.0), 1))
    mass = float(np.round(rng.uniform(15.0, 30.0), 1))
    leaf = float(np.round(rng.uniform(3.5e5, 7.0e5), -3))
    acts = tuple(Actuator(f"a{i + 1}", n, mass, leaf, throw) for i, n in enumerate(at))
    na = len(acts)
    imposed = [at[i] for i in np.linspace(0, na - 1, max(na - 1, 1)).round().astype(int)][: na - 1]
    outputs = tuple(f"y{n}" for n in imposed) + ("xt",)
    interest = (
        tuple(f"y{i}" for i in range(1, nodes + 1))
        + tuple(f"phi{i}" for i in range(1, nodes + 1))
        + ("xt",)
    )
    nodal = tuple(
        float(np.round(rng.uniform(0.0, 2.0), 2)) if rng.random() < 0.3 else 0.0
        for _ in range(nodes)
    )
    freq = float(np.round(rng.uniform(25.0, 50.0), 1))
    reference = ReferenceSettings(
        frequency_hz=freq,
        rise_fraction=float(np.round(rng.uniform(0.35, 0.5), 2)),
        amplitude=float(np.round(rng.uniform(3e-3, 6e-3), 4)),
        throw_angle_deg=throw,
        static="free",
        soft_start_periods=3.0,
    )
    variables = [
        DesignVariable(f"ma{i + 1}", "actuator_mass", -0.2 * mass, 0.2 * mass, 5e-3, a.name)
        for i, a in enumerate(acts)
    ]
    variables += [
        DesignVariable(f"m{n}", "nodal_mass", 0.0, 3.0, 1.0, n) for n in range(1, nodes + 1)
    ]
    variables += [
        DesignVariable(f"k{a.name}", "actuator_stiffness", -0.5 * leaf, leaf, 1e3, a.name)
        for a in acts
    ]
    variables += [
        DesignVariable(
            s.name,
            "support_stiffness",
            -0.5 * s.stiffness,
            3.0 * s.stiffness if s.direction == "x" else s.stiffness,
            5e-3 if s.direction == "x" else 1e-3,
            s.name,
        )
        for s in supports
    ]
    return FeederDesign(
        name=f"family-{seed}",
        description=(
            f"generated feeder (seed {seed}): {nb} elements over {length:g} m, "
            f"{na} actuators at nodes {at}"
        ),
        beam=beam,
        supports=tuple(supports),
        actuators=acts,
        damping=Damping(
            alpha=float(np.round(rng.uniform(50.0, 150.0), 1)),
            beta=float(np.round(rng.uniform(2e-4, 1e-3), 5)),
        ),
        outputs=outputs,
        interest=interest,
        nodal_masses=nodal,
        reference=reference,
        # the exact discretization: stiff trays of this family have modes beyond RK4's reach
        # at 1e-5 s
        simulation=SimulationSettings(duration=max(0.3, 10.0 / freq), ts=1e-5, integrator="exact"),
        dsm=DSMSettings(variables=tuple(variables)),
    )
