"""Tracking metrics of a simulated run (SPEC §4, Table 2, Fig. 10).

e_i = z_i^des - z_i for every imposed coordinate and coordinate of interest; RMS and MAX
(of |e|) over the simulated time; rotations in degrees.  Time histories (Fig. 10): at each
instant e_eta(t) is the RMS over the imposed outputs, e_yni(t) over the vertical tray
displacements that are not imposed, e_phi(t) over all nodal rotations [deg], e_yt(t) over all
vertical tray displacements; Table 2 reports their maxima.  Forces: RMS and MAX (of |f|) per
actuator and the average RMS.  ``variation`` gives the percent change of a modified design.
Beside the paper's figures: ``rms_e_eta`` (the run RMS of e_eta(t), comparable with the
non-minimum-phase floor of ``limits``) and, given the period, the maxima of the histories
over the last simulated period (``last_max_*``: the running feeder, free of the start-up).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Metrics", "rms", "tracking_metrics", "variation"]


def rms(x, axis=0):
    """Root mean square along ``axis``.

    Parameters
    ----------
    x : array_like
        The samples.
    axis : int
        The axis to average over.

    Returns
    -------
    ndarray or float
        sqrt(mean(x^2)) along ``axis``.
    """
    x = np.asarray(x, float)
    return np.sqrt(np.mean(x * x, axis=axis))


def _deg(label: str) -> float:
    return float(np.degrees(1.0)) if label.startswith("phi") else 1.0


@dataclass(frozen=True)
class Metrics:
    """Error and force figures of one run.

    ``errors[label] = {"rms", "max"}`` in m (deg for rotations); ``histories`` holds the
    Fig. 10 curves e_eta, e_yni, e_phi, e_yt over ``t``; ``summary`` their maxima;
    ``forces[name] = {"rms", "max"}`` in N; ``error_series`` the e_i(t) [len(t) x labels].
    """

    t: np.ndarray
    labels: tuple[str, ...]
    error_series: np.ndarray
    errors: dict
    histories: dict
    summary: dict
    forces: dict
    average_force_rms: float


def tracking_metrics(
    t, z, labels_all, desired, outputs, interest, f, force_names, period: float | None = None
) -> Metrics:
    """The Table-2 metrics of a simulated run (SPEC §4; Fig. 10's histories).

    Parameters
    ----------
    t : ndarray
        The run's time grid [s].
    z : ndarray
        [len(t) x N] the simulated motion (Eq. 1).
    labels_all : sequence of str
        The labels of ``z``'s columns.
    desired : dict
        label -> desired motion over ``t``, for the outputs, the coordinates of interest and
        every tray coordinate (y, phi).
    outputs : sequence of str
        The imposed outputs (Eq. 5).
    interest : sequence of str
        The coordinates of interest.
    f : ndarray
        [len(t) x N_A] the forces.
    force_names : sequence of str
        The actuators' names.
    period : float, optional
        The reference's period T: with it also the histories' maxima over the last period.

    Returns
    -------
    Metrics
        Per coordinate the error RMS and MAX (rotations in deg), the histories e_eta, e_yni,
        e_phi, e_yt and their maxima (Table 2), ``rms_e_eta``, the forces' RMS and MAX and their
        average RMS.
    """
    idx = {lab: i for i, lab in enumerate(labels_all)}
    labels = tuple(dict.fromkeys(list(outputs) + list(interest)))
    tray_y = [lab for lab in labels_all if lab.startswith("y")]
    tray_phi = [lab for lab in labels_all if lab.startswith("phi")]
    for lab in tray_y + tray_phi:
        if lab not in labels:
            labels += (lab,)
    E = np.empty((len(t), len(labels)))
    for j, lab in enumerate(labels):
        E[:, j] = (desired[lab] - z[:, idx[lab]]) * _deg(lab)
    col = {lab: j for j, lab in enumerate(labels)}
    errors = {
        lab: {"rms": float(rms(E[:, j])), "max": float(np.max(np.abs(E[:, j])))}
        for lab, j in col.items()
    }

    def group_rms(group):
        if not group:
            return np.zeros(len(t))
        return rms(E[:, [col[g] for g in group]], axis=1)

    yni = [lab for lab in tray_y if lab not in outputs]
    histories = {
        "e_eta": group_rms(list(outputs)),
        "e_yni": group_rms(yni),
        "e_phi": group_rms(tray_phi),
        "e_yt": group_rms(tray_y),
    }
    summary = {f"max_{k}": float(v.max()) for k, v in histories.items()}
    summary["rms_e_eta"] = float(rms(histories["e_eta"]))
    t = np.asarray(t)
    if period is not None and t[-1] - t[0] >= period:
        last = t >= t[-1] - period + 1e-12
        summary.update({f"last_max_{k}": float(v[last].max()) for k, v in histories.items()})
    f = np.asarray(f, float)
    forces = {
        n: {"rms": float(rms(f[:, i])), "max": float(np.max(np.abs(f[:, i])))}
        for i, n in enumerate(force_names)
    }
    avg = float(np.mean([v["rms"] for v in forces.values()]))
    return Metrics(
        t=np.asarray(t),
        labels=labels,
        error_series=E,
        errors=errors,
        histories=histories,
        summary=summary,
        forces=forces,
        average_force_rms=avg,
    )


def variation(original: float, modified: float) -> float:
    """Percent variation of ``modified`` against ``original`` (Table 2's last column).

    Parameters
    ----------
    original, modified : float
        The two figures.

    Returns
    -------
    float
        100 (modified / original - 1); 0 when both are 0, NaN when only the original is.
    """
    if original == 0:
        return 0.0 if modified == 0 else float("nan")
    return 100.0 * (modified - original) / abs(original)
