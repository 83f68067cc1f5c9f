"""The modal inversion mode by mode against its step-by-step reference."""

import numpy as np

# ------------------------------------------------------------------------------------------
# The modal inversion against the step-by-step reference: the superposition of the ramped
# exact motion (its series evaluated on the grid) and the deviation, each map applied to the
# samples in turn, the modes' recurrences one step after another.


def _reference_mode_states(w, u, alpha, beta, h):
    from workbench.solver.inverse.discretization import exact_discretization
    from workbench.solver.inverse.scan_kernel import start_scan

    S, K1, m = u.shape
    n = 2 * m
    Phi, G0, G1 = np.empty((S, n, n)), np.empty((S, n, m)), np.empty((S, n, m))
    for s, wj in enumerate(w):
        Ac = np.array([[0.0, 1.0], [-wj, -(alpha + beta * wj)]])
        if m == 2:
            A = np.block([[Ac.real, -Ac.imag], [Ac.imag, Ac.real]])
            Bu = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
        else:
            A, Bu = Ac.real, np.array([[0.0], [1.0]])
        d = exact_discretization(A, Bu, h, "foh")
        Phi[s], G0[s], G1[s] = d.Phi, d.G0, d.G1
    v = u[:, :-1] @ G0.transpose(0, 2, 1) + u[:, 1:] @ G1.transpose(0, 2, 1)
    X = np.empty((S, v.shape[1] + 1, n))  # x_{k+1} = Phi x_k + v_k, one step after another
    start_scan(
        np.ascontiguousarray(Phi.transpose(0, 2, 1)), np.ascontiguousarray(v), np.zeros((S, n)), X
    )
    if m == 1:
        return X[:, :, 0], X[:, :, 1]
    return X[:, :, [0, 2]].transpose(2, 0, 1), X[:, :, [1, 3]].transpose(2, 0, 1)


def _reference_inversion(res):
    """Eqs. 9, 6, 10 of a solve's redefinition, every product on the samples in turn."""
    from workbench.solver.pipeline.motion import motion_drive, ramp_seconds

    system, part, design, ref = res.system, res.partition, res.design, res.reference
    actual, red = res.output_map, res.redefinition
    t = np.arange(design.simulation.steps + 1) * design.simulation.ts
    rp = None if red.fallback else design.redefinition.ramp_periods
    n, na = system.n, part.n_a
    series = motion_drive(
        system, design, ref, actual, None, D=np.eye(n), with_desired=False,
        harmonics=red.drive_harmonics, ramp_periods=rp,
    )  # fmt: skip
    z, dz, ddz = series(t)
    QA, QU = part.Q[:, :na], part.Q[:, na:]
    M, C, K = system.M, system.C, system.K
    e0, de0, dde0 = ref.desired(design.outputs, t)
    S = actual.S
    e, de, dde = e0 - S @ z, de0 - S @ dz, dde0 - S @ ddz
    res_u = np.zeros((QU.shape[1], len(t)))
    on = t < ramp_seconds(design, ref, rp) * (1 + 1e-12)
    res_u[:, on] = QU.T @ M @ ddz[:, on] + QU.T @ C @ dz[:, on] + QU.T @ K @ z[:, on]
    alpha, beta = system.rayleigh
    h = float(t[1] - t[0])
    St = red.S_tilde
    Pi = St.T @ np.linalg.inv(St @ St.T)
    b = -res_u - QU.T @ M @ Pi @ dde - QU.T @ C @ Pi @ de - QU.T @ K @ Pi @ e
    N, W = red.modes, red.modal_w
    phi = np.linalg.solve(QU.T @ M @ N, b.astype(complex))
    tol = 1e-12 * np.abs(W).max()
    real = np.array([j for j, w in enumerate(W) if abs(w.imag) <= tol], dtype=int)
    cplx = np.array([j for j, w in enumerate(W) if w.imag > tol], dtype=int)
    xr, dxr = _reference_mode_states(W[real].real, phi[real].real[:, :, None], alpha, beta, h)
    Xc, dXc = _reference_mode_states(
        W[cplx], np.stack([phi[cplx].real, phi[cplx].imag], axis=2), alpha, beta, h
    )
    xc, dxc = Xc[0] + 1j * Xc[1], dXc[0] + 1j * dXc[1]
    wr, wc = W[real].real[:, None], W[cplx][:, None]
    ddxr = phi[real].real - (alpha + beta * wr) * dxr - wr * xr
    ddxc = phi[cplx] - (alpha + beta * wc) * dxc - wc * xc
    Nr, Nc = N[:, real].real, 2.0 * N[:, cplx]
    zp = z + Pi @ e + Nr @ xr + (Nc @ xc).real
    dzp = dz + Pi @ de + Nr @ dxr + (Nc @ dxc).real
    ddzp = ddz + Pi @ dde + Nr @ ddxr + (Nc @ ddxc).real
    f = np.linalg.solve(part.B_A, QA.T @ (M @ ddzp + C @ dzp + K @ zp))
    return f.T, zp.T


def test_the_modal_inversion_equals_the_stepwise_reference(paper_solve, long_solve):
    """The composed maps, the compiled recurrences and the chunked series give the reference's
    forces and planned motion to round-off (the paper's feeder, and the long tray over its
    first 0.3 s with its redefinition)."""
    from dataclasses import replace

    from workbench.solver.pipeline.solving import solve

    d = long_solve.design
    short = solve(
        replace(d, simulation=replace(d.simulation, duration=0.3)),
        redefinition=long_solve.redefinition,
    )
    for res in (paper_solve, short):
        assert res.redefinition.modes is not None
        f, zp = _reference_inversion(res)
        inv = res.inversion
        assert np.abs(inv.f - f).max() <= 1e-10 * np.abs(f).max()
        assert np.abs(inv.z_planned - zp).max() <= 1e-12 * np.abs(zp).max()
        q = zp @ res.partition.Q
        na = res.partition.n_a
        assert np.abs(inv.q_A - q[:, :na]).max() <= 1e-12 * np.abs(zp).max()
        assert np.abs(inv.q_U - q[:, na:]).max() <= 1e-12 * np.abs(zp).max()


def test_the_modal_inversion_equals_the_reference_with_complex_modes(paper_solve):
    """Two of the kernel's modes turned into a conjugate pair (w +- 0.3j w, N_1 +- j N_2):
    the realified pair's recurrence and maps give the reference's algebra to round-off."""
    from dataclasses import replace

    from workbench.solver.pipeline.motion import motion_inversion

    red = paper_solve.redefinition
    N, W = red.modes.astype(complex), red.modal_w.astype(complex)
    a, b = 5, 6
    Na, Nb = N[:, a].copy(), N[:, b].copy()
    N[:, a], N[:, b] = Na + 1j * Nb, Na - 1j * Nb
    W[a], W[b] = W[a] * (1 + 0.3j), W[a] * (1 - 0.3j)
    res = replace(paper_solve, redefinition=replace(red, modes=N, modal_w=W))
    f, zp = _reference_inversion(res)
    design = res.design
    t = np.arange(design.simulation.steps + 1) * design.simulation.ts
    inv = motion_inversion(
        res.system, res.partition, design, res.reference, res.output_map, res.redefinition, t,
        "rk4", ramp_periods=None if red.fallback else design.redefinition.ramp_periods,
    )  # fmt: skip
    assert np.abs(inv.f - f).max() <= 1e-10 * np.abs(f).max()
    assert np.abs(inv.z_planned - zp).max() <= 1e-12 * np.abs(zp).max()
