"""Reference motion eta_des(t) and its harmonics (SPEC §2, Eq. 11, Fig. 3).

Every desired coordinate moves as ``gain * h(t)`` where the shape h goes 0 -> 1 -> 0 once
per period T_F and starts from rest at t = 0 (h = 0 for t < 0):

* ``rise-drop``: a quintic rise 10u^3 - 15u^4 + 6u^5 over rise_fraction*T_F, then the
  mirrored quintic drop over the rest of the period; h, h' and h'' are analytic.
* ``sine``: h = (1 - cos w t) / 2.
* ``samples``: one period of user samples, evaluated and differentiated as its Fourier
  series (spectral differentiation).

Harmonics follow Eq. (11): h(t) = A_0 + sum_k A_k cos(k w t + phi_k).

The static part (SPEC §2).  h has a mean A_0 (1/2 for rise-drop and sine).  With
``static = "free"`` the commanded motion is the zero-mean p(t) = h(t) - A_0, otherwise
p = h.  With ``soft_start_periods`` N_s > 0 it is multiplied by the envelope
w(t) = q(t / (N_s T_F)) (q the quintic above, clipped to [0, 1]), so the shape the chain
sees is

    h_cmd(t) = w(t) p(t),   h_cmd' = w' p + w p',   h_cmd'' = w'' p + 2 w' p' + w p''

(all analytic, zero for t < 0).  The harmonics (Eq. 11) and every steady-state figure
describe the periodic motion p that h_cmd settles on once w = 1: its order-0 coefficient
is A_0 when the static part is imposed and 0 when it is free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .schema import DesignError
from .settings import ReferenceSettings

__all__ = ["Harmonics", "Reference", "Sampled"]

_FFT_POINTS = 8192


def _quintic(u):
    u2 = u * u
    return (
        u2 * u * (10.0 - 15.0 * u + 6.0 * u2),
        30.0 * u2 * (1.0 - 2.0 * u + u2),
        60.0 * u * (1.0 - 3.0 * u + 2.0 * u2),
    )


@dataclass(frozen=True)
class Harmonics:
    """Harmonic content of a set of desired signals (Eq. 11).

    ``orders`` [k], ``hz`` = k f_F, and per signal j and harmonic k the real form of
    Eq. (11): ``amplitude`` A_{j,k} >= 0 [m or rad] and ``phase`` phi_{j,k} [rad], so that
    signal_j(t) ~ A_{j,0} + sum_k A_{j,k} cos(k w t + phi_{j,k}).
    """

    orders: np.ndarray
    hz: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray
    labels: tuple[str, ...]

    @property
    def phasors(self) -> np.ndarray:
        """Complex amplitudes A e^{j phi}: signal = Re(sum phasor e^{j k w t})."""
        return self.amplitude * np.exp(1j * self.phase)


@dataclass(frozen=True)
class Sampled:
    """One solve's reference, computed once (``Reference.sample``): the desired motion of
    ``labels`` on the run's grid ``t``, ``z`` [len(labels) x len(t)] (rows ``rows[label]``;
    its derivatives are ``gains`` times h' and h''), the commanded shape ``h`` = (h, h', h'')
    there, their ``gains``, the shape's Fourier coefficients ``coefficients`` c_0..c_K, the
    phasors [K + 1 x len(labels)] of orders 0..K (Eq. 11), ``tolerance_harmonics``, the
    harmonics whose
    omitted tail meets the tolerance asked for (``Reference.tolerance_harmonics``), and
    ``shape_samples``, the commanded shape h at the further times asked for (None when none
    were)."""

    labels: tuple[str, ...]
    rows: dict
    t: np.ndarray
    z: np.ndarray
    h: tuple
    gains: np.ndarray
    coefficients: np.ndarray
    phasors: np.ndarray
    tolerance_harmonics: int
    shape_samples: np.ndarray | None = None


class Reference:
    """The desired motion of a design's coordinates (SPEC §2, Eq. 11, Fig. 3).

    Parameters
    ----------
    settings : ReferenceSettings
        The shape (``kind``: rise-drop, sine or samples), ``frequency_hz`` f_F, the desired
        gains of the coordinates, the static part (``static``: imposed or free) and the
        soft start (``soft_start_periods``), and the choice of dominant harmonics.

    Attributes
    ----------
    period : float
        T_F = 1 / f_F [s].
    omega : float
        w_F = 2 pi f_F [rad/s].
    soft_start : float
        The envelope's length N_s T_F [s] (0: no soft start).
    mean_h : float
        A_0, the mean of h over a period.

    Examples
    --------
    >>> import numpy as np
    >>> from workbench.modelfile import load_model
    >>> d = load_model("models/paper-feeder.toml")
    >>> ref = Reference(d.reference)
    >>> round(ref.omega, 2), ref.free_static
    (219.91, True)
    >>> g = ref.gains(["y2", "xt"])  # amplitude 5 mm along the 20 degree throw
    >>> bool(np.allclose(g, [0.005 * np.sin(np.radians(20)), -0.005 * np.cos(np.radians(20))]))
    True
    >>> t = ref.soft_start + np.linspace(0.0, ref.period, 64, endpoint=False)
    >>> h, dh, ddh = ref.shape(t)  # settled: the periodic shape, zero-mean
    >>> bool(np.allclose(h, ref.periodic_shape(t)[0])), bool(abs(h.mean()) < 1e-6)
    (True, True)
    >>> ref.desired(d.outputs, t)[0].shape
    (3, 64)
    """

    def __init__(self, settings: ReferenceSettings):
        self.settings = settings
        self.frequency_hz = float(settings.frequency_hz)
        self.period = 1.0 / self.frequency_hz
        self.omega = 2 * math.pi * self.frequency_hz
        self._series = None
        if settings.kind == "samples":
            self._series = self._samples_series(np.asarray(settings.samples_h, float))
        self.free_static = settings.static == "free"
        self.soft_start = float(settings.soft_start_periods) * self.period  # [s]
        self.mean_h = self._mean_of_h()

    def _mean_of_h(self) -> float:
        """A_0, the mean of h over a period (exact: 1/2 for rise-drop and sine)."""
        if self._series is not None:
            return float(self._series[0].real)
        return 0.5

    @staticmethod
    def _samples_series(h: np.ndarray) -> np.ndarray:
        """Complex Fourier coefficients c_k (k = 0..K) of one period of samples (closing
        sample excluded)."""
        n = len(h)
        c = np.fft.rfft(h) / n
        if n % 2 == 0:
            c = c[:-1]  # drop Nyquist: its derivative is not real
        return c

    # ------------------------------------------------------------------ shape
    def shape(self, t):
        """The commanded shape h_cmd = w p and its first two derivatives (SPEC §2).

        Parameters
        ----------
        t : array_like
            Times [s].

        Returns
        -------
        h, dh, ddh : ndarray, shape of ``t``
            h_cmd [-], h_cmd' [1/s], h_cmd'' [1/s^2]; zero for t < 0 (from rest).
        """
        t = np.asarray(t, dtype=float)
        p, dp, ddp = self.periodic_shape(t)
        if self.soft_start > 0:
            w, dw, ddw = self.envelope(t)
            p, dp, ddp = w * p, dw * p + w * dp, ddw * p + 2.0 * dw * dp + w * ddp
        before = t < 0
        if np.any(before):
            p = np.where(before, 0.0, p)
            dp = np.where(before, 0.0, dp)
            ddp = np.where(before, 0.0, ddp)
        return p, dp, ddp

    def envelope(self, t):
        """The soft-start envelope w(t), 0 -> 1 over ``soft_start`` [s] (a quintic).

        Parameters
        ----------
        t : array_like
            Times [s].

        Returns
        -------
        w, dw, ddw : ndarray, shape of ``t``
            w, w' [1/s], w'' [1/s^2]; w = 1 for t >= 0 without a soft start, 0 for t < 0.
        """
        t = np.asarray(t, dtype=float)
        if self.soft_start <= 0:
            one = np.where(t < 0, 0.0, 1.0)
            return one, np.zeros_like(t), np.zeros_like(t)
        u = np.clip(t / self.soft_start, 0.0, 1.0)
        q, dq, ddq = _quintic(u)
        inside = (t > 0) & (t < self.soft_start)
        return (
            q,
            np.where(inside, dq / self.soft_start, 0.0),
            np.where(inside, ddq / self.soft_start**2, 0.0),
        )

    def periodic_shape(self, t):
        """The steady periodic shape the commanded one settles on (SPEC §2).

        Parameters
        ----------
        t : array_like
            Times [s] (periodic for all t, also t < 0).

        Returns
        -------
        p, dp, ddp : ndarray, shape of ``t``
            p = h - A_0 (static part free) or h (imposed), and p', p''.
        """
        h, dh, ddh = self._h(t)
        if self.free_static:
            h = h - self.mean_h
        return h, dh, ddh

    def _h(self, t):
        """h, h', h'' of SPEC §2 (periodic, for all t)."""
        t = np.asarray(t, dtype=float)
        kind = self.settings.kind
        T = self.period
        if kind == "rise-drop":
            r = self.settings.rise_fraction
            tau = np.mod(t, T) / T
            rise = tau < r
            u = np.where(rise, tau / r, (tau - r) / (1.0 - r))
            q, dq, ddq = _quintic(u)
            s1 = np.where(rise, 1.0 / (r * T), -1.0 / ((1.0 - r) * T))
            h = np.where(rise, q, 1.0 - q)
            dh = dq * s1
            ddh = np.where(rise, ddq / (r * T) ** 2, -ddq / ((1.0 - r) * T) ** 2)
        elif kind == "sine":
            w = self.omega
            h = 0.5 * (1.0 - np.cos(w * t))
            dh = 0.5 * w * np.sin(w * t)
            ddh = 0.5 * w * w * np.cos(w * t)
        else:
            c = self._series
            k = np.arange(len(c))
            ph = np.exp(1j * self.omega * np.multiply.outer(t, k))
            jkw = 1j * k * self.omega
            wts = np.where(k == 0, 1.0, 2.0)
            h = np.real(ph @ (wts * c))
            dh = np.real(ph @ (wts * c * jkw))
            ddh = np.real(ph @ (wts * c * jkw**2))
        return h, dh, ddh

    # -------------------------------------------------------------- coordinates
    def gains(self, labels) -> np.ndarray:
        """Gains of the coordinates: desired z_j(t) = gain_j h_cmd(t).

        Parameters
        ----------
        labels : sequence of str
            Coordinate labels (``"y1"``, ``"phi1"``, ``"xt"``, ...).

        Returns
        -------
        ndarray, shape (len(labels),)
            Gains [m or rad] (0 for a coordinate without desired motion).
        """
        memo = self.__dict__.setdefault("_gains", {})  # asked for the same labels all along
        missing = [lab for lab in labels if lab not in memo]
        if missing:
            memo.update(zip(missing, self.settings.gains(missing), strict=True))
        return np.array([memo[lab] for lab in labels])

    def desired(self, labels, t):
        """The desired motion of coordinates, eta_des and its derivatives (SPEC §2).

        Parameters
        ----------
        labels : sequence of str
            Coordinate labels (the imposed outputs eta, or any coordinate of interest).
        t : array_like, shape (T,)
            Times [s].

        Returns
        -------
        z, dz, ddz : ndarray, shape (len(labels), T)
            Desired values [m, rad], velocities and accelerations (gain times h_cmd, h_cmd',
            h_cmd'').
        """
        g = self.gains(labels)[:, None]
        h, dh, ddh = self.shape(t)
        return g * h[None, :], g * dh[None, :], g * ddh[None, :]

    # ---------------------------------------------------------------- harmonics
    def shape_coefficients(self, n_harmonics: int) -> np.ndarray:
        """Complex Fourier coefficients of the steady periodic shape p (Eq. 11).

        Parameters
        ----------
        n_harmonics : int
            K, the highest order returned.

        Returns
        -------
        c : ndarray of complex, shape (K + 1,)
            c_0..c_K with p = c_0 + 2 Re(sum_k c_k e^{j k w_F t}) (c_0 = 0 when the static
            part is free; orders beyond a samples reference's content are 0).
        """
        if self._series is not None:
            c = self._series
            if n_harmonics + 1 <= len(c):
                c = c[: n_harmonics + 1].copy()
            else:
                c = np.concatenate([c, np.zeros(n_harmonics + 1 - len(c), complex)])
        else:
            npts = max(_FFT_POINTS, 8 * (n_harmonics + 1))
            memo = self.__dict__.setdefault("_rfft", {})  # one transform per grid: the DSM asks
            spectrum = memo.get(npts)  # at every step, and the shape never changes
            if spectrum is None:
                t = np.arange(npts) * (self.period / npts)
                h, _, _ = self._h(t)
                spectrum = memo[npts] = np.fft.rfft(h)
            c = spectrum[: n_harmonics + 1] / npts
        if self.free_static:
            c[0] = 0.0
        return c

    def available_harmonics(self) -> int | None:
        """Number of harmonics the reference has: 1 for ``sine``, the samples' count for
        ``samples``, None (unbounded, analytic) for ``rise-drop``."""
        if self.settings.kind == "sine":
            return 1
        if self._series is not None:
            return len(self._series) - 1
        return None

    def dominant_orders(
        self, count: int | None = None, energy: float | None = None, search: int = 200
    ) -> np.ndarray:
        """Harmonic orders k >= 1 of the dominant harmonics of h, by amplitude (Eq. 11, N_H).

        Parameters
        ----------
        count : int, optional
            Take the ``count`` largest.
        energy : float, optional
            Take the fewest whose energy is at least this fraction of the AC energy.
            Without ``count`` and ``energy``, the settings' choice.
        search : int, optional
            Highest order considered for an analytic (unbounded) shape.

        Returns
        -------
        ndarray of int
            The chosen orders, ascending (35, 70, 105 Hz are 1, 2, 3 on the paper's feeder).

        Raises
        ------
        DesignError
            ``reference.harmonics.count`` larger than the harmonics the reference has.
        """
        if count is None and energy is None:
            count, energy = self.settings.harmonics_count, self.settings.harmonics_energy
        avail = self.available_harmonics()
        if count is not None and avail is not None and count > avail:
            raise DesignError(
                "reference.harmonics.count",
                f"{count} harmonics asked, the reference has only {avail}",
            )
        c = self.shape_coefficients(search if avail is None else avail)[1:]
        amp = 2.0 * np.abs(c)
        if self.settings.kind == "sine":
            amp[1:] = 0.0
        order = np.argsort(-amp, kind="stable")
        if count is not None:
            chosen = order[:count]
        else:
            e = amp[order] ** 2
            cum = np.cumsum(e) / e.sum()
            chosen = order[: int(np.searchsorted(cum, energy - 1e-12) + 1)]
        return np.sort(chosen) + 1

    def tolerance_harmonics(self, tol: float, k_max: int = 4000) -> int:
        """Fewest harmonics K whose omitted tail sum_{k>K} 2|c_k| is below ``tol`` (relative to
        h's peak 1; Eq. 11's harmonics of eta_des).

        Parameters
        ----------
        tol : float
            The tolerance on the omitted tail.
        k_max : int
            The most harmonics considered.

        Returns
        -------
        int
            K, or ``k_max`` when no K below it meets ``tol``.
        """
        c = self.shape_coefficients(k_max)
        # tail[K] = sum_{k > K} for K = 0.., shifted
        tail = np.cumsum((2 * np.abs(c[1:]))[::-1])[::-1]
        tail = np.append(tail, 0.0)
        ok = np.flatnonzero(tail[1:] <= tol)
        return int(ok[0] + 1) if ok.size else k_max

    def sample(
        self, labels, t, harmonics: int, tolerance: float, cap: int = 400, shape_times=None
    ) -> Sampled:
        """The reference one solve reads (:class:`Sampled`), computed at once.

        Parameters
        ----------
        labels : sequence of str
            The coordinates whose desired motion is read.
        t : array_like
            The run's grid [s].
        harmonics : int
            The least highest order of the phasors.
        tolerance : float
            The tolerance of ``tolerance_harmonics``; the phasors go up to that count too,
            at most ``cap``.
        cap : int
            The most harmonics the tolerance adds.
        shape_times : array_like, optional
            Further times [s] at which the commanded shape h alone is read (say another
            step's quadrature grid).

        Returns
        -------
        Sampled
            Every value as ``desired``, ``gains``, ``shape_coefficients`` and ``phasors``
            give it (their rows and columns are those of the same computations: the shape's
            transform grid is one for every order below 1024).
        """
        labels = tuple(labels)
        k_tol = self.tolerance_harmonics(tolerance)
        K = max(int(harmonics), min(k_tol, int(cap)))
        orders = np.arange(K + 1)
        g = self.gains(labels)
        h, dh, ddh = self.shape(t)
        return Sampled(
            labels=labels,
            rows={lab: i for i, lab in enumerate(labels)},
            t=np.asarray(t, float),
            z=g[:, None] * h[None, :],  # as ``desired``
            h=(h, dh, ddh),
            gains=g,
            coefficients=self.shape_coefficients(K),
            phasors=self.phasors(labels, orders),
            tolerance_harmonics=k_tol,
            shape_samples=None if shape_times is None else self.shape(shape_times)[0],
        )

    def phasors(self, labels, orders) -> np.ndarray:
        """Complex phasors of the desired motion of coordinates at harmonic orders (Eq. 11).

        Parameters
        ----------
        labels : sequence of str
            Coordinate labels.
        orders : array_like of int
            Harmonic orders k (0 is the mean).

        Returns
        -------
        E : ndarray of complex, shape (len(orders), len(labels))
            z_des(t) = Re(sum_k E_k e^{j k w_F t}) over the steady periodic motion (the k = 0
            row is the mean, counted once).
        """
        orders = np.asarray(orders, dtype=int)
        c = self.shape_coefficients(int(orders.max()))[orders]
        return np.outer(np.where(orders == 0, 1.0, 2.0) * c, self.gains(labels))

    def harmonics(self, labels, orders) -> Harmonics:
        """Amplitude and phase (Eq. 11) of the coordinates' desired motion.

        Parameters
        ----------
        labels : sequence of str
            Coordinate labels.
        orders : array_like of int
            Harmonic orders k >= 1.

        Returns
        -------
        Harmonics
            A_{j,k} [m or rad] and phi_{j,k} [rad] per harmonic and coordinate, with the
            orders and their frequencies k f_F [Hz].
        """
        orders = np.asarray(orders, dtype=int)
        c = self.shape_coefficients(int(orders.max()))[orders]
        ph = 2.0 * np.multiply.outer(self.gains(labels), c)
        return Harmonics(
            orders=orders,
            hz=orders * self.frequency_hz,
            amplitude=np.abs(ph),
            phase=np.angle(ph),
            labels=tuple(labels),
        )
