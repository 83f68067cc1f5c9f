"""The plant's physical parameters (Eq. 1) and their sampled relative deviations."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from ..model.design import FeederDesign
from ..model.schema import DesignError

__all__ = [
    "DISTRIBUTIONS",
    "GROUPS",
    "expand_tolerances",
    "physical_parameters",
    "sample_deviations",
    "with_parameters",
]


GROUPS = ("stiffness", "mass", "damping")


DISTRIBUTIONS = ("normal", "uniform")


# ----------------------------------------------------------------- parameters
def physical_parameters(design: FeederDesign) -> dict[str, tuple[float, str]]:
    """The physical parameters of Eq. 1 by name: ``{name: (value, group)}``.

    ``EI`` [N m^2], ``rhoA`` [kg/m], each support by its name (``kl``, ``kr``, ``kx``) [N/m],
    ``k<actuator>`` and ``m<actuator>`` (``ka1``, ``ma1``) [N/m, kg], nodal masses ``m1``..
    [kg], ``alpha`` [1/s] and ``beta`` [s]; groups ``stiffness``, ``mass``, ``damping``.

    Parameters
    ----------
    design : FeederDesign
        The design.

    Returns
    -------
    dict
        name -> (value, group), in the model's order.
    """
    out: dict[str, tuple[float, str]] = {}

    def put(name, value, group):
        if name in out or name in GROUPS:
            raise DesignError(
                name,
                "this name is given to two physical parameters (or to a group): "
                "rename a support or an actuator",
            )
        out[name] = (float(value), group)

    put("EI", design.beam.EI, "stiffness")
    put("rhoA", design.beam.rhoA, "mass")
    for s in design.supports:
        put(s.name, s.stiffness, "stiffness")
    for a in design.actuators:
        put(f"k{a.name}", a.stiffness, "stiffness")
    for a in design.actuators:
        put(f"m{a.name}", a.mass, "mass")
    for i, m in enumerate(design.nodal_masses):
        put(f"m{i + 1}", m, "mass")
    put("alpha", design.damping.alpha, "damping")
    put("beta", design.damping.beta, "damping")
    return out


def with_parameters(design: FeederDesign, values: Mapping[str, float]) -> FeederDesign:
    """A validated copy of ``design`` with physical parameters (absolute values) replaced.

    Parameters
    ----------
    design : FeederDesign
        The design.
    values : mapping
        name (``physical_parameters``) -> absolute value.

    Returns
    -------
    FeederDesign
        The copy (M, C, K of Eq. 1 follow from it by ``assemble``).
    """
    known = physical_parameters(design)
    for name in values:
        if name not in known:
            raise DesignError(name, f"names no physical parameter (parameters: {', '.join(known)})")
    v = {k: float(x) for k, x in values.items()}
    beam = replace(
        design.beam, EI=v.get("EI", design.beam.EI), rhoA=v.get("rhoA", design.beam.rhoA)
    )
    supports = tuple(replace(s, stiffness=v[s.name]) if s.name in v else s for s in design.supports)
    actuators = tuple(
        replace(a, stiffness=v.get(f"k{a.name}", a.stiffness), mass=v.get(f"m{a.name}", a.mass))
        for a in design.actuators
    )
    nodal = tuple(v.get(f"m{i + 1}", m) for i, m in enumerate(design.nodal_masses))
    damping = replace(
        design.damping,
        alpha=v.get("alpha", design.damping.alpha),
        beta=v.get("beta", design.damping.beta),
    )
    return replace(
        design,
        beam=beam,
        supports=supports,
        actuators=actuators,
        nodal_masses=nodal,
        damping=damping,
    )


def expand_tolerances(
    designs: Sequence[FeederDesign], tolerances: Mapping[str, float]
) -> dict[str, float]:
    """Per-parameter relative tolerances from ``{name or group: tol}`` (a fraction, 0.05 = 5 %).

    A group gives its tolerance to each of its parameters that is non-zero in one of
    ``designs`` (a zero nodal mass stays zero whatever its relative deviation); a parameter
    named alone overrides its group.

    Parameters
    ----------
    designs : sequence of FeederDesign
        The designs the tolerances apply to (the original and the modified).
    tolerances : mapping
        name or group -> relative tolerance.

    Returns
    -------
    dict
        parameter name -> tolerance, in the model's parameter order.
    """
    params = physical_parameters(designs[0])
    for name, tol in tolerances.items():
        if name not in params and name not in GROUPS:
            raise DesignError(
                f"tolerance.{name}",
                f"names no physical parameter or group (parameters: {', '.join(params)}; "
                f"groups: {', '.join(GROUPS)})",
            )
        if (
            isinstance(tol, bool)
            or not isinstance(tol, (int, float))
            or not math.isfinite(tol)
            or tol < 0
        ):
            raise DesignError(
                f"tolerance.{name}", f"must be a finite non-negative fraction, got {tol!r}"
            )
    nonzero = {n for d in designs for n, (v, _) in physical_parameters(d).items() if v != 0.0}
    out = {}
    for name, (_, group) in params.items():
        if name in tolerances:
            out[name] = float(tolerances[name])
        elif group in tolerances and name in nonzero:
            out[name] = float(tolerances[group])
    return out


def sample_deviations(
    design: FeederDesign,
    tolerances: Mapping[str, float],
    seed: int,
    index: int,
    distribution: str = "normal",
) -> dict[str, float]:
    """Relative deviations d_j of sample ``index`` for the parameters in ``tolerances``.

    One draw per physical parameter of ``design`` from the sample's own generator
    (``SeedSequence(seed, spawn_key=(index,))``), so the deviations of a sample depend on
    (seed, index, tolerance) only.

    Parameters
    ----------
    design : FeederDesign
        The nominal design (its parameter order).
    tolerances : mapping
        parameter -> relative tolerance (``expand_tolerances``).
    seed : int
        The study's seed.
    index : int
        The sample.
    distribution : str
        ``"normal"`` (tol a standard deviation) or ``"uniform"`` (tol a half-width).

    Returns
    -------
    dict
        parameter -> d_j.
    """
    if distribution not in DISTRIBUTIONS:
        raise DesignError(
            "distribution", f"must be one of {', '.join(DISTRIBUTIONS)}, got {distribution!r}"
        )
    names = list(physical_parameters(design))
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(index),)))
    z = (
        rng.standard_normal(len(names))
        if distribution == "normal"
        else rng.uniform(-1.0, 1.0, len(names))
    )
    return {n: float(tolerances[n] * z[j]) for j, n in enumerate(names) if n in tolerances}


def perturbed(
    design: FeederDesign, deviations: Mapping[str, float]
) -> tuple[FeederDesign, dict[str, float]]:
    """The plant with each parameter at nominal * (1 + d), and those values.

    The plant carries no DSM variables: their bounds are about changing the nominal design, and
    would refuse a sampled plant whose parameter lies near one.

    Parameters
    ----------
    design : FeederDesign
        The nominal design.
    deviations : mapping
        parameter -> relative deviation d.

    Returns
    -------
    plant : FeederDesign
        The perturbed plant (Eq. 1's parameters).
    values : dict
        parameter -> its sampled absolute value.
    """
    params = physical_parameters(design)
    values = {n: params[n][0] * (1.0 + d) for n, d in deviations.items()}
    plant = replace(design, dsm=replace(design.dsm, variables=()))
    return with_parameters(plant, values), values
