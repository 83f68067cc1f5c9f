"""The lifted run's compiled block-start scan against a plain loop."""

import numpy as np

from workbench.solver.inverse.scan_kernel import start_scan


def _loop(Phi, v, x0):
    out = [np.array(x0, float)]
    for vb in v:
        out.append(Phi @ out[-1] + vb)
    return np.array(out)


def test_the_scan_is_the_recurrence_of_each_plant_alone():
    rng = np.random.default_rng(3)
    S, nb, n = 3, 500, 7
    Phi = rng.normal(size=(S, n, n))
    Phi /= 1.02 * np.abs(np.linalg.eigvals(Phi)).max(axis=1)[:, None, None]  # stable
    v = rng.normal(size=(S, nb, n))
    x0 = rng.normal(size=(S, n))
    out = np.empty((S, nb + 1, n))
    start_scan(np.ascontiguousarray(Phi.transpose(0, 2, 1)), v, x0, out)
    for s in range(S):
        ref = _loop(Phi[s], v[s], x0[s])
        np.testing.assert_allclose(out[s], ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    # a plant's starts do not depend on the others in the stack (to the bit)
    one = np.empty((1, nb + 1, n))
    start_scan(np.ascontiguousarray(Phi[1:2].transpose(0, 2, 1)), v[1:2], x0[1:2], one)
    assert np.array_equal(one[0], out[1])
    # and the input reaches the states: another v gives other starts
    start_scan(np.ascontiguousarray(Phi[1:2].transpose(0, 2, 1)), 2 * v[1:2], x0[1:2], one)
    assert not np.array_equal(one[0], out[1])
