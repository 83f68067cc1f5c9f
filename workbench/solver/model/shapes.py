"""The deformed tray between the nodes: Hermite cubic shape functions of the beam elements.

On element e (nodes a, b, length l, local u = x/l in [0, 1]) the vertical displacement is

    y(u) = H1(u) y_a + l H2(u) phi_a + H3(u) y_b + l H4(u) phi_b,
    H1 = 1 - 3u^2 + 2u^3,  H2 = u - 2u^2 + u^3,  H3 = 3u^2 - 2u^3,  H4 = -u^2 + u^3,

the same interpolation the element matrices of Eq. 1 are built on, so the drawn tray has
the model's slopes at the nodes (phi = dy/dx) and not straight segments.
"""

from __future__ import annotations

import numpy as np

__all__ = ["hermite_basis", "tray_shape"]


def hermite_basis(u):
    """The Hermite cubics H1..H4 of the beam element of Eq. 1 and their derivatives.

    Parameters
    ----------
    u : array_like
        Local coordinates x / l in [0, 1] along an element.

    Returns
    -------
    H : ndarray, shape (len(u), 4)
        H1..H4 at ``u`` (module docstring; multiply H2, H4 by l for the rotations' terms).
    dH : ndarray, shape (len(u), 4)
        dH/du at ``u`` (divide by l for d/dx).
    """
    u = np.asarray(u, float)
    H = np.stack(
        [1 - 3 * u**2 + 2 * u**3, u - 2 * u**2 + u**3, 3 * u**2 - 2 * u**3, -(u**2) + u**3], axis=-1
    )
    dH = np.stack(
        [-6 * u + 6 * u**2, 1 - 4 * u + 3 * u**2, 6 * u - 6 * u**2, -2 * u + 3 * u**2], axis=-1
    )
    return H, dH


def tray_shape(y, phi, length: float, points_per_element: int = 16):
    """The tray's deflection between the nodes, interpolated as the beam elements of Eq. 1.

    Parameters
    ----------
    y : array_like, shape (..., N_b + 1)
        Nodal vertical displacements y_1..y_{Nb+1} [m] (any leading shape, e.g. time).
    phi : array_like, shape (..., N_b + 1)
        Nodal rotations phi_1..phi_{Nb+1} [rad] (phi = dy/dx).
    length : float
        Tray length L [m], split into N_b equal elements.
    points_per_element : int, optional
        Points drawn per element (the element's far node is the next one's first).

    Returns
    -------
    x : ndarray, shape (M,)
        Positions 0..L [m], M = N_b * points_per_element + 1.
    y : ndarray, shape (..., M)
        Vertical displacement y(x) [m], equal to the nodal values at the nodes.
    slope : ndarray, shape (..., M)
        dy/dx [rad], equal to the nodal rotations at the nodes.
    """
    y = np.asarray(y, float)
    phi = np.asarray(phi, float)
    ne = y.shape[-1] - 1
    le = length / ne
    u = np.linspace(0.0, 1.0, points_per_element + 1)[:-1]
    H, dH = hermite_basis(u)
    xs, ys, ss = [], [], []
    for e in range(ne):
        dof = np.stack(
            [y[..., e], le * phi[..., e], y[..., e + 1], le * phi[..., e + 1]], axis=-1
        )  # [..., 4]
        xs.append(e * le + u * le)
        ys.append(dof @ H.T)
        ss.append(dof @ dH.T / le)
    xs.append(np.array([length]))
    ys.append(y[..., -1:])
    ss.append(phi[..., -1:])
    return np.concatenate(xs), np.concatenate(ys, axis=-1), np.concatenate(ss, axis=-1)
