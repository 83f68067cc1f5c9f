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
    labels += tuple(lab for lab in tray_y + tray_phi if lab not in labels)
    col = {lab: j for j, lab in enumerate(labels)}
    n_t = len(t)
    # the errors one coordinate a row, so that each row's reductions run over contiguous memory
    ET = np.empty((len(labels), n_t))
    for j, lab in enumerate(labels):
        ET[j] = desired[lab]
    ET -= np.asarray(z)[:, [idx[lab] for lab in labels]].T
    ET *= np.array([_deg(lab) for lab in labels])[:, None]
    E2 = ET * ET
    ms = E2.mean(axis=1)
    mx = np.abs(ET).max(axis=1)
    errors = {lab: {"rms": float(np.sqrt(ms[j])), "max": float(mx[j])} for lab, j in col.items()}
    yni = [lab for lab in tray_y if lab not in outputs]
    groups = {"e_eta": list(outputs), "e_yni": yni, "e_phi": tray_phi, "e_yt": tray_y}
    # Fig. 10's histories: each group's mean square at every instant, one product for all four
    G = np.zeros((len(groups), len(labels)))
    for g, members in enumerate(groups.values()):
        G[g, [col[lab] for lab in members]] = 1.0 / max(len(members), 1)
    H = np.sqrt(G @ E2)
    histories = dict(zip(groups, H, strict=True))
    hmax = H.max(axis=1) if n_t else np.zeros(len(groups))
    summary = {f"max_{k}": float(v) for k, v in zip(groups, hmax, strict=True)}
    summary["rms_e_eta"] = float(np.sqrt(np.mean(H[0] * H[0])))
    t = np.asarray(t)
    if period is not None and t[-1] - t[0] >= period:
        first = int(np.searchsorted(t, t[-1] - period + 1e-12, side="left"))
        lmax = H[:, first:].max(axis=1)
        summary.update({f"last_max_{k}": float(v) for k, v in zip(groups, lmax, strict=True)})
    f = np.asarray(f, float)
    frms = np.sqrt(np.mean(f * f, axis=0))
    fmax = np.abs(f).max(axis=0)
    forces = {n: {"rms": float(frms[i]), "max": float(fmax[i])} for i, n in enumerate(force_names)}
    avg = float(np.mean([v["rms"] for v in forces.values()]))
    E = ET.T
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
