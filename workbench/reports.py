"""JSON documents of the runs (SPEC §7): what the CLI writes and sessions keep.

Plain dictionaries of numbers, strings and lists, built from the solver's result objects;
complex numbers are ``[re, im]``, lengths in m, angles in deg, forces in N, times in s.
"""

from __future__ import annotations

import numpy as np


def model_report(design) -> dict:
    """The ``workbench model`` document (SPEC §7)."""
    from .solver import Reference, assemble, natural_frequencies

    system = assemble(design)
    ref = Reference(design.reference)
    orders = ref.dominant_orders()
    labels = list(dict.fromkeys(list(design.outputs) + list(design.interest)))
    harm = ref.harmonics(labels, orders)
    return {
        "name": design.name,
        "dofs": list(system.labels),
        "forces": list(system.forces),
        "outputs": list(design.outputs),
        "natural_frequencies_hz": [float(f) for f in natural_frequencies(system)],
        "harmonics": [
            {
                "order": int(k),
                "hz": float(hz),
                "amplitude": {lab: float(harm.amplitude[j, i]) for j, lab in enumerate(labels)},
                "phase_deg": {
                    lab: float(np.degrees(harm.phase[j, i])) for j, lab in enumerate(labels)
                },
            }
            for i, (k, hz) in enumerate(zip(harm.orders, harm.hz, strict=False))
        ],
    }


def _finite(x):
    """A float, or None for NaN and inf (JSON has no such numbers)."""
    x = float(x)
    return x if np.isfinite(x) else None


def _c(z) -> list:
    return [float(np.real(z)), float(np.imag(z))]


def solve_report(res) -> dict:
    """The ``workbench solve`` document (SPEC §7) of a :class:`SolveResult`."""
    design = res.design
    rd = res.redefinition
    doc = {
        "name": design.name,
        "success": bool(res.success),
        "message": res.message,
        "dofs": list(res.system.labels) if res.system is not None else list(design.labels),
        "outputs": list(design.outputs),
        "method": res.method,
    }
    if res.steady:
        doc["steady_state"] = res.steady
    if res.harmonic_forces is not None:
        hf = res.harmonic_forces
        doc["harmonic_forces"] = {
            "harmonics": int(hf.orders.max()),
            "force_penalty": hf.mu,
            "force_rms": {
                f: float(v) for f, v in zip(res.system.forces, hf.force_rms(), strict=True)
            },
        }
    if rd is not None:
        doc["internal_dynamics"] = {
            "exact_poles": [_c(p) for p in rd.exact_poles],
            "exact_regular": bool(rd.exact.regular),
            "exact_infinite_poles": int(rd.exact.n_infinite),
            "transmission_zeros": [_c(z) for z in res.transmission_zeros]
            if res.transmission_zeros is not None
            else [],
            "stabilized_poles": [_c(p) for p in rd.stabilized_poles],
            "redefinition": {
                "mode": rd.mode,
                "success": bool(rd.success),
                "message": rd.message,
                "fictitious_output": {
                    o: {
                        lab: float(v)
                        for lab, v in zip(design.labels, row, strict=False)
                        if v != 0.0
                    }
                    for o, row in zip(design.outputs, rd.S_tilde, strict=False)
                },
                "spillover": [
                    {
                        "exact": _c(sp["exact"]),
                        "stabilized": _c(sp["stabilized"]),
                        "relative_shift": sp["relative_shift"],
                    }
                    for sp in rd.spillover
                ],
                "predicted_error_rms": {
                    o: float(v) for o, v in zip(design.outputs, rd.predicted_rms, strict=False)
                },
                "predicted_error_per_harmonic": [
                    {
                        "order": int(k),
                        "hz": float(k * design.reference.frequency_hz),
                        "error": {o: _c(e) for o, e in zip(design.outputs, row, strict=False)},
                    }
                    for k, row in zip(rd.orders, rd.predicted_error, strict=False)
                ],
                "zeros": [
                    {
                        "kind": z["kind"],
                        "exact_w": None if z["exact"] is None else _c(z["exact"]),
                        "assigned_w": _c(z["assigned"]),
                    }
                    for z in rd.zeros
                ],
                "force_gain": _finite(rd.force_gain),
                "force_gain_bound": _finite(rd.force_gain_bound),
                "seconds": rd.seconds,
                "cached": bool(rd.cached),  # taken from the worker's cache: a design solved before
                # what the fictitious output follows, the pole bound used and its source, the
                # fallback's reason
                "drive": getattr(rd, "drive", "outputs"),
                "drive_harmonics": rd.drive_harmonics,
                "max_pole": float(rd.max_pole)
                if np.isfinite(getattr(rd, "max_pole", float("nan")))
                else None,
                "bound": getattr(rd, "bound", ""),
                "fallback": getattr(rd, "fallback", ""),
            },
        }
    m = res.metrics
    if m is not None:
        doc["errors"] = {lab: dict(v) for lab, v in m.errors.items()}
        doc["summary"] = dict(m.summary)
        doc["forces"] = {k: dict(v) for k, v in m.forces.items()}
        doc["average_force_rms"] = m.average_force_rms
        doc["last_period"] = res.last_period
    if res.floor is not None:
        doc["nmp_floor"] = res.floor.as_dict()
        if m is not None:
            doc["nmp_floor"]["achieved_rms"] = m.summary["rms_e_eta"]
    doc["timings"] = {k: float(v) for k, v in res.timings.items()}
    doc.update(conveying_report(res))
    doc.update(actuator_report(res))
    return doc


def actuator_report(res) -> dict:
    """``{"actuators": {"f1": ...}}``: each actuator's stroke, peak force and mean power
    against its ratings (``solver.analysis.actuators``), for a run with a simulation."""
    if res.metrics is None or res.system is None:
        return {}
    from .solver.analysis.actuators import actuator_duty_of_run

    duty = actuator_duty_of_run(res)
    return (
        {"actuators": {f: d.as_dict() for f, d in zip(res.system.forces, duty, strict=True)}}
        if duty
        else {}
    )


def conveying_report(res) -> dict:
    """``{"conveying": ...}`` of a run whose conveying figures were computed
    (``runs.attach_conveying``), else {}."""
    c = getattr(res, "conveying", None)
    return {} if c is None else {"conveying": c.as_dict()}


def conveying_rows(original, modified) -> list:
    """The conveying row group of Table 2 (same row shape as ``study.table2``): mean speed,
    spread (max - min and relative), the largest flight height and the speed per node [m/s]."""
    from .solver.pipeline.metrics import variation

    a, b = getattr(original, "conveying", None), getattr(modified, "conveying", None)
    if a is None or b is None:
        return []
    pairs = [
        ("conveying_mean_speed", "conveying speed, mean [m/s]", "m/s", a.mean_speed, b.mean_speed),
        ("conveying_spread", "conveying speed spread [m/s]", "m/s", a.spread, b.spread),
    ]
    if a.relative_spread is not None and b.relative_spread is not None:
        pairs.append(
            (
                "conveying_relative_spread",
                "conveying spread / mean [%]",
                "%",
                100 * a.relative_spread,
                100 * b.relative_spread,
            )
        )
    pairs.append(
        (
            "conveying_max_flight",
            "max flight height [m]",
            "m",
            max(n.max_flight_height for n in a.nodes),
            max(n.max_flight_height for n in b.nodes),
        )
    )
    nb = {n.node: n for n in b.nodes}
    pairs += [
        (
            f"conveying_speed_node{n.node}",
            f"conveying speed, node {n.node} [m/s]",
            "m/s",
            n.speed,
            nb[n.node].speed,
        )
        for n in a.nodes
        if n.node in nb
    ]
    # a row whose variation is undefined (from exactly 0, parts that never move) stays out of
    # the table; the figures themselves are in each design's "conveying"
    return [
        {
            "key": key,
            "label": label,
            "unit": unit,
            "original": va,
            "modified": vb,
            "variation_pct": variation(va, vb) if va != 0 else 0.0,
            "paper_original": None,
            "paper_modified": None,
            "paper_variation_pct": None,
            "group": "conveying",
        }
        for key, label, unit, va, vb in pairs
        if va != 0 or vb == 0
    ]


def dsm_report(design, dsm) -> dict:
    from .solver.dsm.tables import table1

    return {
        "parameters": {
            r["name"]: {
                k: r[k]
                for k in (
                    "original",
                    "modified",
                    "lower",
                    "upper",
                    "change",
                    "paper_modified",
                    "active",
                )
            }
            for r in table1(design, dsm)
        },
        "dsm": {
            "cost_initial": dsm.cost_initial,
            "cost_final": dsm.cost_final,
            "converged": dsm.converged,
            "message": dsm.message,
            "harmonics_hz": [float(w / (2 * np.pi)) for w in dsm.problem.w],
            "steps": [
                {
                    "lambda": st.lam,
                    "cost": st.cost,
                    "true_cost": st.true_cost,
                    "success": st.success,
                    "stage": st.stage,
                    "p": {n: float(v) for n, v in zip(dsm.names, st.p, strict=True)},
                }
                for st in dsm.steps
            ],
            "unassigned": {
                lab: [float(zk[i]) for zk in dsm.z_f] for i, lab in enumerate(dsm.free_labels)
            },
            "seconds": dsm.seconds,
            "objective": dsm.objective,
            "comparison": dsm.comparison,
        },
    }
