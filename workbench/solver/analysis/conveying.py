"""What the parts do: a point part on the tray surface at each node (conveying speed).

The paper's aim is uniform conveying along the tray; this module turns a computed tray motion
into what a feeder engineer judges a drive by: how fast the parts travel, whether they hop,
and whether they travel at the same speed all along the tray.

Model
-----
At each node of interest a point part of mass m sits on the tray surface and is driven by
that node's motion: the axially rigid tray's horizontal coordinate x_t, the node's vertical
displacement y_i and its rotation phi_i (the local slope).  The feeder frame is inclined by
the track inclination beta (positive uphill in the conveying direction); x is taken along the
conveying direction (``direction`` d = +1 or -1 mirrors x_t and phi_i).  With the surface
tangent t = (cos phi, sin phi) and normal n = (-sin phi, cos phi), the tray point's
acceleration a = (d x_t'', y_i'') and gravity g = (-g sin beta, -g cos beta) in that frame,
the part's motion relative to the surface point, u along t and w along n (w >= 0), obeys

    m w'' = N - m P,        P = a.n - g.n = a_n + g cos(beta + phi)
    m u'' = F - m Q,        Q = a.t - g.t = a_t + g sin(beta + phi)

(the slope rotates slowly, phi' u' << P: the frame's rotation terms are dropped).  P is the
normal load per unit mass the surface must carry for the part to follow it, Q the tangential
force per unit mass that keeps it stuck.  Coulomb friction with static and kinetic
coefficients mu_s >= mu_k gives four phases:

* stuck (u' = 0, w = 0): N = m P, F = m Q, while P >= 0 and |Q| <= mu_s P;
* sliding forward (u' > 0):  u'' = -mu_k P - Q;
* sliding back (u' < 0):     u'' = +mu_k P - Q;
* flight (the normal force would go negative, P < 0):  u'' = -Q,  w'' = -P.

A slip ends when u' reaches 0 (stuck if the cone holds there, else sliding the other way);
a flight ends when w returns to 0 (landing): the normal relative velocity w' becomes
-e w' (restitution e, 0 by default: the part stays on the tray), a normal impulse
m (1 + e) |w'|.  With ``impact_friction`` (the default) the impact's Coulomb impulse acts on
the tangential relative velocity too: u' loses at most mu_k (1 + e) |w'| (it stops if that
is enough), as in a frictional (Newton-Coulomb) impact; without it u' is kept.  A rebound
slower than ``velocity_tolerance`` ends the bouncing.  (Friction at the landings matters:
a part that is nearly always in flight meets friction only there.)

Numerics
--------
The tray motion is known at the simulation's samples; P and Q are interpolated linearly
between them (the dense interpolant: on a step h the interpolation error is about
h^2 omega^2 / 8 relative, 5e-6 for the 105 Hz harmonic at h = 10 us).  Within one phase the
relative acceleration is then linear on every sample interval, so velocity and displacement
are integrated exactly (quadratic and cubic pieces, summed over the samples).  Phase changes
are detected at the samples and located between them exactly for the linear conditions
(P = 0, |Q| = mu_s P) and by root finding (Brent's method, as ``scipy.optimize.brentq``, to
``event_tolerance`` [s]) for u' = 0 and w = 0: no fixed step smears them.  The part's run is
compiled (``conveying_kernel``, numba; compiled once, then loaded from numba's cache).

Outputs (over the steady periods, the last ``steady_periods`` reference periods of the run):
the mean conveying speed (relative displacement along the conveying direction over the
window divided by its length [m/s]), the share of each phase (shares sum to 1), the largest
flight height [m] (at the samples), the first lift-off time [s]; for the tray the speed's
spread from node to node (max - min [m/s], and relative to the mean speed's magnitude); and
per node the throw number Gamma = max over the window of -a_n / (g cos(beta + phi)), the
tray's downward normal acceleration over the normal share of gravity (the classical
A w^2 sin(alpha) / (g cos beta) of a harmonic throw): P < 0, flight, happens exactly where
that ratio exceeds 1, so a part lifts off iff Gamma > 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "PHASES",
    "ConveyingResult",
    "NodeConveying",
    "PartMotion",
    "conveying",
    "conveying_of_run",
    "part_motion",
    "surface_loads",
    "throw_direction",
    "tray_accelerations",
]

STUCK, FORWARD, BACKWARD, FLIGHT = 0, 1, 2, 3
PHASES = ("stuck", "forward", "backward", "flight")


@dataclass(frozen=True)
class PartMotion:
    """One part's motion relative to the tray surface.

    ``t`` [s] the samples; ``u`` [m] the displacement along the conveying direction, ``v``
    [m/s] its rate, ``w`` [m] the height above the surface, all at the samples;
    ``segment_start`` [s] and ``segment_phase`` (indices into ``PHASES``) the phase segments
    in order (each lasts until the next one starts, the last one until ``t[-1]``).
    """

    t: np.ndarray
    u: np.ndarray
    v: np.ndarray
    w: np.ndarray
    segment_start: np.ndarray
    segment_phase: np.ndarray

    def shares(self, t0: float, t1: float) -> np.ndarray:
        """Share of a time window spent in each phase.

        Parameters
        ----------
        t0, t1 : float
            The window [s].

        Returns
        -------
        ndarray, shape (4,)
            Shares in ``PHASES`` order (stuck, forward, backward, flight); sum 1.
        """
        ends = np.append(self.segment_start[1:], self.t[-1])
        d = np.clip(np.minimum(ends, t1) - np.maximum(self.segment_start, t0), 0.0, None)
        out = np.bincount(self.segment_phase, weights=d, minlength=len(PHASES)).astype(float)
        total = out.sum()
        return out / total if total > 0 else np.array([1.0, 0.0, 0.0, 0.0])

    @property
    def first_flight(self) -> float | None:
        """Time [s] of the first lift-off, None if the part never flies."""
        i = np.flatnonzero(self.segment_phase == FLIGHT)
        return float(self.segment_start[i[0]]) if i.size else None


@dataclass(frozen=True)
class NodeConveying:
    """A node's part over the steady window: ``speed`` [m/s] (mean, along the conveying
    direction, relative to the tray), ``shares`` (phase -> share of the window),
    ``max_flight_height`` [m], ``first_flight`` [s] (None: no flight in the run),
    ``period_speeds`` [m/s] the mean speed in each period of the window (equal when the
    part's motion is periodic: how steady the figure is), ``throw_number`` Gamma (module
    docstring: above 1 the part lifts off)."""

    node: int
    speed: float
    shares: dict
    max_flight_height: float
    first_flight: float | None
    period_speeds: tuple = ()
    throw_number: float = float("nan")


@dataclass(frozen=True)
class ConveyingResult:
    """The parts on the tray of one run.

    ``nodes`` per node (``NodeConveying``); ``window`` [s] the steady window the figures
    are taken over; ``direction`` +1 or -1, the conveying direction along x_t; ``mean_speed``
    [m/s] the mean over the nodes; ``spread`` [m/s] max - min of the nodes' speeds and
    ``relative_spread`` that over |mean_speed| (None when the parts do not move);
    ``parts`` the parts' motions (``PartMotion``); ``seconds`` the computing time.
    """

    nodes: tuple[NodeConveying, ...]
    window: tuple[float, float]
    direction: int
    settings: object
    parts: tuple[PartMotion, ...] = field(repr=False)
    seconds: float = 0.0

    @property
    def speeds(self) -> np.ndarray:
        return np.array([n.speed for n in self.nodes])

    @property
    def mean_speed(self) -> float:
        return float(np.mean(self.speeds))

    @property
    def spread(self) -> float:
        s = self.speeds
        return float(s.max() - s.min())

    @property
    def relative_spread(self) -> float | None:
        m = abs(self.mean_speed)
        return self.spread / m if m > 0 else None

    def as_dict(self) -> dict:
        """The JSON ``conveying`` document (m/s, m, s; shares as fractions)."""
        st = self.settings
        return {
            "direction": "+x" if self.direction > 0 else "-x",
            "mu_s": st.mu_s,
            "mu_k": st.mu_k,
            "inclination_deg": st.inclination_deg,
            "restitution": st.restitution,
            "impact_friction": st.impact_friction,
            "steady_periods": st.steady_periods,
            "window_s": [float(self.window[0]), float(self.window[1])],
            "nodes": {
                f"node{n.node}": {
                    "speed": n.speed,
                    "shares": dict(n.shares),
                    "max_flight_height": n.max_flight_height,
                    "first_flight_s": n.first_flight,
                    "period_speeds": list(n.period_speeds),
                    "throw_number": n.throw_number,
                }
                for n in self.nodes
            },
            "mean_speed": self.mean_speed,
            "min_speed": float(self.speeds.min()),
            "max_speed": float(self.speeds.max()),
            "spread": self.spread,
            "relative_spread": self.relative_spread,
            "max_flight_height": float(max(n.max_flight_height for n in self.nodes)),
        }


# ---------------------------------------------------------------------- loads
def surface_loads(
    a_x, a_y, phi, *, direction: int = 1, inclination_deg: float = 0.0, gravity: float = 9.80665
):
    """Normal load P and tangential demand Q per unit mass at the samples (module docstring).

    P = a_n + g cos(beta + phi), Q = a_t + g sin(beta + phi), with the tray point's
    acceleration resolved on the surface's normal and tangent (the paper has no equation for
    the parts: this is the contact model the conveying figures rest on).

    Parameters
    ----------
    a_x : array_like
        The tray's horizontal acceleration x_t'' [m/s^2] (Eq. 1's z'').
    a_y : array_like
        The node's vertical acceleration y_i'' [m/s^2].
    phi : array_like
        The node's rotation phi_i [rad] (the local slope).
    direction : int, optional
        +1 or -1: the conveying direction along x (mirrors x_t and phi).
    inclination_deg : float, optional
        Track inclination beta [deg], positive uphill in the conveying direction.
    gravity : float, optional
        g [m/s^2].

    Returns
    -------
    P, Q : ndarray
        Normal load and tangential demand per unit mass [m/s^2], shape of ``a_x``.
    """
    d = 1.0 if direction >= 0 else -1.0
    ax = d * np.asarray(a_x, float)
    ay = np.asarray(a_y, float)
    ph = d * np.asarray(phi, float)
    c, s = np.cos(ph), np.sin(ph)
    beta = math.radians(inclination_deg)
    a_t = ax * c + ay * s
    a_n = -ax * s + ay * c
    # a level track: beta + phi is phi itself, its cosine and sine those above
    cb, sb = (c, s) if beta == 0.0 else (np.cos(beta + ph), np.sin(beta + ph))
    return a_n + gravity * cb, a_t + gravity * sb


# ------------------------------------------------------------- one part's run
def part_motion(
    t,
    P,
    Q,
    *,
    mu_s: float,
    mu_k: float,
    restitution: float = 0.0,
    event_tolerance: float = 1e-8,
    velocity_tolerance: float = 1e-6,
    impact_friction: bool = True,
    chunk: int = 256,
) -> PartMotion:
    """Integrate one part from rest relative to the tray, phase by phase (module docstring).

    Parameters
    ----------
    t : array_like, shape (T,)
        Increasing sample times [s], T >= 2.
    P, Q : array_like, shape (T,)
        Normal load and tangential demand per unit mass [m/s^2] (:func:`surface_loads`),
        linear between the samples.
    mu_s, mu_k : float
        Static and kinetic Coulomb coefficients (mu_s >= mu_k).
    restitution : float, optional
        e: a landing's normal relative velocity becomes -e times itself.
    event_tolerance : float, optional
        Root-finding tolerance [s] of the events located between samples.
    velocity_tolerance : float, optional
        Rebounds and slip velocities below this [m/s] end.
    impact_friction : bool, optional
        Apply the landing's Coulomb impulse to the tangential velocity too.
    chunk : int, optional
        Samples advanced together after an event (doubling up to 4096 while none occurs);
        the sums over the samples are grouped by these chunks.

    Returns
    -------
    PartMotion
        u, u', w at the samples and the phase segments.  The part starts at rest on the
        surface.

    Raises
    ------
    ValueError
        ``t``, ``P``, ``Q`` not 1-D of one length >= 2, or ``t`` not increasing.
    """
    t = np.asarray(t, float)
    P = np.asarray(P, float)
    Q = np.asarray(Q, float)
    n = t.size
    if n < 2 or P.shape != (n,) or Q.shape != (n,):
        raise ValueError(
            "part_motion: t, P and Q must be 1-D arrays of the same length (at least 2)"
        )
    h = np.diff(t)
    if not np.all(h > 0):
        raise ValueError("part_motion: t must increase")
    from .conveying_kernel import part_motion_kernel

    u, v, w, seg_t, seg_p = part_motion_kernel(
        np.ascontiguousarray(t),
        np.ascontiguousarray(P),
        np.ascontiguousarray(Q),
        float(mu_s),
        float(mu_k),
        float(restitution),
        float(event_tolerance),
        float(velocity_tolerance),
        bool(impact_friction),
        int(chunk),
    )
    return PartMotion(t=t, u=u, v=v, w=w, segment_start=seg_t, segment_phase=seg_p.astype(int))


# ----------------------------------------------------------------- the tray
def conveying(
    t, a_x, a_y, phi, period: float, settings, *, nodes=None, direction: int = 1
) -> ConveyingResult:
    """The parts at the tray nodes over a run (module docstring).

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times [s].
    a_x : array_like, shape (T,)
        The tray's horizontal acceleration x_t'' [m/s^2].
    a_y : array_like, shape (T, n)
        The nodes' vertical accelerations y_i'' [m/s^2].
    phi : array_like, shape (T, n)
        The nodes' rotations phi_i [rad].
    period : float
        T_F [s] of the reference.
    settings : ConveyingSettings
        Friction, inclination, restitution, tolerances, ``steady_periods``.
    nodes : sequence of int, optional
        The node numbers of the columns (default 1..n).
    direction : int, optional
        +1 or -1, the conveying direction along x.

    Returns
    -------
    ConveyingResult
        Per node the mean speed [m/s], phase shares, largest hop [m], first lift-off [s] and
        per-period speeds and throw number over the last ``settings.steady_periods`` periods
        (fewer if the run is shorter); the speed's spread along the tray.

    Raises
    ------
    ValueError
        Shapes that do not match ``t``.
    """
    import time

    t0 = time.perf_counter()
    t = np.asarray(t, float)
    a_y = np.atleast_2d(np.asarray(a_y, float).T).T
    phi = np.atleast_2d(np.asarray(phi, float).T).T
    if a_y.shape[0] != t.size or phi.shape != a_y.shape or np.shape(a_x) != t.shape:
        raise ValueError("conveying: a_x [len(t)], a_y and phi [len(t) x nodes] must match t")
    nodes = tuple(range(1, a_y.shape[1] + 1)) if nodes is None else tuple(nodes)
    # the last steady_periods periods; a shorter run: its whole periods, or all of it
    periods = min(settings.steady_periods, math.floor((t[-1] - t[0]) / period + 1e-9))
    window = periods * period if periods >= 1 else t[-1] - t[0]
    i0 = int(np.argmin(np.abs(t - (t[-1] - window))))
    ta, tb = float(t[i0]), float(t[-1])
    cuts = (
        [int(np.argmin(np.abs(t - (tb - k * period)))) for k in range(max(periods, 1), -1, -1)]
        if periods >= 1
        else [i0, t.size - 1]
    )
    parts, out = [], []
    # every node's loads at once, one node a row
    PP, QQ = surface_loads(
        np.asarray(a_x, float),
        np.ascontiguousarray(a_y.T),
        np.ascontiguousarray(phi.T),
        direction=direction,
        inclination_deg=settings.inclination_deg,
        gravity=settings.gravity,
    )
    # the normal share of gravity g cos(beta + phi) at each node (direction d mirrors phi)
    d = 1.0 if direction >= 0 else -1.0
    g_n = settings.gravity * np.cos(math.radians(settings.inclination_deg) + d * phi.T)
    for j, node in enumerate(nodes):
        pm = part_motion(
            t,
            PP[j],
            QQ[j],
            mu_s=settings.mu_s,
            mu_k=settings.mu_k,
            restitution=settings.restitution,
            event_tolerance=settings.event_tolerance,
            velocity_tolerance=settings.velocity_tolerance,
            impact_friction=settings.impact_friction,
        )
        parts.append(pm)
        sh = pm.shares(ta, tb)
        out.append(
            NodeConveying(
                node=int(node),
                speed=float((pm.u[-1] - pm.u[i0]) / (tb - ta)),
                shares={p: float(x) for p, x in zip(PHASES, sh, strict=True)},
                max_flight_height=float(pm.w[i0:].max()),
                first_flight=pm.first_flight,
                period_speeds=tuple(
                    float((pm.u[b] - pm.u[a]) / (t[b] - t[a]))
                    for a, b in zip(cuts[:-1], cuts[1:], strict=False)
                ),
                # -a_n / g_n = (g_n - P) / g_n: above 1 exactly where P < 0 (flight)
                throw_number=float(np.max(1.0 - PP[j, i0:] / g_n[j, i0:])),
            )
        )
    return ConveyingResult(
        nodes=tuple(out),
        window=(ta, tb),
        direction=1 if direction >= 0 else -1,
        settings=settings,
        parts=tuple(parts),
        seconds=time.perf_counter() - t0,
    )


def tray_accelerations(system, z, zdot, f, rows=None) -> np.ndarray:
    """Accelerations of Eq. 1 at the samples: z'' = M^-1 (B f - C z' - K z).

    Parameters
    ----------
    system : MechanicalSystem
        M, C, K, B of Eq. 1.
    z, zdot : array_like, shape (T, N)
        Positions and velocities at the samples.
    f : array_like, shape (T, N_A)
        Forces [N] at the samples.
    rows : sequence of str, optional
        Only these coordinates' accelerations (all by default).

    Returns
    -------
    ndarray, shape (T, N) or (T, len(rows))
        z'' [m/s^2, rad/s^2].
    """
    rows = slice(None) if rows is None else [system.index(lab) for lab in rows]
    # M^-1 [B, C, K] once, then three products over the samples (no solve per sample)
    n, m = system.n, system.n_inputs
    inv = np.linalg.solve(system.M, np.hstack([system.B, system.C, system.K]))[rows]
    out = np.asarray(f, float) @ inv[:, :m].T
    out -= np.asarray(zdot, float) @ inv[:, m : m + n].T
    out -= np.asarray(z, float) @ inv[:, m + n :].T
    return out


def throw_direction(design) -> int:
    """The conveying direction the throw gives: the horizontal sense of the desired tray
    motion when the tray rises.

    Parameters
    ----------
    design : FeederDesign
        Its ``reference`` gains of x_t and of the nodes' y.

    Returns
    -------
    int
        +1 (towards +x) or -1 (towards -x).
    """
    gx = design.reference.gain("xt")
    gy = sum(design.reference.gain(f"y{i}") for i in range(1, design.beam.nodes + 1))
    return -1 if gx * gy < 0 else 1


def conveying_of_run(res) -> ConveyingResult | None:
    """The conveying figures of a simulated run.

    Parameters
    ----------
    res : SolveResult
        A solve with its system, inversion (forces, Eq. 10) and verification simulation
        (Eq. 1); the design's ``[conveying]`` settings choose nodes and direction.

    Returns
    -------
    ConveyingResult or None
        None when ``conveying.enabled`` is off or the run has no simulation.
    """
    design = res.design
    st = design.conveying
    if not st.enabled or res.simulation is None or res.inversion is None or res.system is None:
        return None
    sim, system = res.simulation, res.system
    nodes = st.nodes or tuple(range(1, design.beam.nodes + 1))
    zdd = tray_accelerations(
        system, sim.z, sim.zdot, res.inversion.f, ["xt"] + [f"y{n}" for n in nodes]
    )
    ip = [system.index(f"phi{n}") for n in nodes]
    d = {"throw": throw_direction(design), "+x": 1, "-x": -1}[st.direction]
    return conveying(
        sim.t,
        zdd[:, 0],
        zdd[:, 1:],
        sim.z[:, ip],
        1.0 / design.reference.frequency_hz,
        st,
        nodes=nodes,
        direction=d,
    )
