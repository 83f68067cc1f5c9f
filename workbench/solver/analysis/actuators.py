"""Each actuator's duty in a run: stroke, peak force and mean power, against its ratings.

The force f_i enters Eq. 1 through column b_i of B (Eq. 24: sin theta_f in the y row of its
node, cos theta_f in the x_t row and 1 in its own s_i row, or the s_i row alone when it
acts between tray and actuator mass), so the power it delivers is f_i(t) b_i^T z'(t) and
over a steady period the actuators' mean powers add up to what the damping C dissipates.

Per actuator: the stroke max |s_i(t)| and the peak force max |f_i(t)| over the whole run (a
rating holds from the start), the mean power over the last full reference period (the
running feeder), and each figure's share of its rating (``Actuator.max_force``,
``max_stroke``; None when the model file rates none).  An actuator without a force rating of
its own is rated at the model's force bound (``yardsticks.force_bound``), the actuators' force
limit the least-squares yardstick is held to; the stroke has no such default.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ActuatorDuty", "actuator_duty", "actuator_duty_of_run"]


@dataclass(frozen=True)
class ActuatorDuty:
    """One actuator's figures: ``stroke`` [m], ``peak_force`` [N], ``mean_power`` [W] (last
    period), its ratings [m, N] (None: not rated) and the shares of them."""

    name: str
    stroke: float
    peak_force: float
    mean_power: float
    max_stroke: float | None = None
    max_force: float | None = None
    force_rated_by: str | None = None  # "actuator", "force bound" or None (not rated)

    @property
    def stroke_share(self) -> float | None:
        return None if self.max_stroke is None else self.stroke / self.max_stroke

    @property
    def force_share(self) -> float | None:
        return None if self.max_force is None else self.peak_force / self.max_force

    def as_dict(self) -> dict:
        """The JSON ``actuators.<f>`` entry (m, N, W; shares as fractions)."""
        return {
            "actuator": self.name,
            "stroke": self.stroke,
            "max_stroke": self.max_stroke,
            "stroke_share": self.stroke_share,
            "peak_force": self.peak_force,
            "max_force": self.max_force,
            "force_rated_by": self.force_rated_by,
            "force_share": self.force_share,
            "mean_power": self.mean_power,
        }


def actuator_duty(
    t, z, zdot, f, B, stroke_rows, period: float, actuators=(), force_bound=None
) -> list:
    """The duty of each force column of ``f`` (module docstring).

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times [s].
    z, zdot : array_like, shape (T, N)
        Positions and velocities (Eq. 1's z, z').
    f : array_like, shape (T, N_A)
        Forces [N] at the samples.
    B : array_like, shape (N, N_A)
        The input matrix of Eq. 1 (Eq. 24).
    stroke_rows : sequence of int
        Per actuator, the index of its s_i in z.
    period : float
        T_F [s]: the mean power is taken over the last full period (all of a shorter run).
    actuators : sequence of Actuator, optional
        Their names and ratings (``max_force``, ``max_stroke``), in the columns' order.
    force_bound : float, optional
        The force rating [N] of an actuator that has none of its own.

    Returns
    -------
    list of ActuatorDuty
        One per force column.

    Examples
    --------
    A stroke s = A sin(wt) driven by f = F sin(wt + phi) through the s row alone delivers a
    mean power F A w sin(phi) / 2:

    >>> import numpy as np
    >>> w, A, F, phi = 2 * np.pi * 10.0, 2e-3, 100.0, 0.5
    >>> t = np.linspace(0.0, 0.5, 50001)
    >>> z = (A * np.sin(w * t))[:, None]
    >>> zd = (A * w * np.cos(w * t))[:, None]
    >>> f = (F * np.sin(w * t + phi))[:, None]
    >>> (d,) = actuator_duty(t, z, zd, f, np.ones((1, 1)), [0], 0.1)
    >>> hand = float(F * A * w * np.sin(phi) / 2)
    >>> round(d.stroke, 6), round(d.peak_force, 3), round(d.mean_power / hand, 4)
    (0.002, 100.0, 1.0)
    """
    t = np.asarray(t, float)
    z, zdot, f, B = (np.asarray(x, float) for x in (z, zdot, f, B))
    if f.ndim != 2 or f.shape[0] != t.size or z.shape != zdot.shape or z.shape[0] != t.size:
        raise ValueError("actuator_duty: t [T], z and zdot [T x N], f [T x N_A] must match")
    if B.shape != (z.shape[1], f.shape[1]) or len(stroke_rows) != f.shape[1]:
        raise ValueError("actuator_duty: B must be N x N_A and one stroke row per force")
    # the last full period: the samples with t >= t_end - T_F (all of a shorter run)
    i0 = int(np.searchsorted(t, t[-1] - period - 1e-12 * max(period, 1.0)))
    i0 = 0 if t[-1] - t[0] < period else i0
    power = f * (zdot @ B)  # each force times the velocity it acts along, b_i^T z'
    tw = t[i0:]
    span = tw[-1] - tw[0]
    mean = (
        np.trapezoid(power[i0:], tw, axis=0) / span if span > 0 else power[-1]
    )  # the trapezoid rule on the simulation's own samples
    out = []
    for i, row in enumerate(stroke_rows):
        a = actuators[i] if i < len(actuators) else None
        own = getattr(a, "max_force", None)
        max_force = own if own is not None else force_bound
        out.append(
            ActuatorDuty(
                name=getattr(a, "name", f"f{i + 1}"),
                stroke=float(np.max(np.abs(z[:, row]))),
                peak_force=float(np.max(np.abs(f[:, i]))),
                mean_power=float(mean[i]),
                max_stroke=getattr(a, "max_stroke", None),
                max_force=max_force,
                force_rated_by=(
                    "actuator" if own is not None else None if max_force is None else "force bound"
                ),
            )
        )
    return out


def actuator_duty_of_run(res) -> list:
    """The duty of each actuator of a simulated run (its verification simulation, Eq. 1, and
    the forces of Eq. 10); [] for a run without a simulation."""
    if res.simulation is None or res.inversion is None or res.system is None:
        return []
    sim, system, design = res.simulation, res.system, res.design
    rows = [system.index(f"s{i + 1}") for i in range(len(design.actuators))]
    return actuator_duty(
        sim.t,
        sim.z,
        sim.zdot,
        res.inversion.f,
        system.B,
        rows,
        1.0 / design.reference.frequency_hz,
        design.actuators,
        design.yardsticks.force_bound,
    )
