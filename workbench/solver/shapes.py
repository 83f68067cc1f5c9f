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
    """H1..H4 and their derivatives d/du at local coordinates ``u`` [len(u) x 4] each."""
    u = np.asarray(u, float)
    H = np.stack(
        [1 - 3 * u**2 + 2 * u**3, u - 2 * u**2 + u**3, 3 * u**2 - 2 * u**3, -(u**2) + u**3], axis=-1
    )
    dH = np.stack(
        [-6 * u + 6 * u**2, 1 - 4 * u + 3 * u**2, 6 * u - 6 * u**2, -2 * u + 3 * u**2], axis=-1
    )
    return H, dH


def tray_shape(y, phi, length: float, points_per_element: int = 16):
    """Positions along the tray and the interpolated vertical displacement.

    ``y``, ``phi``: nodal values [..., N_b + 1] (any leading shape, e.g. time);
    returns x [M] (0..L) and y(x) [..., M] and its slope [..., M], M = N_b * ppe + 1.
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
