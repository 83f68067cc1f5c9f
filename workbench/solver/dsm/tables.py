"""The study's tables: Table 1 (the modification), Table 2 (original against modified)."""

from __future__ import annotations

import math

from ..model.design import FeederDesign
from ..pipeline.metrics import variation
from ..pipeline.solving import SolveResult
from .homotopy import DSMResult

__all__ = ["table1", "table2"]


def table1(design: FeederDesign, dsm: DSMResult) -> list:
    """Rows of the paper's Table 1: the DSM's design variables before and after (Eq. 22).

    Parameters
    ----------
    design : FeederDesign
        The original design.
    dsm : DSMResult
        Its structural modification.

    Returns
    -------
    list of dict
        Per variable: name, kind, original value, bounds (absolute), modified value, change,
        the paper's modified value (when the model file gives it) and the active bound.
    """
    rows = []
    for v, p in zip(design.dsm.variables, dsm.p, strict=True):
        base = design.parameter_value(v)
        rows.append(
            {
                "name": v.name,
                "kind": v.kind,
                "original": base,
                "lower": base + v.lower,
                "upper": base + v.upper,
                "modified": base + float(p),
                "change": float(p),
                "paper_modified": None if v.paper is None else base + v.paper,
                "active": dsm.active.get(v.name),
            }
        )
    return rows


def _rows(res: SolveResult):
    """(key, label, unit, value) of one design's Table-2 figures."""
    d = res.design
    m = res.metrics
    out = [
        ("max_e_yt", "max e_yt RMS", "m", m.summary["max_e_yt"]),
        ("max_e_eta", "max e_eta RMS", "m", m.summary["max_e_eta"]),
        ("max_e_yni", "max e_yni RMS", "m", m.summary["max_e_yni"]),
        ("max_e_phi", "max e_phi RMS", "deg", m.summary["max_e_phi"]),
    ]
    imposed = list(d.outputs)
    others = [lab for lab in m.labels if lab.startswith("y") and lab not in imposed]
    for kind in ("rms", "max"):
        out += [
            (
                f"{kind}_{lab}",
                f"e_{lab} {kind.upper()} (imposed)",
                "deg" if lab.startswith("phi") else "m",
                m.errors[lab][kind],
            )
            for lab in imposed
        ]
    for kind in ("rms", "max"):
        out += [
            (f"{kind}_{lab}", f"e_{lab} {kind.upper()}", "m", m.errors[lab][kind]) for lab in others
        ]
    for kind in ("rms", "max"):
        out += [(f"{kind}_{f}", f"{f} {kind.upper()}", "N", v[kind]) for f, v in m.forces.items()]
    out.append(("avg_rms_f", "average force RMS", "N", m.average_force_rms))
    # beside the paper: the running feeder (last period, free of the start-up) and the
    # imposed outputs against the least error any causal forces from rest can leave
    for key, label in (
        ("e_yt", "max e_yt RMS, last period"),
        ("e_yni", "max e_yni RMS, last period"),
        ("e_phi", "max e_phi RMS, last period"),
    ):
        if f"last_max_{key}" in m.summary:
            out.append(
                (
                    f"last_max_{key}",
                    label,
                    "deg" if key == "e_phi" else "m",
                    m.summary[f"last_max_{key}"],
                )
            )
    # the static part (SPEC §2): the largest steady static offset of the tray's vertical motion
    offs = res.steady.get("static_offset", {}) if res.steady else {}
    tray = [abs(v) for lab, v in offs.items() if lab.startswith("y")]
    if tray:
        out.append(("static_offset_yt", "max static offset y, steady", "m", max(tray)))
    out.append(("rms_e_eta", "e_eta RMS over the run", "m", m.summary["rms_e_eta"]))
    if res.floor is not None:
        out.append(("floor_e_eta", "e_eta RMS floor (RHP zero)", "m", res.floor.rms))
    return out


def _finite_or_none(x: float):
    return x if math.isfinite(x) else None


def table2(original: SolveResult, modified: SolveResult, published=None) -> list:
    """Rows of the paper's Table 2 (and the forces) for two solves (SPEC §4).

    Parameters
    ----------
    original, modified : SolveResult
        The two designs' solves by the same method.
    published : dict, optional
        key -> (original, modified): a publication's figures for the rows it has; by default
        the design's ``published_table2`` from its model file.

    Returns
    -------
    list of dict
        Per row: key, label, unit, original, modified, variation [%] and the publication's
        figures.
    """
    paper = original.design.published_table2 if published is None else published
    a, b = _rows(original), _rows(modified)
    rows = []
    for (key, label, unit, va), (_, _, _, vb) in zip(a, b, strict=True):
        pa = paper.get(key)
        rows.append(
            {
                "key": key,
                "label": label,
                "unit": unit,
                "original": va,
                "modified": vb,
                "variation_pct": _finite_or_none(variation(va, vb)),
                "paper_original": pa[0] if pa else None,
                "paper_modified": pa[1] if pa else None,
                "paper_variation_pct": variation(*pa) if pa else None,
            }
        )
    return rows


def distance_rows(results: dict, limits: dict) -> list:
    """Each method's steady non-uniformity and non-imposed errors against the limit.

    Parameters
    ----------
    results : dict
        method -> (original, modified) :class:`SolveResult`.
    limits : dict
        ``"original"`` and ``"modified"`` -> ``limit_nonuniformity`` [m].

    Returns
    -------
    list of dict
        Per successful solve: method, design, non-uniformity, limit, their ratio and the
        non-imposed coordinates' steady error RMS.
    """
    rows = []
    for method, pair in results.items():
        for which, res in zip(("original", "modified"), pair, strict=True):
            if not res.success:
                continue
            st = res.steady
            rows.append(
                {
                    "method": method,
                    "design": which,
                    "nonuniformity_rms": st["nonuniformity_rms"],
                    "limit": limits[which],
                    "ratio_to_limit": st["nonuniformity_rms"] / limits[which],
                    "non_imposed_rms": {
                        k: v for k, v in st["errors_rms"].items() if k not in res.design.outputs
                    },
                }
            )
    return rows
