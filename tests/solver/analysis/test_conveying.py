"""The parts on the tray (solver/conveying.py): closed forms, an independent fine fixed-step
integration of the same equations, convergence, phase bookkeeping, and a run's figures."""

import json
import math

import numpy as np
import pytest

from workbench.solver.analysis.conveying import (
    PHASES,
    conveying,
    conveying_of_run,
    part_motion,
    surface_loads,
    tray_accelerations,
)
from workbench.solver.model.schema import DesignError
from workbench.solver.model.settings import ConveyingSettings

F = 35.0
W = 2 * math.pi * F
T = 1 / F
G = 9.80665
ALPHA = math.radians(20.0)


def rigid_throw(A, t):
    """Accelerations of a rigid tray moving A sin(wt) along the throw (up and towards -x)."""
    s = np.sin(W * t)
    return A * math.cos(ALPHA) * W**2 * s, -A * math.sin(ALPHA) * W**2 * s


def speed(pm, t, periods=3):
    i0 = int(np.argmin(np.abs(t - (t[-1] - periods * T))))
    return (pm.u[-1] - pm.u[i0]) / (t[-1] - t[i0]), pm.shares(t[i0], t[-1])


def reference_speed(A, dt, periods, mu_s, mu_k, window=3):
    """A separate fine fixed-step integration of the contact phases (stuck / sliding), no
    event location: a slip ends in the step where the relative velocity changes sign."""
    t = np.arange(0.0, periods * T + dt / 2, dt)
    P, Q = surface_loads(*rigid_throw(A, t), 0 * t, direction=-1)
    assert P.min() > 0, "the reference covers contact only"
    u = v = 0.0
    U = np.zeros(t.size)
    stuck = True
    for n in range(t.size - 1):
        p, q = P[n], Q[n]
        if stuck:
            if abs(q) <= mu_s * p:
                U[n + 1] = u
                continue
            stuck = False
            sgn = -1.0 if q > 0 else 1.0
        else:
            sgn = 1.0 if v > 0 else -1.0
        vn = v + (-sgn * mu_k * p - q) * dt
        if v != 0 and np.sign(vn) != np.sign(v):
            u += v * (v / (v - vn)) * dt / 2
            vn, stuck = 0.0, True
        else:
            u += (v + vn) / 2 * dt
        v = vn
        U[n + 1] = u
    i0 = int(np.argmin(np.abs(t - (t[-1] - window * T))))
    return (U[-1] - U[i0]) / (t[-1] - t[i0])


def test_below_the_friction_threshold_the_part_never_moves():
    t = np.arange(0, 6 * T, 1e-5)
    # horizontal acceleration amplitude a below mu_s (g - vertical amplitude): the cone always holds
    ax = 2.0 * np.sin(W * t)
    ay = 1.0 * np.sin(W * t)
    P, Q = surface_loads(ax, ay, 0 * t)
    assert np.max(np.abs(Q) / P) < 0.3
    pm = part_motion(t, P, Q, mu_s=0.3, mu_k=0.2)
    assert np.all(pm.u == 0.0) and np.all(pm.v == 0.0) and np.all(pm.w == 0.0)
    v, sh = speed(pm, t)
    assert v == 0.0 and sh[0] == 1.0
    # just above the threshold it slides (the check could fail)
    P2, Q2 = surface_loads(4.0 * np.sin(W * t), ay, 0 * t)
    assert speed(part_motion(t, P2, Q2, mu_s=0.3, mu_k=0.2), t)[1][0] < 1.0


@pytest.mark.parametrize("inclination", [0.0, 8.0])
def test_first_flight_where_the_normal_acceleration_reaches_g_cos_inclination(inclination):
    Y = 0.5e-3  # vertical amplitude [m]: Y w^2 = 24 m/s^2 > g
    t = np.arange(0, 2 * T, 1e-5)
    ay = -Y * W**2 * np.sin(W * t)
    P, Q = surface_loads(0 * t, ay, 0 * t, inclination_deg=inclination)
    pm = part_motion(t, P, Q, mu_s=0.5, mu_k=0.4)
    analytic = math.asin(G * math.cos(math.radians(inclination)) / (Y * W**2)) / W
    assert pm.first_flight == pytest.approx(analytic, abs=1e-7)
    assert np.all(pm.w[t < analytic - 1e-5] == 0.0) and pm.w.max() > 0


@pytest.mark.parametrize("A", [0.1e-3, 0.5e-3])
def test_sliding_regime_matches_a_fine_fixed_step_integration(A):
    t = np.arange(0, 6 * T + 5e-6, 1e-5)
    P, Q = surface_loads(*rigid_throw(A, t), 0 * t, direction=-1)
    assert P.min() > 0  # sliding regime: no flight
    pm = part_motion(t, P, Q, mu_s=0.4, mu_k=0.3)
    v, sh = speed(pm, t)
    ref = reference_speed(A, 2e-6, 6, 0.4, 0.3)
    assert v > 1e-3 and sh[3] == 0.0
    assert v == pytest.approx(ref, rel=0.01)


@pytest.mark.parametrize("A,e", [(0.5e-3, 0.0), (2e-3, 0.0), (2e-3, 0.4)])
def test_tightening_the_tolerances_tenfold_changes_the_speed_by_less_than_half_a_percent(A, e):
    t = np.arange(0, 8 * T + 5e-6, 1e-5)
    P, Q = surface_loads(*rigid_throw(A, t), 0 * t, direction=-1)
    kw = dict(mu_s=0.3, mu_k=0.25, restitution=e)
    v1, _ = speed(part_motion(t, P, Q, event_tolerance=1e-8, velocity_tolerance=1e-5, **kw), t)
    v2, _ = speed(part_motion(t, P, Q, event_tolerance=1e-9, velocity_tolerance=1e-6, **kw), t)
    assert abs(v1) > 1e-3
    assert abs(v2 - v1) < 0.005 * abs(v2)


@pytest.mark.parametrize("A,e", [(0.05e-3, 0.0), (0.3e-3, 0.0), (1e-3, 0.0), (3e-3, 0.5)])
def test_phase_shares_sum_to_one(A, e):
    t = np.arange(0, 6 * T, 1e-5)
    P, Q = surface_loads(*rigid_throw(A, t), 0 * t, direction=-1)
    pm = part_motion(t, P, Q, mu_s=0.3, mu_k=0.3, restitution=e)
    for t0, t1 in ((t[0], t[-1]), (t[-1] - 3 * T, t[-1]), (1.3 * T, 2.1 * T)):
        sh = pm.shares(t0, t1)
        assert sh.shape == (len(PHASES),) and np.all(sh >= 0)
        assert sh.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(pm.segment_start) >= 0) and np.all(pm.w >= -1e-12)


def test_the_direction_mirrors_the_motion():
    t = np.arange(0, 6 * T, 1e-5)
    ax, ay = rigid_throw(1e-3, t)
    phi = 1e-3 * np.cos(W * t)
    st = ConveyingSettings(mu_s=0.3, mu_k=0.3)
    a = conveying(t, ax, ay[:, None], phi[:, None], T, st, direction=-1)
    b = conveying(t, -ax, ay[:, None], -phi[:, None], T, st, direction=+1)
    assert a.nodes[0].speed > 0.01
    assert a.nodes[0].speed == pytest.approx(b.nodes[0].speed, rel=1e-12)
    assert conveying(t, ax, ay[:, None], phi[:, None], T, st, direction=+1).nodes[0].speed < 0


def test_settings_are_checked():
    with pytest.raises(DesignError, match="conveying.mu_k"):
        ConveyingSettings(mu_s=0.2, mu_k=0.3)
    with pytest.raises(DesignError, match="conveying.restitution"):
        ConveyingSettings(restitution=1.0)
    with pytest.raises(DesignError, match="conveying.direction"):
        ConveyingSettings(direction="up")


def test_model_file_table_and_node_check(paper_design):
    from workbench.modelfile import ModelFileError, dumps_model, loads_model

    d = paper_design.with_changes(
        conveying=ConveyingSettings(
            mu_s=0.4, mu_k=0.35, inclination_deg=3.0, nodes=(1, 3, 5), restitution=0.2
        )
    )
    text = dumps_model(d)
    assert "[conveying]" in text
    assert loads_model(text, "rt.toml") == d
    with pytest.raises(ModelFileError, match=r"conveying.nodes\[1\]: node 9 does not exist"):
        loads_model(text.replace("nodes = [1, 3, 5]", "nodes = [1, 9]"), "bad.toml")
    with pytest.raises(ModelFileError, match="conveying.mu_k"):
        loads_model(text.replace("mu_k = 0.35", "mu_k = 0.5"), "bad.toml")


def test_a_runs_figures(paper_solve):
    """The paper's feeder: accelerations from Eq. 1, one part per node, a JSON-able document."""
    res = paper_solve
    c = conveying_of_run(res)
    assert [n.node for n in c.nodes] == [
        1,
        2,
        3,
        4,
        5,
    ] and c.direction == -1  # the throw carries parts towards -x
    # Eq. 1's accelerations at the samples agree with the motion's finite differences
    sim = res.simulation
    zdd = tray_accelerations(res.system, sim.z, sim.zdot, res.inversion.f)
    fd = np.gradient(sim.zdot[:, res.system.index("y3")], sim.t)
    i = res.system.index("y3")
    assert np.max(np.abs(zdd[100:-100, i] - fd[100:-100])) < 1e-3 * np.max(np.abs(fd))
    for n in c.nodes:
        assert sum(n.shares.values()) == pytest.approx(1.0, abs=1e-12)
    doc = json.loads(json.dumps(c.as_dict(), allow_nan=False))
    assert set(doc["nodes"]) == {f"node{k}" for k in range(1, 6)}
    assert doc["spread"] == pytest.approx(
        max(v["speed"] for v in doc["nodes"].values())
        - min(v["speed"] for v in doc["nodes"].values())
    )
    assert c.window[1] - c.window[0] == pytest.approx(3 * T, abs=1e-5)


def test_a_short_run_takes_its_whole_periods():
    t = np.arange(0, 2.5 * T, 1e-5)
    ax, ay = rigid_throw(1e-3, t)
    c = conveying(
        t, ax, ay[:, None], 0 * ay[:, None], T, ConveyingSettings(steady_periods=5), direction=-1
    )
    assert c.window[1] - c.window[0] == pytest.approx(2 * T, abs=1e-5)
    c = conveying(
        t[t < 0.5 * T],
        ax[t < 0.5 * T],
        ay[t < 0.5 * T, None],
        0 * ay[t < 0.5 * T, None],
        T,
        ConveyingSettings(),
        direction=-1,
    )
    assert c.window[0] == 0.0


def test_a_study_has_its_conveying_rows_in_the_json_and_the_cli(paper_study, paper_design, capsys):
    """Computed once in the run's record, then read: JSON per design, Table 2's row group, the
    CLI block."""
    from workbench.commands.solve import print_conveying
    from workbench.commands.study import print_table2
    from workbench.runs import attach_conveying, summarize_study

    rec = summarize_study(paper_design, paper_study)
    doc = rec["summary"]
    assert rec["status"] == "ok" and rec["timings"]["conveying_s"] > 0
    first = attach_conveying(paper_study.original)  # a frozen result: a new one, with them
    assert first.conveying is not None and attach_conveying(first) is first  # not recomputed
    doc = json.loads(json.dumps(doc, allow_nan=False))
    for which in ("original", "modified"):
        c = doc[which]["conveying"]
        assert set(c["nodes"]) == {f"node{k}" for k in range(1, 6)}
        for n in c["nodes"].values():
            assert sum(n["shares"].values()) == pytest.approx(1.0, abs=1e-12)
    rows = {r["key"]: r for r in doc["table2"] if r.get("group") == "conveying"}
    assert {"conveying_mean_speed", "conveying_spread", "conveying_speed_node3"} <= set(rows)
    r = rows["conveying_spread"]
    assert (
        r["original"] == doc["original"]["conveying"]["spread"]
        and r["modified"] == doc["modified"]["conveying"]["spread"]
    )
    assert r["variation_pct"] == pytest.approx(
        100 * (r["modified"] - r["original"]) / r["original"]
    )
    print_table2(doc["table2"])
    print_conveying(doc["original"]["conveying"], "conveying, original")
    out = capsys.readouterr().out
    assert "conveying speed spread [m/s]" in out and "conveying, original" in out and "node3" in out


def test_cli_solve_prints_and_writes_the_conveying_block(tmp_path, capsys):
    from pathlib import Path

    from workbench.cli import main

    model = Path(__file__).resolve().parents[3] / "models" / "paper-feeder.toml"
    text = model.read_text().replace("duration = 0.3 ", "duration = 0.15 ")
    text = text.replace("[conveying]\n", "[conveying]\nnodes = [2, 4]\n").replace(
        "mu_s = 0.3 ", "mu_s = 0.4 "
    )
    assert "nodes = [2, 4]" in text and "mu_s = 0.4" in text
    (tmp_path / "m.toml").write_text(text)
    assert main(["solve", str(tmp_path / "m.toml"), "--json", str(tmp_path / "s.json")]) == 0
    out = capsys.readouterr().out
    assert "conveying (a part at each node; mu_s 0.4, mu_k 0.3" in out
    doc = json.loads((tmp_path / "s.json").read_text())
    assert set(doc["conveying"]["nodes"]) == {"node2", "node4"} and doc["conveying"]["mu_s"] == 0.4
    assert "conveying_s" in doc["timings"]


def test_period_speeds_average_to_the_speed():
    t = np.arange(0, 6 * T + 5e-6, 1e-5)
    for A, periodic in ((0.1e-3, True), (0.5e-3, False)):
        ax, ay = rigid_throw(A, t)
        c = conveying(
            t, ax, ay[:, None], 0 * ay[:, None], T, ConveyingSettings(mu_s=0.4), direction=-1
        )
        n = c.nodes[0]
        assert len(n.period_speeds) == 3 and n.speed > 1e-3
        assert np.mean(n.period_speeds) == pytest.approx(n.speed, rel=1e-9)
        # stick-slip: periodic from the first stick on; sliding throughout: a slow transient
        assert (max(n.period_speeds) - min(n.period_speeds) < 1e-3 * n.speed) == periodic


def test_a_flight_is_the_ballistic_parabola_over_the_tray():
    """Vertical rigid tray Y sin(wt): from lift-off the part flies freely, w = y_part - y_tray
    with y_part the parabola from the tray's position and velocity at lift-off; it lands where
    that difference returns to zero."""
    Y = 0.5e-3
    t = np.arange(0, 3 * T, 1e-5)
    ay = -Y * W**2 * np.sin(W * t)
    P, Q = surface_loads(0 * t, ay, 0 * t)
    pm = part_motion(t, P, Q, mu_s=0.5, mu_k=0.4)
    tl = pm.first_flight
    i = int(np.flatnonzero(pm.segment_phase == 3)[0])
    t_land = pm.segment_start[i + 1]
    y0, v0 = Y * math.sin(W * tl), Y * W * math.cos(W * tl)
    sel = (t > tl) & (t < t_land)
    w_exact = y0 + v0 * (t[sel] - tl) - G / 2 * (t[sel] - tl) ** 2 - Y * np.sin(W * t[sel])
    assert w_exact.max() > 1e-4
    # the piecewise-linear interpolant of the acceleration: about (h w)^2 / 8 relative
    np.testing.assert_allclose(pm.w[sel], w_exact, rtol=0, atol=1e-5 * w_exact.max())
    # the landing: the parabola meets the tray again
    from scipy.optimize import brentq

    def gap(s):
        return y0 + v0 * (s - tl) - G / 2 * (s - tl) ** 2 - Y * math.sin(W * s)

    assert t_land == pytest.approx(brentq(gap, t[sel][np.argmax(w_exact)], t_land + 1e-4), abs=1e-7)


def test_importing_the_solver_compiles_and_loads_no_numba():
    """numba (and its compiled kernel) load at the first part's run, not with the solver."""
    import subprocess
    import sys

    code = (
        "import sys, workbench.solver.pipeline.solving, workbench.solver.analysis.conveying\n"
        "print('numba' in sys.modules,"
        " 'workbench.solver.analysis.conveying_kernel' in sys.modules)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.split() == ["False", "False"]


@pytest.mark.parametrize("Y, inclination", [(0.5e-3, 0.0), (0.5e-3, 8.0), (0.15e-3, 0.0)])
def test_the_throw_number_against_the_harmonic_formula(Y, inclination):
    """A harmonic vertical motion Y sin(wt): Gamma = Y w^2 / (g cos beta), the classical
    throw number; the part flies exactly when Gamma > 1."""
    t = np.arange(0, 6 * T + 5e-6, 1e-5)
    ay = -Y * W**2 * np.sin(W * t)
    st = ConveyingSettings(mu_s=0.5, mu_k=0.4, inclination_deg=inclination)
    c = conveying(t, 0 * t, ay, 0 * t, T, st)
    (node,) = c.nodes
    hand = Y * W**2 / (G * math.cos(math.radians(inclination)))
    # the samples every 1e-5 s catch the peak of sin to 1 - (w dt)^2 / 8 (6e-6)
    assert node.throw_number == pytest.approx(hand, rel=1e-5)
    assert (node.shares["flight"] > 0) == (hand > 1)
    assert c.as_dict()["nodes"]["node1"]["throw_number"] == node.throw_number


def test_the_paper_solves_throw_numbers_are_stored_and_printed(paper_solve, capsys):
    """The solve's conveying block holds Gamma per node; each node's Gamma from its own
    tray accelerations (an independent evaluation of -a_n / (g cos phi))."""
    from workbench.commands.solve import print_conveying
    from workbench.reports import solve_report
    from workbench.runs import attach_conveying
    from workbench.solver.analysis.conveying import tray_accelerations

    res = attach_conveying(paper_solve)
    doc = solve_report(res)
    sim, sys_ = res.simulation, res.system
    zdd = tray_accelerations(sys_, sim.z, sim.zdot, res.inversion.f)
    i0 = int(np.searchsorted(sim.t, res.conveying.window[0]))
    d = -1.0  # the paper's parts travel towards -x
    for k in range(1, 6):
        ax, ay = d * zdd[i0:, sys_.index("xt")], zdd[i0:, sys_.index(f"y{k}")]
        ph = d * sim.z[i0:, sys_.index(f"phi{k}")]
        a_n = -ax * np.sin(ph) + ay * np.cos(ph)
        hand = np.max(-a_n / (G * np.cos(ph)))
        assert doc["conveying"]["nodes"][f"node{k}"]["throw_number"] == pytest.approx(
            hand, rel=1e-9
        )
    print_conveying(doc["conveying"])
    out = capsys.readouterr().out
    assert "throw no." in out and "above 1 the part lifts off" in out
    g2 = doc["conveying"]["nodes"]["node2"]["throw_number"]
    assert f"{g2:.2f}" in out and g2 > 1
