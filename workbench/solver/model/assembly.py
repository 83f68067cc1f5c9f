"""Assembly of the feeder's second-order model M z'' + C z' + K z = B f (Eq. 1, SPEC §1).

Coordinates z = [y_1, phi_1, ..., y_{Nb+1}, phi_{Nb+1}, x_t, s_1, ..., s_NA] (Eq. 1 text).

* Tray: N_b Hermite cubic Euler-Bernoulli elements, consistent mass matrix and standard
  bending stiffness on (y, phi); axially rigid, so x_t carries rho*A*L and every nodal mass.
* Actuator i at node n_i: kinetic energy 1/2 m_ai [(x_t' + s_i' cos th)^2 + (y_n' + s_i' sin th)^2]
  with th = 2 pi - alpha_f, potential 1/2 k_ai s_i^2.
* B (Eq. 24): column i has sin th in row y_{n_i}, cos th in row x_t and 1 in row s_i when the
  force acts from the frame on the actuator mass; only the 1 in row s_i when it acts between
  tray and actuator mass.
* C = alpha M + beta K (Rayleigh), from the current M, K.

The ``element_matrices`` function is the only place the beam element is written down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .design import FeederDesign

__all__ = [
    "MechanicalSystem",
    "assemble",
    "element_matrices",
    "natural_frequencies",
    "rayleigh_fit",
    "tray_matrices",
]


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def rayleigh_fit(M, C, K, rtol: float = 1e-10):
    """(alpha, beta) when C = alpha M + beta K to ``rtol`` (Eq. 1), else None."""
    cn = float(np.linalg.norm(C))
    if cn == 0.0:
        return 0.0, 0.0
    A = np.stack([M.ravel(), K.ravel()], axis=1)
    (alpha, beta), *_ = np.linalg.lstsq(A, C.ravel(), rcond=None)
    if np.linalg.norm(C - alpha * M - beta * K) > rtol * cn:
        return None
    return float(alpha), float(beta)


def _derived():
    """A value computed from the others at construction: read as a field, never hashed."""
    return field(init=False, repr=False, compare=False)


@dataclass(frozen=True)
class MechanicalSystem:
    """M, C, K [N x N], B [N x N_A] in SI units with labelled coordinates (read-only arrays).

    Computed at construction and read as plain fields: ``n`` (N), ``n_inputs`` (N_A),
    ``positions`` (label -> index in z), ``first_order`` (``state_space()``'s A, Bs) and
    ``rayleigh`` ((alpha, beta) when C = alpha M + beta K, else None).
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    B: np.ndarray
    labels: tuple[str, ...]
    forces: tuple[str, ...]
    n: int = _derived()
    n_inputs: int = _derived()
    positions: dict = _derived()
    first_order: tuple = _derived()
    rayleigh: tuple | None = _derived()

    def __post_init__(self):
        n = len(self.labels)
        for name in ("M", "C", "K"):
            a = getattr(self, name)
            if a.shape != (n, n):
                raise ValueError(f"{name} must be {n} x {n}, got {a.shape}")
        if self.B.shape != (n, len(self.forces)):
            raise ValueError(f"B must be {n} x {len(self.forces)}, got {self.B.shape}")
        for name in ("M", "C", "K", "B"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))
        M, C, K, B = self.M, self.C, self.K, self.B
        A = np.block(
            [[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]]
        )
        Bs = np.vstack([np.zeros((n, B.shape[1])), np.linalg.solve(M, B)])
        for name, value in (
            ("n", n),
            ("n_inputs", len(self.forces)),
            ("positions", {lab: i for i, lab in enumerate(self.labels)}),
            ("first_order", (_readonly(A), _readonly(Bs))),
            ("rayleigh", rayleigh_fit(M, C, K)),
        ):
            object.__setattr__(self, name, value)

    def index(self, label: str) -> int:
        """Position of coordinate ``label`` (``"y2"``, ``"phi3"``, ``"xt"``, ``"s1"``) in z."""
        try:
            return self.positions[label]
        except KeyError:
            raise ValueError(f"{label!r} is not a coordinate of z") from None

    def selection(self, labels) -> np.ndarray:
        """Rows of the identity picking ``labels`` out of z.

        Parameters
        ----------
        labels : sequence of str
            Coordinate labels, e.g. the imposed outputs eta = (y2, y4, xt).

        Returns
        -------
        S : ndarray, shape (len(labels), N)
            0/1 matrix with ``S @ z`` the chosen coordinates (the physical output map that
            Eq. 5 rewrites as eta = Gamma_A q_A + Gamma_U q_U).
        """
        S = np.zeros((len(labels), self.n))
        for r, lab in enumerate(labels):
            S[r, self.positions[lab]] = 1.0
        return S

    def state_space(self):
        """First-order form of Eq. 1, x' = A x + Bs f with x = [z, z'].

        Returns
        -------
        A : ndarray, shape (2N, 2N)
            [[0, I], [-M^-1 K, -M^-1 C]] [1/s^2, 1/s].
        Bs : ndarray, shape (2N, N_A)
            [[0], [M^-1 B]] [1/kg].
        """
        return self.first_order


def element_matrices(length: float, EI: float, rhoA: float) -> tuple[np.ndarray, np.ndarray]:
    """Consistent mass and bending stiffness of one Hermite beam element (the tray of Eq. 1).

    Parameters
    ----------
    length : float
        Element length l [m].
    EI : float
        Bending stiffness [N m^2].
    rhoA : float
        Mass per unit length [kg/m].

    Returns
    -------
    m : ndarray, shape (4, 4)
        Consistent mass matrix rho A l / 420 [...] on (y1, phi1, y2, phi2) [kg, kg m, kg m^2].
    k : ndarray, shape (4, 4)
        Bending stiffness EI / l^3 [...] on the same coordinates [N/m, N, N m].
    """
    l = length
    k = (
        EI
        / l**3
        * np.array(
            [
                [12.0, 6 * l, -12.0, 6 * l],
                [6 * l, 4 * l * l, -6 * l, 2 * l * l],
                [-12.0, -6 * l, 12.0, -6 * l],
                [6 * l, 2 * l * l, -6 * l, 4 * l * l],
            ]
        )
    )
    m = (
        rhoA
        * l
        / 420.0
        * np.array(
            [
                [156.0, 22 * l, 54.0, -13 * l],
                [22 * l, 4 * l * l, 13 * l, -3 * l * l],
                [54.0, 13 * l, 156.0, -22 * l],
                [-13 * l, -3 * l * l, -22 * l, 4 * l * l],
            ]
        )
    )
    return m, k


def tray_matrices(beam) -> tuple[np.ndarray, np.ndarray]:
    """Mass and bending stiffness of the tray alone (the beam part of Eq. 1).

    Parameters
    ----------
    beam : Beam
        ``elements`` N_b equal elements over ``length`` [m], with ``EI`` and ``rhoA``.

    Returns
    -------
    M, K : ndarray, shape (2 (N_b + 1), 2 (N_b + 1))
        The assembled element matrices on (y_1, phi_1, ..., y_{Nb+1}, phi_{Nb+1}), without
        supports, nodal masses or actuators.
    """
    n = 2 * beam.nodes
    M = np.zeros((n, n))
    K = np.zeros((n, n))
    me, ke = element_matrices(beam.length / beam.elements, beam.EI, beam.rhoA)
    for e in range(beam.elements):
        sl = slice(2 * e, 2 * e + 4)
        M[sl, sl] += me
        K[sl, sl] += ke
    return M, K


def assemble(design: FeederDesign) -> MechanicalSystem:
    """Assemble M, C, K, B of Eq. 1, M z'' + C z' + K z = B f, for ``design`` (SPEC §1).

    Parameters
    ----------
    design : FeederDesign
        The tray (beam), supports, actuators (node, mass, leaf spring, throw angle, how the
        force enters), nodal masses and Rayleigh damping (alpha, beta).

    Returns
    -------
    MechanicalSystem
        M, C = alpha M + beta K, K [N x N] on z = [y_1, phi_1, ..., x_t, s_1, ..., s_NA] and
        B [N x N_A] as in Eq. 24, read-only, with the coordinate and force labels.

    Examples
    --------
    >>> import numpy as np
    >>> from workbench.modelfile import load_model
    >>> s = assemble(load_model("models/paper-feeder.toml"))
    >>> s.M.shape, s.B.shape, s.labels[-4:]
    ((14, 14), (14, 3), ('xt', 's1', 's2', 's3'))
    >>> bool(np.allclose(s.M, s.M.T) and np.linalg.eigvalsh(s.M).min() > 0)
    True
    >>> s.B[s.index("s1")]  # f1 drives its own actuator's stroke only
    array([1., 0., 0.])
    """
    beam = design.beam
    labels = design.labels
    n = len(labels)
    nodes = beam.nodes
    ixt = 2 * nodes
    M = np.zeros((n, n))
    K = np.zeros((n, n))
    M[:ixt, :ixt], K[:ixt, :ixt] = tray_matrices(beam)
    M[ixt, ixt] += beam.rhoA * beam.length
    for i, m in enumerate(design.nodal_masses):
        M[2 * i, 2 * i] += m
        M[ixt, ixt] += m
    for s in design.supports:
        if s.direction == "x":
            j = ixt
        elif s.direction == "y":
            j = 2 * (s.node - 1)
        else:
            j = 2 * (s.node - 1) + 1
        K[j, j] += s.stiffness
    B = np.zeros((n, len(design.actuators)))
    for i, a in enumerate(design.actuators):
        js = ixt + 1 + i
        jy = 2 * (a.node - 1)
        c, sn = math.cos(a.theta_f), math.sin(a.theta_f)
        # kinetic energy of the suspended mass
        M[ixt, ixt] += a.mass
        M[jy, jy] += a.mass
        M[js, js] += a.mass
        M[ixt, js] += a.mass * c
        M[js, ixt] += a.mass * c
        M[jy, js] += a.mass * sn
        M[js, jy] += a.mass * sn
        K[js, js] += a.stiffness
        B[js, i] = 1.0
        if a.force_on == "frame":
            B[jy, i] = sn
            B[ixt, i] = c
    C = design.damping.alpha * M + design.damping.beta * K
    return MechanicalSystem(
        M=M,
        C=C,
        K=K,
        B=B,
        labels=labels,
        forces=tuple(f"f{i + 1}" for i in range(len(design.actuators))),
    )


def natural_frequencies(system: MechanicalSystem) -> np.ndarray:
    """Undamped natural frequencies of Eq. 1, from the generalized eigenproblem K v = w^2 M v.

    Parameters
    ----------
    system : MechanicalSystem
        The assembled model (C is not used).

    Returns
    -------
    ndarray, shape (N,)
        Frequencies w / (2 pi) [Hz], ascending (rigid-body modes give 0).
    """
    from scipy.linalg import eigh

    w2 = eigh(system.K, system.M, eigvals_only=True)
    return np.sqrt(np.clip(w2, 0.0, None)) / (2 * math.pi)
