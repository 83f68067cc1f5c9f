"""Any feeder, not just the paper's (issue 18): the redefinition's pole bound from the step,
the +-20 % variants of the paper's feeder, the generated family, and a refusal with a reason."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from workbench.modelfile import dumps_model, load_model, loads_model
from workbench.solver.inverse.internal import transmission_zeros
from workbench.solver.inverse.redefinition import RK4_REAL_LIMIT, integrator_pole_bound
from workbench.solver.model.assembly import assemble
from workbench.solver.model.family import random_feeder
from workbench.solver.model.reference import Reference
from workbench.solver.pipeline.solving import solve

pytestmark = pytest.mark.slow  # see pyproject: `pytest -m "not slow"`

ROOT = Path(__file__).resolve().parents[2]


def paper():
    return load_model(ROOT / "models" / "paper-feeder.toml")


def quick(d):
    """One admissible candidate suffices to show that a design solves."""
    return d


def variants():
    d = paper()
    out = []
    for f in (0.8, 1.2):
        out.append((f"EI x{f}", replace(d, beam=replace(d.beam, EI=d.beam.EI * f))))
        out.append((f"rhoA x{f}", replace(d, beam=replace(d.beam, rhoA=d.beam.rhoA * f))))
        out.append(
            (f"alpha x{f}", replace(d, damping=replace(d.damping, alpha=d.damping.alpha * f)))
        )
        out.append((f"beta x{f}", replace(d, damping=replace(d.damping, beta=d.damping.beta * f))))
        for s in d.supports:
            sup = tuple(
                replace(x, stiffness=x.stiffness * f) if x.name == s.name else x for x in d.supports
            )
            out.append((f"{s.name} x{f}", replace(d, supports=sup)))
        out.append(
            (
                f"leaf springs x{f}",
                replace(
                    d, actuators=tuple(replace(a, stiffness=a.stiffness * f) for a in d.actuators)
                ),
            )
        )
        out.append(
            (
                f"actuator masses x{f}",
                replace(d, actuators=tuple(replace(a, mass=a.mass * f) for a in d.actuators)),
            )
        )
    return out


def imposed_relative(res, last_period: bool) -> np.ndarray:
    """Error RMS of each imposed output over its desired RMS (whole run or last period), from
    the run."""
    t = res.simulation.t
    sel = (
        t >= t[-1] - Reference(res.design.reference).period + 1e-12
        if last_period
        else np.ones(len(t), bool)
    )
    out = []
    for o in res.design.outputs:
        e = res.desired[o][sel]
        z = res.simulation.z[sel, res.system.index(o)]
        out.append(np.sqrt(np.mean((e - z) ** 2)) / np.sqrt(np.mean(e**2)))
    return np.array(out)


# ------------------------------------------------------------------ the pole bound
def test_the_derived_pole_bound_follows_the_step():
    h = 1e-5
    assert integrator_pole_bound(h) == pytest.approx(0.9 * RK4_REAL_LIMIT / h)
    assert integrator_pole_bound(h / 2) == pytest.approx(2 * integrator_pole_bound(h))
    assert integrator_pole_bound(h / 2, "exact") == pytest.approx(
        2 * integrator_pole_bound(h, "exact")
    )
    # RK4's amplification at the bound on the real axis is below 1, and above 1 past the limit
    for z, stable in ((-0.9 * RK4_REAL_LIMIT, True), (-1.01 * RK4_REAL_LIMIT, False)):
        R = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
        assert (abs(R) <= 1) == stable
    with pytest.raises(ValueError, match="simulation.ts"):
        integrator_pole_bound(0.0)


def test_unset_bound_comes_from_the_step_and_halving_ts_doubles_it():
    d = paper()
    d = replace(d, redefinition=replace(d.redefinition, max_pole=None))
    got = []
    for ts in (1e-5, 5e-6):
        dd = replace(d, simulation=replace(d.simulation, ts=ts, duration=0.12))
        res = solve(dd)
        assert res.success, res.message
        assert res.redefinition.bound == "integrator"
        assert np.abs(res.redefinition.stabilized_poles).max() <= res.redefinition.max_pole
        got.append(res.redefinition.max_pole)
    assert got[1] == pytest.approx(2 * got[0])
    assert got[0] == pytest.approx(0.9 * RK4_REAL_LIMIT / 1e-5)


def test_new_settings_round_trip_through_the_model_file():
    d = paper()
    for rd in (
        replace(d.redefinition, max_pole=None, fallback="none", steady_tolerance=0.02),
        d.redefinition,
    ):
        back = loads_model(dumps_model(replace(d, redefinition=rd)))
        assert back.redefinition == rd


# ------------------------------------------------------------------ the paper's feeder, edited
@pytest.mark.parametrize("name,design", variants(), ids=[n for n, _ in variants()])
def test_every_20_percent_variant_of_the_paper_feeder_solves(name, design):
    res = solve(quick(design))
    assert res.success, f"{name}: {res.message}"
    red = res.redefinition
    # the zeros are assigned (no fallback), the whole run within 1 % of the desired RMS
    assert not red.fallback and red.zeros, f"{name}: {red.message}"
    assert imposed_relative(res, last_period=False).max() <= 0.01
    fastest = float(np.abs(red.stabilized_poles).max())
    assert fastest <= red.max_pole
    if fastest > design.redefinition.max_pole:
        # the set bound was relaxed to the integrator's: the result says so, with the figure
        assert red.bound.startswith("integrator") and "could not be met" in red.message
        assert red.max_pole == pytest.approx(integrator_pole_bound(design.simulation.ts))
    else:
        assert red.bound == "set"
    assert imposed_relative(res, last_period=True).max() <= design.redefinition.steady_tolerance


@pytest.mark.parametrize("model", ["paper-feeder", "feeder-6x3", "long-feeder-8x2"])
def test_the_shipped_feeders_keep_the_assigned_output(model):
    res = solve(load_model(ROOT / "models" / f"{model}.toml"))
    red = res.redefinition
    assert res.success and not red.fallback and red.drive == "motion", red.message
    assert imposed_relative(res, last_period=False).max() <= 0.01


# ------------------------------------------------------------------ the generated family
SMALL = dict(elements=(4, 6), actuators=(2, 3))


@pytest.mark.parametrize("seed", [1, 3, 5, 6, 7])
def test_generated_feeders_solve_within_the_steady_target(seed):
    d = random_feeder(seed, **SMALL)
    d = quick(replace(d, simulation=replace(d.simulation, integrator="exact")))
    events = []
    res = solve(d, progress=events.append)
    assert res.success, res.message
    if res.redefinition.fallback:
        # the fallback is announced to the progress listener, with the reason
        assert events[-1]["stage"] == "fallback" and "collocated fallback" in events[-1]["text"]
    rel = imposed_relative(res, last_period=True)
    assert rel.max() <= 0.05, (res.message, rel)
    # and over the whole run from rest, start-up included
    assert imposed_relative(res, last_period=False).max() <= 0.05, res.message
    if res.redefinition.drive == "motion":
        # the exact periodic motion drives eta~ (the assigned output or the collocated
        # fallback): exact in steady state, prediction ~0, run ~0
        assert (
            np.nanmax(res.redefinition.predicted_rms)
            <= 1e-9 * np.abs(Reference(d.reference).gains(d.outputs)).max()
        )
        if res.redefinition.drive_harmonics is None:  # every harmonic: exact in steady state
            assert rel.max() <= 1e-3
        assert (
            res.redefinition.internal.regular and res.redefinition.stabilized_poles.real.max() < 0
        )


def test_a_feeder_rk4_cannot_follow_is_refused_before_the_search_with_the_step_that_would():
    d = random_feeder(0, **SMALL)
    d = replace(
        d, simulation=replace(d.simulation, integrator="rk4")
    )  # the family verifies with the exact one
    res = solve(d)
    assert not res.success and res.redefinition is None
    assert "too long for the feeder model" in res.message and "integrator = 'exact'" in res.message
    ts_ok = float(res.message.split("use ts <= ")[1].split(" s")[0])
    A, _ = assemble(d).state_space()
    z = ts_ok * np.linalg.eigvals(A)
    assert np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24).max() <= 1.0


def test_an_undamped_feeder_has_no_stabilizing_redefinition_and_is_refused_with_the_reason():
    d = random_feeder(1, **SMALL)
    d = replace(
        d,
        damping=replace(d.damping, alpha=0.0, beta=0.0),
        redefinition=replace(d.redefinition),
        simulation=replace(d.simulation, integrator="exact"),
    )
    # independent check of the premise: without damping the zeros of a position output come
    # in pairs +-s, so none of them can all be stable
    zs = transmission_zeros(assemble(d), assemble(d).selection(d.outputs))
    assert np.max(zs.real) > 0
    res = solve(d)
    assert not res.success
    assert "no stabilizing redefinition" in res.message and "undamped" in res.message
