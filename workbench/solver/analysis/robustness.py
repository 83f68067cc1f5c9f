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
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..inverse.simulation import simulate_many_positions
from ..model.assembly import assemble
from ..model.design import FeederDesign
from ..model.reference import Reference
from ..model.schema import DesignError
from ..pipeline.metrics import (
    Metrics,
    desired_matrix,
    error_labels,
    tracking_figures_many,
    unit_factors,
)
from .perturbation import (
    DISTRIBUTIONS,
    perturbed,
    physical_parameters,
    sample_deviations,
    with_parameters,
)

__all__ = ["OpenLoopDrive", "RobustnessProblem", "robustness_batch", "table2_figures"]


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
        in ``error_labels`` order, in the figures' units (times ``unit_factors``; built here
        when not given).  The plants' coordinates are simulated in those units too.

        Raises
        ------
        FloatingPointError
            A plant's simulation diverged (the message names the first).
        """
        d = self.design
        errs = error_labels(labels, d.outputs, d.interest)
        index = {lab: i for i, lab in enumerate(d.labels)}
        units = unit_factors(errs)
        cols = [index[lab] for lab in errs]
        Z = simulate_many_positions(
            M, C, K, B, self.f, self.ts, cols, self.integrator, self.hold, scale=units
        )
        bad = ~np.isfinite(Z).all(axis=(1, 2))
        if bad.any():
            raise FloatingPointError(
                f"the simulation of the perturbed plant diverged (plant {int(np.argmax(bad))})"
            )
        D = desired_matrix(self.desired, errs) * units if desired is None else desired
        many = tracking_figures_many(
            self.t, Z, errs, D, d.outputs, d.interest, self.period, labels_all=labels, in_units=True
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

    Examples
    --------
    >>> from workbench.modelfile import load_model
    >>> from workbench.solver.pipeline.solving import solve
    >>> d = load_model("models/paper-feeder.toml")
    >>> d = replace(d, simulation=replace(d.simulation, duration=0.2))
    >>> drive = OpenLoopDrive.from_solve("original", solve(d))
    >>> (rec,) = robustness_batch(RobustnessProblem({"original": drive}, {}), [0])
    >>> fig = rec["designs"]["original"]["figures"]  # nothing perturbed: the nominal run
    >>> bool(np.allclose([fig[k] for k in drive.nominal], list(drive.nominal.values())))
    True
    >>> recs = robustness_batch(RobustnessProblem({"original": drive}, {"kx": 0.05}), [0, 1])
    >>> [r["designs"]["original"]["figures"]["max_e_eta"] > fig["max_e_eta"] for r in recs]
    [True, True]
    """
    t0 = time.perf_counter()
    indices = [int(i) for i in indices]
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
    shared = problem.drives.items() if problem.resolve else ()
    refs = {n: _SharedReference(d.design.reference) for n, d in shared}
    for rec in records:
        rec["seconds"] = each
        if problem.resolve:  # each sample's own solve, after the open-loop plants in bulk
            t1 = time.perf_counter()
            for name, drive in problem.drives.items():
                if rec["designs"][name]["ok"]:
                    rec["designs"][name] = _resolved(
                        drive, rec["deviations"], rec["designs"][name], refs[name]
                    )
            rec["seconds"] += time.perf_counter() - t1
    return records


class _SharedReference(Reference):
    """The nominal reference, shared by a batch's re-solves (a sample perturbs the plant, never
    the reference): the commanded shape on a grid evaluated once (read-only), the transform
    and the gains kept as ``Reference`` keeps them; every value as a fresh one gives it."""

    def shape(self, t):
        t = np.asarray(t, float)
        memo = self.__dict__.setdefault("_on_grids", {})
        key = (t.shape, float(t[0]), float(t[-1])) if t.size else (t.shape,)
        hit = memo.get(key)
        if hit is None or not np.array_equal(hit[0], t):
            out = super().shape(t)
            for a in out:
                a.setflags(write=False)
            if len(memo) >= 8:
                memo.clear()
            hit = memo[key] = (t.copy(), out)
        return hit[1]


def _resolved(drive: OpenLoopDrive, dev: Mapping[str, float], entry: dict, ref) -> dict:
    """``entry`` with the sample's own solve (``resolved``: its Table-2 figures, or why it
    failed), the causal chain as ``solve`` runs it with the batch's shared reference ``ref``;
    an exception is the sample's failure, reported with its parameters."""
    from ..pipeline.causal import solve_causal

    values = None
    try:
        design, values = perturbed(drive.design, dev)
        if design.reference != drive.design.reference:
            ref = Reference(design.reference)
        t0 = time.perf_counter()
        # from scratch: with zero tolerance it is the nominal solve (its figures alone)
        res = solve_causal(
            design, assemble(design), ref, design.simulation.integrator, started=t0, series=False
        )
        return {
            **entry,
            "resolved": table2_figures(res.metrics, design.outputs, forces=True)
            if res.success
            else {"failed": res.message},
        }
    except Exception as exc:  # noqa: BLE001 - a failed sample is data, reported with its parameters
        return _failed(drive, dev, values, exc)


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
    errs = error_labels(labels, design.outputs, design.interest)
    D = desired_matrix(drive.desired, errs) * unit_factors(errs)  # in the figures' units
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


def _failed(drive: OpenLoopDrive, dev: Mapping[str, float], values, exc: Exception) -> dict:
    """A sample's failure entry: why, and its parameters (computed from ``dev`` when the
    perturbation itself failed)."""
    return {
        "ok": False,
        "reason": f"{type(exc).__name__}: {exc}",
        "parameters": values
        if values is not None
        else {n: physical_parameters(drive.design)[n][0] * (1 + d) for n, d in dev.items()},
    }


def _entry_of_design(drive: OpenLoopDrive, dev: Mapping[str, float]) -> dict:
    """One sample's entry through its own design (validated) and assembly."""
    values = None
    try:
        design, values = perturbed(drive.design, dev)
        return {"ok": True, "figures": drive.figures(design)}
    except Exception as exc:  # noqa: BLE001 - a failed sample is data, reported with its parameters
        return _failed(drive, dev, values, exc)
