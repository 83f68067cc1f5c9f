"""Table 2's metrics (SPEC §4) against the previous implementation, one coordinate at a time."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from workbench.solver.pipeline.metrics import tracking_metrics


# ---- the previous implementation (per-coordinate loops), kept as the reference
def _rms(x, axis=0):
    x = np.asarray(x, float)
    return np.sqrt(np.mean(x * x, axis=axis))


def _deg(label: str) -> float:
    return float(np.degrees(1.0)) if label.startswith("phi") else 1.0


def previous_tracking_metrics(
    t, z, labels_all, desired, outputs, interest, f, force_names, period: float | None = None
):
    idx = {lab: i for i, lab in enumerate(labels_all)}
    labels = tuple(dict.fromkeys(list(outputs) + list(interest)))
    tray_y = [lab for lab in labels_all if lab.startswith("y")]
    tray_phi = [lab for lab in labels_all if lab.startswith("phi")]
    for lab in tray_y + tray_phi:
        if lab not in labels:
            labels += (lab,)
    E = np.empty((len(t), len(labels)))
    for j, lab in enumerate(labels):
        E[:, j] = (desired[lab] - z[:, idx[lab]]) * _deg(lab)
    col = {lab: j for j, lab in enumerate(labels)}
    errors = {
        lab: {"rms": float(_rms(E[:, j])), "max": float(np.max(np.abs(E[:, j])))}
        for lab, j in col.items()
    }

    def group_rms(group):
        if not group:
            return np.zeros(len(t))
        return _rms(E[:, [col[g] for g in group]], axis=1)

    yni = [lab for lab in tray_y if lab not in outputs]
    histories = {
        "e_eta": group_rms(list(outputs)),
        "e_yni": group_rms(yni),
        "e_phi": group_rms(tray_phi),
        "e_yt": group_rms(tray_y),
    }
    summary = {f"max_{k}": float(v.max()) for k, v in histories.items()}
    summary["rms_e_eta"] = float(_rms(histories["e_eta"]))
    t = np.asarray(t)
    if period is not None and t[-1] - t[0] >= period:
        last = t >= t[-1] - period + 1e-12
        summary.update({f"last_max_{k}": float(v[last].max()) for k, v in histories.items()})
    f = np.asarray(f, float)
    forces = {
        n: {"rms": float(_rms(f[:, i])), "max": float(np.max(np.abs(f[:, i])))}
        for i, n in enumerate(force_names)
    }
    avg = float(np.mean([v["rms"] for v in forces.values()]))
    return dict(
        t=np.asarray(t),
        labels=labels,
        error_series=E,
        errors=errors,
        histories=histories,
        summary=summary,
        forces=forces,
        average_force_rms=avg,
    )


def _compare(got, want, rtol):
    assert got.labels == want["labels"]
    assert_allclose(got.error_series, want["error_series"], rtol=0, atol=0)
    for lab, v in want["errors"].items():
        assert got.errors[lab]["max"] == v["max"], lab  # a maximum of the same numbers
        assert_allclose(got.errors[lab]["rms"], v["rms"], rtol=rtol, atol=0, err_msg=lab)
    assert set(got.histories) == set(want["histories"])
    for k, v in want["histories"].items():
        assert_allclose(got.histories[k], v, rtol=rtol, atol=0, err_msg=k)
    assert set(got.summary) == set(want["summary"])
    for k, v in want["summary"].items():
        assert_allclose(got.summary[k], v, rtol=rtol, atol=0, err_msg=k)
    for n, v in want["forces"].items():
        assert got.forces[n]["max"] == v["max"]
        assert_allclose(got.forces[n]["rms"], v["rms"], rtol=rtol, atol=0)
    assert_allclose(got.average_force_rms, want["average_force_rms"], rtol=rtol, atol=0)


def _paper_run(r):
    """``tracking_metrics``' arguments for a solve's run (without the period)."""
    return (
        r.simulation.t,
        r.simulation.z,
        r.system.labels,
        r.desired,
        r.design.outputs,
        r.design.interest,
        r.inversion.f,
        r.system.forces,
    )


def test_the_metrics_of_the_paper_run_equal_the_previous_implementation(paper_solve):
    args = _paper_run(paper_solve)
    r = paper_solve
    for period in (None, r.reference.period):
        got = tracking_metrics(*args, period)
        want = previous_tracking_metrics(*args, period)
        _compare(got, want, rtol=1e-13)
        assert ("last_max_e_yt" in got.summary) == (period is not None)


@pytest.mark.parametrize("outputs", [("y1", "y2", "y3"), ("xt",)])
def test_random_runs_and_an_empty_group_equal_the_previous_implementation(outputs):
    """Random motions, every vertical coordinate imposed (e_yni has no member) or none."""
    rng = np.random.default_rng(4)
    labels_all = ("y1", "phi1", "y2", "phi2", "y3", "phi3", "xt", "s1")
    t = np.arange(2501) * 1e-4
    z = rng.normal(size=(len(t), len(labels_all))) * 1e-3
    desired = {lab: rng.normal(size=len(t)) * 1e-3 for lab in labels_all}
    f = rng.normal(size=(len(t), 2)) * 1e5
    args = (t, z, labels_all, desired, outputs, ("y1", "phi2", "xt"), f, ("f1", "f2"), 0.01)
    got, want = tracking_metrics(*args), previous_tracking_metrics(*args)
    _compare(got, want, rtol=1e-13)
    if outputs == ("y1", "y2", "y3"):
        assert got.summary["max_e_yni"] == 0.0 and not got.histories["e_yni"].any()
    # a changed motion changes the figures (the comparison can fail)
    z2 = z.copy()
    z2[100, 0] += 1.0
    assert tracking_metrics(t, z2, *args[2:]).errors["y1"]["max"] > 0.9


def _within_1e7(got, want):
    """Table-2 figures within 1e-7 relative of the reference's; the forces' as they are."""
    assert set(got.summary) == set(want["summary"])
    for k, v in want["summary"].items():
        assert_allclose(got.summary[k], v, rtol=1e-7, atol=0, err_msg=k)
    # an error of a coordinate the symmetry keeps at rest (phi3) is round-off: compared at
    # 1e-12 of the largest error of its kind
    top = {
        k: max(v[k] for lab, v in want["errors"].items() if lab.startswith("phi"))
        for k in ("rms", "max")
    }
    for lab, v in want["errors"].items():
        for kind in ("rms", "max"):
            floor = 1e-12 * top[kind] if lab.startswith("phi") else 0.0
            assert_allclose(got.errors[lab][kind], v[kind], rtol=1e-7, atol=floor, err_msg=lab)
    for n, v in want["forces"].items():  # the inversion's forces themselves are unchanged
        assert got.forces[n]["max"] == v["max"]
        assert_allclose(got.forces[n]["rms"], v["rms"], rtol=1e-13, atol=0)


def test_the_studys_figures_are_those_of_the_step_by_step_reference_path(paper_study):
    """The study's Table-2 figures (vectorized metrics) and those of the lifted simulation
    against the plain step-by-step recurrence and the per-coordinate metrics, original and
    modified: within 1e-7 relative (the new path moves them by about 1e-12)."""
    from workbench.solver.inverse.simulation import simulate

    for res in (paper_study.original, paper_study.modified):
        integrator, hold = res.simulation.integrator.split("-")
        ref = simulate(
            res.system, res.inversion.f, res.design.simulation.ts, integrator, hold, method="loop"
        )
        scale = np.abs(ref.z).max(axis=0)
        # a coordinate the symmetry keeps at rest (phi3, 1e-13 rad) to round-off of the motion
        tol = 1e-9 * scale + 1e-12 * scale.max()
        assert np.all(np.abs(res.simulation.z - ref.z).max(axis=0) <= tol)
        want = previous_tracking_metrics(
            ref.t,
            ref.z,
            res.system.labels,
            res.desired,
            res.design.outputs,
            res.design.interest,
            res.inversion.f,
            res.system.forces,
            res.reference.period,
        )
        lifted = simulate(
            res.system, res.inversion.f, res.design.simulation.ts, integrator, hold, "lifted"
        )
        assert np.all(np.abs(lifted.z - ref.z).max(axis=0) <= tol)
        for got in (
            res.metrics,
            tracking_metrics(
                ref.t,
                lifted.z,
                res.system.labels,
                res.desired,
                res.design.outputs,
                res.design.interest,
                res.inversion.f,
                res.system.forces,
                res.reference.period,
            ),
        ):
            _within_1e7(got, want)


def test_the_figures_of_many_runs_are_each_runs_own_to_the_bit():
    from workbench.solver.pipeline.metrics import tracking_figures_many

    rng = np.random.default_rng(9)
    labels_all = ("y1", "phi1", "y2", "phi2", "y3", "phi3", "xt")
    t = np.arange(1201) * 1e-4
    Z = rng.normal(size=(3, len(t), len(labels_all))) * 1e-3
    desired = {lab: rng.normal(size=len(t)) * 1e-3 for lab in labels_all}
    out, interest = ("y2", "xt"), ("y1", "y3", "phi2")
    many = tracking_figures_many(t, Z, labels_all, desired, out, interest, 0.02)
    assert len(many) == 3
    for s in range(3):
        m = tracking_metrics(t, Z[s], labels_all, desired, out, interest, Z[s, :, :1], ("f",), 0.02)
        assert many[s] == (m.errors, m.summary)
    assert many[0] != many[1]
    # motions and desired motion given in the figures' units (rotations in deg): the same
    # figures to round-off
    from workbench.solver.pipeline.metrics import desired_matrix, error_labels, unit_factors

    errs = error_labels(labels_all, out, interest)
    k = unit_factors(errs)
    assert list(k) == [np.degrees(1.0) if lab.startswith("phi") else 1.0 for lab in errs]
    cols = [labels_all.index(lab) for lab in errs]
    D = desired_matrix(desired, errs) * k
    scaled = tracking_figures_many(t, Z[:, :, cols] * k, errs, D, out, interest, 0.02,
                                   labels_all=labels_all, in_units=True)  # fmt: skip
    for (e1, s1), (e2, s2) in zip(scaled, many, strict=True):
        for lab in e2:
            for kind in ("rms", "max"):
                assert e1[lab][kind] == pytest.approx(e2[lab][kind], rel=1e-14), (lab, kind)
        for key in s2:
            assert s1[key] == pytest.approx(s2[key], rel=1e-14), key


def test_the_figures_alone_are_the_full_metrics_figures_to_the_bit(paper_solve):
    """``series=False`` (a re-solved robustness sample) keeps neither the error series nor the
    histories, and gives the same figures."""
    args = (*_paper_run(paper_solve), paper_solve.reference.period)
    full, alone = tracking_metrics(*args), tracking_metrics(*args, series=False)
    assert alone.error_series is None and alone.histories is None
    assert full.error_series.shape == (len(args[0]), len(full.labels))
    assert (alone.errors, alone.summary, alone.forces) == (full.errors, full.summary, full.forces)
    assert alone.average_force_rms == full.average_force_rms and alone.labels == full.labels
