"""Robustness of an open-loop drive to the plant's parameters, and design sweeps.

The forces of Eq. 10 are computed on a model; the real feeder's springs, masses and damping
differ from it by a few percent.  A Monte Carlo sample perturbs the physical parameters of
the model (Eq. 1: EI and rho*A of the tray, the support springs k_l, k_r, k_x, the leaf
springs k_ai and actuator masses m_ai, the nodal masses m_i, the Rayleigh coefficients
alpha, beta), re-assembles M, C, K (``assembly``), drives the perturbed plant with the
nominal design's forces (the open-loop case: nothing is re-identified), re-simulates Eq. 1
(``simulation``, the nominal run's integrator and step) and computes the Table-2 figures
with the same ``metrics`` code as the nominal solve.  A batch builds its plants' matrices in
bulk and simulates them block-lifted, a stack at a time (``simulate_many_positions``); with
zero tolerance a sample is the nominal plant to the bit and its figures the nominal run's to
round-off.

Sample i draws its relative deviations d_j from its own generator (``SeedSequence(seed,
spawn_key=(i,))``), one draw per physical parameter of the model whether or not that
parameter is perturbed, so a sample can be recomputed alone and a 2 % and a 5 % study of the
same seed perturb in the same directions.  A parameter's sampled value is nominal * (1 + d_j),
with d_j = tol_j * N(0, 1) (``normal``: tol is a standard deviation) or tol_j * U(-1, 1)
(``uniform``: tol is a half-width).  The original and the modified design get the same d.

The sensitivity of the spread to each parameter is Spearman's rank correlation of the
sampled deviation d_j, and of |d_j|, with each figure over the successful samples (the second
catches a figure that grows whichever way the parameter moves).

A sweep runs the whole solve (SPEC §3) or the study (§5) at each point of a grid of settings
or physical parameters (absolute values).

Everything here is numpy and scipy; the distribution over processes is ``workbench.distributed``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from .metrics import Metrics, desired_matrix, error_labels, tracking_figures_many
from .model.assembly import assemble
from .model.design import FeederDesign
from .model.schema import DesignError
from .simulation import simulate_many_positions

__all__ = [
    "DISTRIBUTIONS",
    "GROUPS",
    "OpenLoopDrive",
    "RobustnessProblem",
    "SweepProblem",
    "average_ranks",
    "expand_tolerances",
    "physical_parameters",
    "quantiles",
    "rank_correlation",
    "robustness_batch",
    "sensitivity",
    "sample_deviations",
    "summarize_robustness",
    "sweep_batch",
    "sweep_grid",
    "table2_figures",
    "with_parameters",
    "with_setting",
]

GROUPS = ("stiffness", "mass", "damping")
DISTRIBUTIONS = ("normal", "uniform")
QUANTILES = (("p5", 5.0), ("p50", 50.0), ("p95", 95.0))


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


# ---------------------------------------------------------------------- figures
def _table2(errors: Mapping, summary: Mapping, outputs: Sequence[str]) -> dict[str, float]:
    """The Table-2 error figures from a run's ``errors`` (in the metrics' label order) and
    ``summary``."""
    out = {k: float(v) for k, v in summary.items()}
    imposed = list(outputs)
    others = [lab for lab in errors if lab.startswith("y") and lab not in imposed]
    for kind in ("rms", "max"):
        for lab in imposed + others:
            out[f"{kind}_{lab}"] = float(errors[lab][kind])
    return out


def table2_figures(m: Metrics, outputs: Sequence[str], forces: bool = False) -> dict[str, float]:
    """The Table-2 figures of a run (the keys of ``study.table2``).

    The maxima of the Fig. 10 histories (whole run and last period), e_eta RMS, RMS and MAX of
    each imposed output and of each non-imposed vertical tray displacement, and with ``forces``
    the force figures.

    Parameters
    ----------
    m : Metrics
        The run's metrics (``metrics.tracking_metrics``).
    outputs : sequence of str
        The imposed outputs.
    forces : bool
        Add the forces' RMS and MAX.

    Returns
    -------
    dict
        key -> figure [m, deg or N].
    """
    out = _table2(m.errors, m.summary, outputs)
    if forces:
        for kind in ("rms", "max"):
            for f, v in m.forces.items():
                out[f"{kind}_{f}"] = float(v[kind])
        out["avg_rms_f"] = float(m.average_force_rms)
    return out


@dataclass(frozen=True)
class OpenLoopDrive:
    """A nominal design and the forces computed on it, as the samples replay them.

    ``f`` [K+1 x N_A] sampled every ``ts`` [s] from t = 0, held by ``hold``, integrated by
    ``integrator`` (the nominal verification run's); ``desired[label]`` the desired motion
    over ``t``; ``period`` [s] the reference's; ``nominal`` the nominal run's Table-2
    figures; ``S_tilde`` its fictitious output map (Eq. 8).
    """

    name: str
    design: FeederDesign
    t: np.ndarray
    f: np.ndarray
    ts: float
    integrator: str
    hold: str
    desired: Mapping[str, np.ndarray]
    period: float
    nominal: Mapping[str, float]
    S_tilde: np.ndarray | None = None

    @classmethod
    def from_solve(cls, name: str, res) -> OpenLoopDrive:
        """The drive of a successful :class:`SolveResult` (its forces, integrator and figures)."""
        if not res.success:
            raise ValueError(f"{name}: the nominal solve failed: {res.message}")
        integrator, hold = res.simulation.integrator.split("-")
        return cls(
            name=name,
            design=res.design,
            t=res.simulation.t,
            f=res.inversion.f,
            ts=res.design.simulation.ts,
            integrator=integrator,
            hold=hold,
            desired=dict(res.desired),
            period=res.reference.period,
            nominal=table2_figures(res.metrics, res.design.outputs),
            S_tilde=None if res.redefinition is None else res.redefinition.S_tilde,
        )

    def position_labels(self, system) -> list[str]:
        """The coordinates the figures need (outputs, coordinates of interest, every tray y and
        phi), in the system's order."""
        need = set(self.design.outputs) | set(self.design.interest)
        return [lab for lab in system.labels if lab in need or lab.startswith(("y", "phi"))]

    def figures_of_plants(self, M, C, K, B, labels, desired=None) -> list[dict[str, float]]:
        """Drive a stack of plants [S x N x N] (Eq. 1) with the nominal forces; their Table-2
        figures, each plant's as if simulated alone.

        ``labels``: ``position_labels``; ``desired``: ``desired_matrix`` of the desired motion
        in ``error_labels`` order (built here when not given).

        Raises
        ------
        FloatingPointError
            A plant's simulation diverged (the message names the first).
        """
        d = self.design
        errs = error_labels(labels, d.outputs, d.interest)
        index = {lab: i for i, lab in enumerate(d.labels)}
        Z = simulate_many_positions(
            M, C, K, B, self.f, self.ts, [index[lab] for lab in errs], self.integrator, self.hold
        )
        bad = ~np.isfinite(Z).all(axis=(1, 2))
        if bad.any():
            raise FloatingPointError(
                f"the simulation of the perturbed plant diverged (plant {int(np.argmax(bad))})"
            )
        D = desired_matrix(self.desired, errs) if desired is None else desired
        many = tracking_figures_many(
            self.t, Z, errs, D, d.outputs, d.interest, self.period, labels_all=labels
        )
        return [_table2(e, sm, d.outputs) for e, sm in many]

    def figures(self, design: FeederDesign) -> dict[str, float]:
        """Drive ``design`` (a perturbed copy of this one's) with the nominal forces; its
        figures."""
        system = assemble(design)
        try:
            return self.figures_of_plants(
                system.M[None],
                system.C[None],
                system.K[None],
                system.B,
                self.position_labels(system),
            )[0]
        except FloatingPointError:
            raise FloatingPointError("the simulation of the perturbed plant diverged") from None


@dataclass(frozen=True)
class RobustnessProblem:
    """What every batch of samples needs (sent once to each worker).

    ``drives`` by design name ("original", "modified"); ``tolerances`` the per-parameter
    relative tolerances (``expand_tolerances``); ``resolve``: also re-solve each sample
    (the whole chain of SPEC §3 on the perturbed plant, as the nominal design was solved:
    what a perfectly identified plant would give the causal method).
    """

    drives: Mapping[str, OpenLoopDrive]
    tolerances: Mapping[str, float]
    seed: int = 0
    distribution: str = "normal"
    samples: int = 100
    resolve: bool = False

    def __post_init__(self):
        if not self.drives:
            raise DesignError("designs", "at least one nominal design is needed")
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 1:
            raise DesignError("samples", f"must be a positive integer, got {self.samples!r}")
        if self.distribution not in DISTRIBUTIONS:
            raise DesignError(
                "distribution",
                f"must be one of {', '.join(DISTRIBUTIONS)}, got {self.distribution!r}",
            )

    @property
    def reference_design(self) -> FeederDesign:
        return next(iter(self.drives.values())).design


def _sample(problem: RobustnessProblem, i: int) -> dict:
    t0 = time.perf_counter()
    dev = sample_deviations(
        problem.reference_design, problem.tolerances, problem.seed, i, problem.distribution
    )
    out = {"sample": int(i), "deviations": dev, "designs": {}}
    for name, drive in problem.drives.items():
        values = None
        try:
            design, values = perturbed(drive.design, dev)
            entry = {"ok": True, "figures": drive.figures(design)}
            if problem.resolve:
                from .pipeline import solve

                res = solve(design)  # from scratch: with zero tolerance it is the nominal solve
                entry["resolved"] = (
                    table2_figures(res.metrics, design.outputs, forces=True)
                    if res.success
                    else {"failed": res.message}
                )
        except Exception as exc:  # noqa: BLE001 - a failed sample is data, reported with its parameters
            entry = {
                "ok": False,
                "reason": f"{type(exc).__name__}: {exc}",
                "parameters": values
                if values is not None
                else {n: physical_parameters(drive.design)[n][0] * (1 + d) for n, d in dev.items()},
            }
        out["designs"][name] = entry
    out["seconds"] = time.perf_counter() - t0
    return out


def robustness_batch(problem: RobustnessProblem, indices: Sequence[int]) -> list[dict]:
    """Evaluate samples ``indices``: one record per sample, failures included.

    Never raises for a bad sample.  The same function runs in a Dask worker or serially.

    Parameters
    ----------
    problem : RobustnessProblem
        The nominal drives, tolerances, seed and distribution.
    indices : sequence of int
        The samples.

    Returns
    -------
    list of dict
        Per sample: its index, deviations and, per design, the figures (Table 2 of the
        perturbed plant driven by the nominal forces, Eq. 1) or the reason it failed.
    """
    t0 = time.perf_counter()
    indices = [int(i) for i in indices]
    if problem.resolve:  # each sample's own solve dominates: one at a time
        return [_sample(problem, i) for i in indices]
    devs = [
        sample_deviations(
            problem.reference_design, problem.tolerances, problem.seed, i, problem.distribution
        )
        for i in indices
    ]
    records = [
        {"sample": i, "deviations": d, "designs": {}} for i, d in zip(indices, devs, strict=True)
    ]
    for name, drive in problem.drives.items():
        for rec, entry in zip(records, _open_loop_entries(drive, devs), strict=True):
            rec["designs"][name] = entry
    each = (time.perf_counter() - t0) / max(len(records), 1)
    for rec in records:
        rec["seconds"] = each
    return records


PLANTS_TOGETHER = (
    2  # plants simulated as one stack: the Python steps shared, the arrays still in cache
)


def _admissible(design: FeederDesign) -> dict[str, tuple]:
    """Per physical parameter the interval its field admits (lo, hi, lo_open, hi_open)."""

    def interval(obj, name):
        f = {f.name: f for f in dataclasses.fields(obj)}[name]
        return f.metadata.get("interval") or (-math.inf, math.inf, True, True)

    out = {"EI": interval(design.beam, "EI"), "rhoA": interval(design.beam, "rhoA")}
    for sup in design.supports:
        out[sup.name] = interval(sup, "stiffness")
    for a in design.actuators:
        out[f"k{a.name}"] = interval(a, "stiffness")
        out[f"m{a.name}"] = interval(a, "mass")
    for i in range(len(design.nodal_masses)):
        out[f"m{i + 1}"] = (0.0, math.inf, False, True)
    out["alpha"] = interval(design.damping, "alpha")
    out["beta"] = interval(design.damping, "beta")
    return out


def _open_loop_entries(drive: OpenLoopDrive, devs: Sequence[Mapping[str, float]]) -> list[dict]:
    """The samples' entries of one drive: the plants' M, K built in bulk from the nominal
    assembly and its derivatives (Eq. 1's matrices are linear in each physical parameter),
    C = alpha M + beta K as ``assemble`` forms it, simulated and evaluated a stack at a time.

    A sample whose values lie outside their fields' intervals is built as a design (its
    ``DesignError`` is the reason it failed); a stack that fails is evaluated plant by plant,
    so that a failure is the failing sample's alone.
    """
    design = drive.design
    params = physical_parameters(design)
    names = sorted({n for d in devs for n in d}, key=list(params).index)
    nominal = np.array([params[n][0] for n in names])
    D = np.array([[d.get(n, 0.0) for n in names] for d in devs]).reshape(len(devs), len(names))
    V = nominal * (1.0 + D)  # the sampled values, as ``perturbed`` makes them
    entries: list = [None] * len(devs)
    lims = _admissible(design)
    ok = np.isfinite(V).all(axis=1)
    for j, n in enumerate(names):
        lo, hi, lo_open, hi_open = lims[n]
        ok &= (V[:, j] > lo) if lo_open else (V[:, j] >= lo)
        ok &= (V[:, j] < hi) if hi_open else (V[:, j] <= hi)
    for s in np.flatnonzero(~ok):
        entries[s] = _entry_of_design(drive, devs[s])
    good = np.flatnonzero(ok)
    if good.size == 0:
        return entries
    plant0 = replace(design, dsm=replace(design.dsm, variables=()))
    s0 = assemble(plant0)
    labels = drive.position_labels(s0)
    structural = [j for j, n in enumerate(names) if n not in ("alpha", "beta")]
    dM = np.zeros((len(structural), s0.n, s0.n))
    dK = np.zeros_like(dM)
    for r, j in enumerate(structural):
        step = nominal[j] if nominal[j] != 0.0 else 1.0
        s1 = assemble(with_parameters(plant0, {names[j]: nominal[j] + step}))
        dM[r], dK[r] = (s1.M - s0.M) / step, (s1.K - s0.K) / step
    dV = (V - nominal)[:, structural]  # exactly 0 for an unperturbed parameter
    ia = names.index("alpha") if "alpha" in names else None
    ib = names.index("beta") if "beta" in names else None
    D = desired_matrix(drive.desired, error_labels(labels, design.outputs, design.interest))
    for c in range(0, good.size, PLANTS_TOGETHER):
        sel = good[c : c + PLANTS_TOGETHER]
        M = s0.M + np.einsum("sj,jab->sab", dV[sel], dM)
        K = s0.K + np.einsum("sj,jab->sab", dV[sel], dK)
        alpha = V[sel, ia] if ia is not None else np.full(len(sel), design.damping.alpha)
        beta = V[sel, ib] if ib is not None else np.full(len(sel), design.damping.beta)
        C = alpha[:, None, None] * M + beta[:, None, None] * K
        try:
            figs = drive.figures_of_plants(M, C, K, s0.B, labels, D)
        except Exception:  # noqa: BLE001 - one plant at a time finds the sample that failed
            figs = None
        for r, s in enumerate(sel):
            entries[s] = (
                {"ok": True, "figures": figs[r]}
                if figs is not None
                else _entry_of_design(drive, devs[s])
            )
    return entries


def _entry_of_design(drive: OpenLoopDrive, dev: Mapping[str, float]) -> dict:
    """One sample's entry through its own design (validated) and assembly."""
    values = None
    try:
        design, values = perturbed(drive.design, dev)
        return {"ok": True, "figures": drive.figures(design)}
    except Exception as exc:  # noqa: BLE001 - a failed sample is data, reported with its parameters
        return {
            "ok": False,
            "reason": f"{type(exc).__name__}: {exc}",
            "parameters": values
            if values is not None
            else {n: physical_parameters(drive.design)[n][0] * (1 + d) for n, d in dev.items()},
        }


# ---------------------------------------------------------------------- summary
def quantiles(values) -> dict[str, float]:
    """min, p5, p50, p95, max of ``values`` (linear interpolation between order statistics).

    Parameters
    ----------
    values : array_like
        The figures.

    Returns
    -------
    dict
        ``min``, ``p5``, ``p50``, ``p95``, ``max``.
    """
    v = np.asarray(values, float)
    q = np.percentile(v, [p for _, p in QUANTILES])
    return {
        "min": float(v.min()),
        **{k: float(x) for (k, _), x in zip(QUANTILES, q, strict=True)},
        "max": float(v.max()),
    }


def average_ranks(x) -> np.ndarray:
    """The ranks 1..n of ``x``, ties sharing their average rank (``scipy.stats.rankdata``'s
    default, which is not imported here: importing ``workbench.distributed`` took 1.06 s with
    ``scipy.stats``, 0.38 s without, which every process running a robustness study or a sweep,
    a Dask worker among them, pays).

    Parameters
    ----------
    x : array_like
        One-dimensional samples.

    Returns
    -------
    ndarray
        The ranks (float); NaN everywhere when ``x`` holds a NaN (as rankdata propagates it).
    """
    x = np.asarray(x, float).ravel()
    if np.isnan(x).any():
        return np.full(x.shape, np.nan)
    order = np.argsort(x, kind="mergesort")
    xs = x[order]
    first = np.r_[True, xs[1:] != xs[:-1]]  # the first of each group of equal values
    group = np.cumsum(first) - 1  # each sorted value's group
    bounds = np.r_[np.flatnonzero(first), len(x)]  # group g spans sorted places bounds[g:g+2]
    ranks = np.empty(len(x))
    ranks[order] = 0.5 * (bounds[group] + bounds[group + 1] + 1)
    return ranks


def rank_correlation(x, y) -> float | None:
    """Spearman's rank correlation of ``x`` and ``y`` (average ranks for ties).

    Parameters
    ----------
    x, y : array_like
        The paired samples.

    Returns
    -------
    float or None
        The correlation; None when either is constant or there are fewer than 3 pairs.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 3:
        return None
    return _ranked_correlation(_centred_ranks(x), _centred_ranks(y))


def _centred_ranks(x) -> np.ndarray:
    r = average_ranks(x)
    return r - r.mean()


def _ranked_correlation(rx: np.ndarray, ry: np.ndarray) -> float | None:
    """Pearson's correlation of centred ranks; None when either is constant."""
    if len(rx) < 3:
        return None
    den = math.sqrt(float(rx @ rx) * float(ry @ ry))
    if den == 0.0:
        return None
    return float(rx @ ry / den)


def sensitivity(D: np.ndarray, v: np.ndarray, names: Sequence[str]) -> list[dict]:
    """Per parameter, how the figure ``v`` follows its deviation.

    Per parameter j: the rank correlation of its deviation D[:, j] with the figure ``v`` (a
    monotonic effect: a stiffer spring, a larger error) and of |D[:, j]| with it (an effect of
    either sign: the nominal forces are tuned to the nominal plant, so a figure at its nominal
    optimum grows whichever way the parameter moves).

    Parameters
    ----------
    D : ndarray
        [samples x parameters] the deviations.
    v : ndarray
        [samples] the figure.
    names : sequence of str
        The parameters.

    Returns
    -------
    list of dict
        Per parameter both correlations, sorted by the larger of the two magnitudes.
    """
    ranks = [(_centred_ranks(D[:, j]), _centred_ranks(np.abs(D[:, j]))) for j in range(len(names))]
    return _sensitivity_of_ranks(ranks, _centred_ranks(v), names)


def _sensitivity_of_ranks(ranks, rv: np.ndarray, names: Sequence[str]) -> list[dict]:
    """``sensitivity`` from the centred ranks of each deviation and its magnitude (computed
    once per study) and of the figure."""
    rows = []
    for (rd, rabs), n in zip(ranks, names, strict=True):
        rc, ra = _ranked_correlation(rd, rv), _ranked_correlation(rabs, rv)
        rows.append({"parameter": n, "rank_correlation": rc, "abs_rank_correlation": ra})
    rows.sort(
        key=lambda r: -max(abs(r["rank_correlation"] or 0.0), abs(r["abs_rank_correlation"] or 0.0))
    )
    return rows


def summarize_robustness(problem: RobustnessProblem, records: Sequence[dict]) -> dict:
    """The robustness document (SPEC §7) of the sample records (any order).

    Per design: the nominal figures, the quantiles of every figure over the successful samples,
    the relative spread (p95 - p5) / nominal, and per figure the parameters ranked by |rank
    correlation| of their deviation with it.  ``failed`` lists every failed sample with its
    design, parameters and reason.

    Parameters
    ----------
    problem : RobustnessProblem
        The problem the records come from.
    records : sequence of dict
        ``robustness_batch``'s records.

    Returns
    -------
    dict
        The document.
    """
    records = sorted(records, key=lambda r: r["sample"])
    params = physical_parameters(problem.reference_design)
    names = list(problem.tolerances)
    doc = {
        "samples": problem.samples,
        "seed": problem.seed,
        "distribution": problem.distribution,
        "tolerances": {
            n: {
                "tolerance": problem.tolerances[n],
                "group": params[n][1],
                **{
                    d: physical_parameters(drive.design)[n][0]
                    for d, drive in problem.drives.items()
                },
            }
            for n in names
        },
        "failed": [],
    }
    for dname, drive in problem.drives.items():
        ok = [r for r in records if r["designs"][dname]["ok"]]
        for r in records:
            e = r["designs"][dname]
            if not e["ok"]:
                doc["failed"].append(
                    {
                        "sample": r["sample"],
                        "design": dname,
                        "parameters": e["parameters"],
                        "deviations": r["deviations"],
                        "reason": e["reason"],
                    }
                )
        block = {
            "nominal": dict(drive.nominal),
            "succeeded": len(ok),
            "metrics": {},
            "relative_spread": {},
            "sensitivity": {},
        }
        if ok:
            keys = list(ok[0]["designs"][dname]["figures"])
            D = np.array([[r["deviations"][n] for n in names] for r in ok]).reshape(
                len(ok), len(names)
            )
            ranks = [
                (_centred_ranks(D[:, j]), _centred_ranks(np.abs(D[:, j])))
                for j in range(len(names))
            ]
            for k in keys:
                v = np.array([r["designs"][dname]["figures"][k] for r in ok])
                q = quantiles(v)
                block["metrics"][k] = q
                nom = drive.nominal.get(k)
                block["relative_spread"][k] = (q["p95"] - q["p5"]) / nom if nom else None
                block["sensitivity"][k] = _sensitivity_of_ranks(ranks, _centred_ranks(v), names)
            resolved = [
                (r, r["designs"][dname]["resolved"])
                for r in ok
                if "resolved" in r["designs"][dname]
            ]
            good = [x for _, x in resolved if "failed" not in x]
            if resolved:
                nominal = physical_parameters(drive.design)
                block["resolved"] = {
                    "succeeded": len(good),
                    "metrics": {
                        k: quantiles([x[k] for x in good]) for k in (good[0] if good else {})
                    },
                    "failed": [
                        {
                            "sample": r["sample"],
                            "reason": x["failed"],
                            "parameters": {
                                n: nominal[n][0] * (1 + d) for n, d in r["deviations"].items()
                            },
                        }
                        for r, x in resolved
                        if "failed" in x
                    ],
                }
        doc[dname] = block
    doc["failed"].sort(key=lambda f: (f["sample"], f["design"]))
    return doc


# ------------------------------------------------------------------------ sweeps
SETTING_ALIASES = {"frequency": "reference.frequency_hz", "amplitude": "reference.amplitude"}
SETTING_SECTIONS = (
    "reference",
    "redefinition",
    "simulation",
    "dsm",
    "yardsticks",
    "beam",
    "damping",
)


def with_setting(design: FeederDesign, name: str, value: float) -> FeederDesign:
    """A validated copy with one setting or one physical parameter set to ``value``.

    Parameters
    ----------
    design : FeederDesign
        The design.
    name : str
        ``section.field`` (e.g. ``reference.frequency_hz``; ``frequency`` and ``amplitude`` are
        short for the reference's) or a physical parameter (``physical_parameters``' names, an
        absolute value).
    value : float
        The value.

    Returns
    -------
    FeederDesign
        The copy.

    Raises
    ------
    DesignError
        An unknown name or an invalid value, naming the field.
    """
    name = SETTING_ALIASES.get(name, name)
    if "." not in name:
        return with_parameters(design, {name: value})
    section, _, fieldname = name.partition(".")
    if section not in SETTING_SECTIONS:
        raise DesignError(
            name,
            f"unknown section {section!r} (one of {', '.join(SETTING_SECTIONS)}, or a physical "
            "parameter)",
        )
    sub = getattr(design, section)
    fields = {f.name: f for f in dataclasses.fields(sub)}
    if fieldname not in fields:
        raise DesignError(name, f"no such setting (the {section} settings: {', '.join(fields)})")
    current = getattr(sub, fieldname)
    if isinstance(current, bool) or not (isinstance(current, (int, float)) or current is None):
        raise DesignError(name, f"is not a number (it is {current!r}) and cannot be swept")
    if isinstance(current, int) and not isinstance(current, bool):
        if float(value) != round(float(value)):
            raise DesignError(name, f"takes integers, got {value:g}")
        value = int(round(float(value)))
    else:
        value = float(value)
    return replace(design, **{section: replace(sub, **{fieldname: value})})


def sweep_grid(vary: Sequence[tuple[str, float, float, int]]) -> list[dict[str, float]]:
    """The Cartesian product of ``(name, lo, hi, n)`` ranges, the first name varying slowest.

    Parameters
    ----------
    vary : sequence of (str, float, float, int)
        Per setting: its name, n values from lo to hi inclusive, evenly spaced.

    Returns
    -------
    list of dict
        One ``{name: value}`` per grid point.
    """
    axes = []
    for name, lo, hi, n in vary:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise DesignError(
                f"vary.{name}", f"the number of points must be a positive integer, got {n!r}"
            )
        if n == 1 and lo != hi:
            raise DesignError(f"vary.{name}", "one point needs LO = HI")
        axes.append([(name, float(x)) for x in np.linspace(lo, hi, n)])
    names = [a[0][0] for a in axes]
    if len(set(names)) != len(names):
        raise DesignError("vary", "a name is varied twice")
    return [dict(p) for p in itertools.product(*axes)]


@dataclass(frozen=True)
class SweepProblem:
    """A base design, the grid points and what runs at each: ``run`` ``"solve"`` (the causal
    chain, or ``method``) or ``"study"`` (DSM, then original against modified)."""

    design: FeederDesign
    points: tuple
    run: str = "solve"
    method: str = "causal"

    def __post_init__(self):
        if self.run not in ("solve", "study"):
            raise DesignError("run", f"must be 'solve' or 'study', got {self.run!r}")

    def design_at(self, i: int) -> FeederDesign:
        d = self.design
        for name, v in self.points[i].items():
            d = with_setting(d, name, v)
        return d


def _sweep_point(problem: SweepProblem, i: int) -> dict:
    t0 = time.perf_counter()
    out = {"index": int(i), "values": dict(problem.points[i])}
    try:
        design = problem.design_at(i)
        if problem.run == "solve":
            from .pipeline import solve

            res = solve(design, method=problem.method)
            out["success"], out["message"] = bool(res.success), res.message
            if res.success:
                out["summary"] = table2_figures(res.metrics, design.outputs, forces=True)
                if res.floor is not None:
                    out["summary"]["floor_e_eta"] = float(res.floor.rms)
        else:
            from .study import run_study

            st = run_study(design)
            out["success"] = st.success
            out["message"] = (
                "original: " + st.original.message + " | modified: " + st.modified.message
            )
            if st.success:
                out["summary"] = {
                    w: {r["key"]: r[w] for r in st.table2} for w in ("original", "modified")
                }
                out["summary"]["variation_pct"] = {
                    r["key"]: (
                        None if not math.isfinite(r["variation_pct"]) else r["variation_pct"]
                    )
                    for r in st.table2
                }
                out["dsm_cost"] = st.dsm.cost_final
                out["p"] = {n: float(v) for n, v in zip(st.dsm.names, st.dsm.p, strict=True)}
    except Exception as exc:  # noqa: BLE001 - a failed point is data, reported with its values
        out["success"], out["message"] = False, f"{type(exc).__name__}: {exc}"
    out["seconds"] = time.perf_counter() - t0
    return out


def sweep_batch(problem: SweepProblem, indices: Sequence[int]) -> list[dict]:
    """Run the sweep points ``indices``: one record per point, failures included.

    Parameters
    ----------
    problem : SweepProblem
        The reference design, the grid and what to run at each point (the solve, SPEC §3, or
        the study, §5).
    indices : sequence of int
        The points.

    Returns
    -------
    list of dict
        Per point: its settings and figures, or the reason it failed.
    """
    return [_sweep_point(problem, i) for i in indices]
