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

__all__ = [
    "Metrics",
    "desired_matrix",
    "error_labels",
    "rms",
    "tracking_figures_many",
    "tracking_metrics",
    "unit_factors",
    "variation",
]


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


def unit_factors(labels) -> np.ndarray:
    """Each coordinate's factor to the figures' unit (deg for a rotation, 1 otherwise)."""
    return np.array([_deg(lab) for lab in labels])


@dataclass(frozen=True)
class Metrics:
    """Error and force figures of one run.

    ``errors[label] = {"rms", "max"}`` in m (deg for rotations); ``histories`` holds the
    Fig. 10 curves e_eta, e_yni, e_phi, e_yt over ``t``; ``summary`` their maxima;
    ``forces[name] = {"rms", "max"}`` in N; ``error_series`` the e_i(t) [len(t) x labels].
    A run evaluated for its figures alone (``series=False``) has neither ``error_series`` nor
    ``histories`` (None).
    """

    t: np.ndarray
    labels: tuple[str, ...]
    error_series: np.ndarray | None
    errors: dict
    histories: dict | None
    summary: dict
    forces: dict
    average_force_rms: float


def _layout(labels_all, outputs, interest):
    """The error labels (outputs, coordinates of interest, then every tray y and phi) and the
    Fig. 10 groups' weights G [4 x labels] (each row 1/|group| on its members)."""
    labels = tuple(dict.fromkeys(list(outputs) + list(interest)))
    tray_y = [lab for lab in labels_all if lab.startswith("y")]
    tray_phi = [lab for lab in labels_all if lab.startswith("phi")]
    labels += tuple(lab for lab in tray_y + tray_phi if lab not in labels)
    col = {lab: j for j, lab in enumerate(labels)}
    yni = [lab for lab in tray_y if lab not in outputs]
    groups = {"e_eta": list(outputs), "e_yni": yni, "e_phi": tray_phi, "e_yt": tray_y}
    G = np.zeros((len(groups), len(labels)))
    for g, members in enumerate(groups.values()):
        G[g, [col[lab] for lab in members]] = 1.0 / max(len(members), 1)
    return labels, tuple(groups), G


def _column_max(X: np.ndarray) -> np.ndarray:
    """max over axis 1 of X [S x K x p], the samples taken in blocks so that every reduction
    runs over long contiguous rows (a maximum does not depend on the order)."""
    S, K, p = X.shape
    if K == 0:
        return np.zeros((S, p))
    B = 64
    Kb = K // B * B
    parts = [X[:, Kb:].max(axis=1)] if Kb < K else []
    if Kb:
        parts.append(X[:, :Kb].reshape(S, Kb // B, B * p).max(axis=1).reshape(S, B, p).max(axis=1))
    return np.maximum.reduce(parts) if len(parts) > 1 else parts[0]


def _scale_columns(E: np.ndarray, scale: np.ndarray) -> None:
    """E[..., j] *= scale[j] in place (E C-contiguous), over rows of 64 samples' columns so
    that every multiplication runs over a long contiguous row."""
    flat = E.reshape(-1)
    p = scale.size
    B = 64 * p
    n = flat.size // B * B
    flat[:n].reshape(-1, B).__imul__(np.tile(scale, 64))
    flat[n:].reshape(-1, p).__imul__(scale)


def desired_matrix(desired, labels) -> np.ndarray:
    """The desired motions of ``labels`` as the columns of one array [len(t) x labels]."""
    return np.column_stack([np.asarray(desired[lab], float) for lab in labels])


CHUNK = 8192  # samples evaluated together: the chunk's work arrays stay in the cache


def _error_figures(Z, z_labels, labels, desired, G, t, period, keep=True, in_units=False):
    """The errors and their figures of S runs at once, the samples in chunks of ``CHUNK``.

    Z [S x len(t) x len(z_labels)]; ``desired`` a mapping or ``desired_matrix(.., labels)``.
    Returns E [S x len(t) x labels] (e = desired - z, in deg for rotations; None unless
    ``keep``), its mean square and maximum per coordinate, the histories H [S x len(t) x 4]
    (Fig. 10; None unless ``keep``), their maxima, the run RMS of e_eta and the maxima over the
    last period (None without one).  The sums over the samples are BLAS products with a vector
    of ones, chunk by chunk.  ``in_units``: Z and ``desired`` already in the figures' units
    (``unit_factors``), the errors taken as they are.
    """
    idx = {lab: i for i, lab in enumerate(z_labels)}
    S, n_t = Z.shape[0], Z.shape[1]
    p, g = len(labels), G.shape[0]
    D = desired if isinstance(desired, np.ndarray) else desired_matrix(desired, labels)
    cols = [idx[lab] for lab in labels]
    Zc = Z if cols == list(range(Z.shape[2])) else Z[:, :, cols]
    scale = unit_factors(labels)
    rotations = not in_units and bool((scale != 1.0).any())
    t = np.asarray(t)
    first = None
    if period is not None and n_t and t[-1] - t[0] >= period:
        first = int(np.searchsorted(t, t[-1] - period + 1e-12, side="left"))
    E_all = np.empty((S, n_t, p)) if keep else None
    H_all = np.empty((S, n_t, g)) if keep else None
    sq = np.zeros((S, p))
    mx = np.zeros((S, p))
    hmax = np.zeros((S, g))
    h0sq = np.zeros(S)
    lmax = None if first is None else np.zeros((S, g))
    for a in range(0, n_t, CHUNK):
        b = min(n_t, a + CHUNK)
        E = D[a:b] - Zc[:, a:b]
        if rotations:  # rotations in degrees (others times 1)
            _scale_columns(E, scale)
        E2 = E * E
        ones = np.ones(b - a)
        sq += ones @ E2
        np.maximum(mx, _column_max(np.abs(E)), out=mx)
        H2 = E2 @ G.T  # each group's mean square at every instant, one product
        # the maxima taken on the mean squares (the root is monotonic: the same maxima)
        np.maximum(hmax, _column_max(H2), out=hmax)
        h0 = H2[:, :, :1]  # each run's sum the same BLAS call, however many runs
        h0sq += (ones @ h0)[:, 0]
        if first is not None and b > first:
            np.maximum(lmax, _column_max(H2[:, max(first - a, 0) :]), out=lmax)
        if keep:
            E_all[:, a:b] = E
            np.sqrt(H2, out=H_all[:, a:b])
    ms = sq / max(n_t, 1)
    rms_eta = np.sqrt(h0sq / max(n_t, 1))
    hmax = np.sqrt(hmax)
    lmax = None if lmax is None else np.sqrt(lmax)
    return E_all, ms, mx, H_all, hmax, rms_eta, lmax


def _summary(groups, hmax, rms_eta, lmax) -> dict:
    summary = {f"max_{k}": float(v) for k, v in zip(groups, hmax, strict=True)}
    summary["rms_e_eta"] = float(rms_eta)
    if lmax is not None:
        summary.update({f"last_max_{k}": float(v) for k, v in zip(groups, lmax, strict=True)})
    return summary


def tracking_metrics(
    t,
    z,
    labels_all,
    desired,
    outputs,
    interest,
    f,
    force_names,
    period: float | None = None,
    series: bool = True,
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
    series : bool
        Keep the error series and the histories (False: the figures alone, the same values).

    Returns
    -------
    Metrics
        Per coordinate the error RMS and MAX (rotations in deg), the histories e_eta, e_yni,
        e_phi, e_yt and their maxima (Table 2), ``rms_e_eta``, the forces' RMS and MAX and their
        average RMS.
    """
    labels, groups, G = _layout(labels_all, outputs, interest)
    E, ms, mx, H, hmax, rms_eta, lmax = _error_figures(
        np.asarray(z)[None], labels_all, labels, desired, G, t, period, keep=series
    )
    errors = {
        lab: {"rms": float(np.sqrt(ms[0, j])), "max": float(mx[0, j])}
        for j, lab in enumerate(labels)
    }
    histories = dict(zip(groups, np.ascontiguousarray(H[0].T), strict=True)) if series else None
    summary = _summary(groups, hmax[0], rms_eta[0], None if lmax is None else lmax[0])
    fT = np.array(np.asarray(f, float).T, order="C")  # one force a row: contiguous reductions
    frms = np.sqrt(np.mean(fT * fT, axis=1))
    fmax = np.maximum(fT.max(axis=1, initial=0.0), -fT.min(axis=1, initial=0.0))
    forces = {n: {"rms": float(frms[i]), "max": float(fmax[i])} for i, n in enumerate(force_names)}
    avg = float(np.mean([v["rms"] for v in forces.values()]))
    return Metrics(
        t=np.asarray(t),
        labels=labels,
        error_series=E[0] if series else None,
        errors=errors,
        histories=histories,
        summary=summary,
        forces=forces,
        average_force_rms=avg,
    )


def error_labels(labels_all, outputs, interest) -> tuple[str, ...]:
    """The coordinates whose errors the metrics take, in their order (the outputs, the
    coordinates of interest, then every other tray y and phi of ``labels_all``)."""
    return _layout(labels_all, outputs, interest)[0]


def tracking_figures_many(
    t,
    Z,
    z_labels,
    desired,
    outputs,
    interest,
    period: float | None = None,
    labels_all=None,
    in_units: bool = False,
) -> list[tuple[dict, dict]]:
    """The error figures of :func:`tracking_metrics` for S runs on one grid at once.

    Parameters
    ----------
    t : ndarray
        The runs' time grid [s].
    Z : ndarray
        [S x len(t) x len(z_labels)] the simulated motions (Eq. 1), e.g. the perturbed plants
        of a robustness study driven by the same forces.
    z_labels : sequence of str
        The labels of Z's columns; every tray y and phi among them.  In the order of
        ``error_labels`` the columns are taken as they are.
    desired : mapping or ndarray
        As in :func:`tracking_metrics`, or ``desired_matrix(desired, error_labels(...))``.
    outputs, interest, period
        As in :func:`tracking_metrics`.
    labels_all : sequence of str, optional
        The system's labels in its order (``z_labels`` by default), the order of the tray
        coordinates' errors.
    in_units : bool
        Z and ``desired`` are already in the figures' units (rotations in deg,
        ``unit_factors``): the same figures to round-off, one pass fewer.

    Returns
    -------
    list of (errors, summary)
        Per run, ``Metrics.errors`` and ``Metrics.summary`` as ``tracking_metrics`` gives them
        for that run alone (to the bit).
    """
    labels, groups, G = _layout(z_labels if labels_all is None else labels_all, outputs, interest)
    _, ms, mx, _, hmax, rms_eta, lmax = _error_figures(
        np.asarray(Z), z_labels, labels, desired, G, t, period, keep=False, in_units=in_units
    )
    rms = np.sqrt(ms)
    out = []
    for s in range(len(rms)):
        errors = {
            lab: {"rms": float(rms[s, j]), "max": float(mx[s, j])} for j, lab in enumerate(labels)
        }
        out.append(
            (errors, _summary(groups, hmax[s], rms_eta[s], None if lmax is None else lmax[s]))
        )
    return out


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
