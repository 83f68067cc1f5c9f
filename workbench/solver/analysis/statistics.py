"""The spread of the sampled figures: quantiles, rank correlations and the sensitivity summary."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .perturbation import (
    physical_parameters,
)
from .robustness import RobustnessProblem

__all__ = ["average_ranks", "quantiles", "rank_correlation", "sensitivity", "summarize_robustness"]


QUANTILES = (("p5", 5.0), ("p50", 50.0), ("p95", 95.0))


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
