"""Original against modified: Table 1 and Table 2 (the study) and the dsm/study documents."""

import json

import numpy as np
import pytest

from workbench.cli import main
from workbench.reports import dsm_report, solve_report
from workbench.solver.dsm.study import run_study
from workbench.solver.dsm.tables import table2


@pytest.fixture(scope="module")
def study(paper_study):
    return paper_study


def test_study_runs_both_designs_and_tabulates(study):
    assert study.success, (study.original.message, study.modified.message)
    keys = [r["key"] for r in study.table2]
    for k in (
        "max_e_yt",
        "max_e_eta",
        "max_e_yni",
        "max_e_phi",
        "rms_y2",
        "rms_y4",
        "rms_xt",
        "max_y1",
        "rms_y3",
        "rms_f1",
        "avg_rms_f",
    ):
        assert k in keys
    for r in study.table2:
        assert (r["paper_original"] is not None) == (
            r["key"] in study.original.design.published_table2
        )
        if r["original"] != 0:
            assert r["variation_pct"] == pytest.approx(
                100 * (r["modified"] - r["original"]) / abs(r["original"])
            )
        else:  # no change from zero is 0 %, a change from zero has no percentage
            assert r["variation_pct"] == (0.0 if r["modified"] == 0 else None)
    t1 = {r["name"]: r for r in study.table1}
    assert (
        t1["ma1"]["original"] == 23.0 and t1["ma1"]["lower"] == 18.0 and t1["kx"]["upper"] == 7.2e5
    )
    for r in study.table1:
        assert r["lower"] - 1e-9 <= r["modified"] <= r["upper"] + 1e-9


def test_modification_makes_the_tray_more_uniform(study):
    """The rows our modified design improves, as measured (see the issue note for the rest).

    In steady running (the last period) the modification meets the issue's figures
    (-40 % e_yt, -40 % e_yni, -35 % e_phi); over the whole run from rest the maxima fall at
    the modified tray's start-up, which varies with the redefinition found (-36 to -50 %
    on e_yt), so the whole-run rows are held to less.
    """
    rows = {r["key"]: r for r in study.table2}
    assert rows["last_max_e_yt"]["variation_pct"] <= -40
    assert rows["last_max_e_yni"]["variation_pct"] <= -40
    assert rows["last_max_e_phi"]["variation_pct"] <= -35
    for k in (
        "max_e_yt",
        "max_e_yni",
        "max_e_phi",
        "rms_y1",
        "rms_y5",
        "max_y1",
        "max_y5",
        "max_y3",
    ):
        assert rows[k]["modified"] < rows[k]["original"], k
    assert rows["max_e_yni"]["variation_pct"] < -30 and rows["max_e_yt"]["variation_pct"] < -30
    # the steady-state non-uniformity over the coordinates of interest falls too
    d = {r["design"]: r for r in study.distance if r["method"] == "causal"}
    assert d["modified"]["nonuniformity_rms"] < 0.7 * d["original"]["nonuniformity_rms"]


@pytest.fixture(scope="module")
def imposed_study(paper_imposed, shared_store):
    from workbench.forking import fork_spawn

    return run_study(paper_imposed, spawn=fork_spawn, cache=shared_store)


def test_the_imposed_rows_worsen_because_the_modification_raises_the_floor(imposed_study):
    """Why, with the static part imposed, the imposed rows do not improve as the paper's do: k_x
    at its upper bound turns the RHP zero towards the desired motion, so the least imposed
    error any causal forces from rest leave grows several times; the causal run stays within
    a few times its floor."""
    rows = {r["key"]: r for r in imposed_study.table2}
    assert rows["floor_e_eta"]["modified"] > 5 * rows["floor_e_eta"]["original"]
    for which in ("original", "modified"):
        assert (
            rows["floor_e_eta"][which]
            <= rows["rms_e_eta"][which]
            <= 10 * rows["floor_e_eta"][which]
        ), which


def test_study_document_follows_spec(study, paper_design):
    doc = dsm_report(paper_design, study.dsm)
    doc["original"], doc["modified"] = solve_report(study.original), solve_report(study.modified)
    doc = json.loads(json.dumps(doc, allow_nan=False))
    assert set(doc["parameters"]["ma1"]) >= {"original", "modified", "lower", "upper"}
    assert doc["dsm"]["cost_final"] < doc["dsm"]["cost_initial"]
    assert [s["lambda"] for s in doc["dsm"]["steps"] if s["stage"] == "homotopy"] == pytest.approx(
        np.linspace(0, 1, 11)
    )
    assert [s["stage"] for s in doc["dsm"]["steps"]][-1] == "forces"
    assert "errors" in doc["modified"] and "summary" in doc["original"]


def test_cli_dsm(tmp_path, capsys):
    from pathlib import Path

    out = tmp_path / "d.json"
    model = Path(__file__).resolve().parents[3] / "models" / "paper-feeder.toml"
    assert main(["dsm", str(model), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Table 1" in text and "homotopy step 10" in text
    doc = json.loads(out.read_text())
    assert doc["dsm"]["cost_final"] <= doc["dsm"]["cost_at_paper_values"]


def test_a_spawned_half_gives_the_sequential_numbers(study, paper_design):
    """The modified design solved through ``spawn`` (here a forked process): the same figures
    as the sequential study's, and ``spawn`` was asked for exactly that half."""
    from workbench.forking import fork_spawn

    asked = []

    def spawn(fn, *args):
        asked.append(next(a for a in args if hasattr(a, "beam")))  # the design of that half
        return fork_spawn(fn, *args)

    from workbench.forking import when_parent_idle
    from workbench.solver.inverse.redefinition import RedefinitionCache
    from workbench.solver.pipeline.solving import solve

    # with a cache that holds the original only (a solve of it first), so that this process is
    # soon idle and the helper's redefinition runs its starts two at a time
    # (``when_parent_idle``: the start it asked for before then forks at the next poke)
    cache = RedefinitionCache()
    solve(paper_design, cache=cache)
    par = run_study(paper_design, spawn=spawn, cache=cache, starts_spawn=when_parent_idle)
    assert par.original.redefinition.cached and not par.modified.redefinition.cached
    # the DSM's other objective (beside this process's), then the modified design's half
    assert asked[-1] == par.dsm.design
    assert [a.dsm.objective for a in asked[:-1]] == [
        o for o in ("eq21", "uniformity") if o != paper_design.dsm.objective
    ]
    a = {r["key"]: (r["original"], r["modified"]) for r in par.table2}
    b = {r["key"]: (r["original"], r["modified"]) for r in study.table2}
    assert a.keys() == b.keys()
    for k in a:
        assert a[k] == pytest.approx(b[k], rel=1e-12, abs=0.0), k
    np.testing.assert_array_equal(study.modified.inversion.f, par.modified.inversion.f)


def test_floor_tradeoff_trades_uniformity_for_imposed_tracking(
    paper_imposed, imposed_study, shared_store
):
    """Unbounded (the paper's Eq. 21 design) against a floor at most twice the original's:
    the bound holds and costs uniformity; the imposed tracking it buys is now small, since the
    assigned output's start-up from rest sits several times above the floor on both."""
    from workbench.forking import fork_spawn
    from workbench.solver.dsm.study import floor_tradeoff

    # as the CLI and the worker run it: the second bound's DSM in a forked helper, here the
    # unbounded one, whose modification is the study's (computed apart); every search's result
    # a cold one, from the suite's store (the original and the unbounded design: the study's)
    bounded, free = floor_tradeoff(paper_imposed, [2.0, None], spawn=fork_spawn, cache=shared_store)
    assert free["success"] and bounded["success"]
    dsm = imposed_study.dsm
    assert free["p"] == {n: float(v) for n, v in zip(dsm.names, dsm.p, strict=True)}
    assert bounded["floor_ratio"] <= 2.0 * (1 + 1e-6) < 5 < free["floor_ratio"]
    assert free["variation_pct"]["last_max_e_yt"] < bounded["variation_pct"]["last_max_e_yt"] < -10
    assert bounded["variation_pct"]["rms_e_eta"] < free["variation_pct"]["rms_e_eta"]
    assert bounded["dsm_cost"] > free["dsm_cost"]
    # the unbounded row is the study's own Table 2, to the last bit
    t2 = {row["key"]: row for row in imposed_study.table2}
    assert free["variation_pct"] == {k: t2[k]["variation_pct"] for k in free["variation_pct"]}


def test_a_tradeoffs_solves_keep_their_figures_and_are_kept_with_their_cache(paper_solve):
    """A trade-off's solves carry their figures without their series (Table 2 from them is
    the full solves' to the last bit, in a small fraction of the bytes); they are kept with
    the cache the caller keeps, and another cache does not see them."""
    import pickle

    from workbench.solver.dsm.study import _figures, _recall, _remember
    from workbench.solver.inverse.redefinition import RedefinitionCache

    light = _figures(paper_solve)
    assert table2(light, light) == table2(paper_solve, paper_solve)
    assert len(pickle.dumps(light)) < 0.05 * len(pickle.dumps(paper_solve))
    mine, other = RedefinitionCache(), RedefinitionCache()
    _remember(mine, paper_solve.design, paper_solve)
    assert table2(_recall(mine, paper_solve.design), light) == table2(light, light)
    assert _recall(other, paper_solve.design) is None and _recall(None, paper_solve.design) is None


def test_our_modification_does_as_well_as_the_papers_table_1_design(study, paper_design):
    """The paper's own Table-1 changes, run through our model and chain, against our DSM's:
    the tray's uniformity in steady running agrees within 5 %, so Table 2's gaps to the
    paper are the model's and the redefinition's, not the DSM's."""
    from workbench.solver.dsm.tables import table2
    from workbench.solver.pipeline.solving import solve

    paper_mod = solve(
        paper_design.with_modification([v.paper or 0.0 for v in paper_design.dsm.variables])
    )
    ours = {r["key"]: r["modified"] for r in study.table2}
    theirs = {r["key"]: r["modified"] for r in table2(study.original, paper_mod, published={})}
    for k in ("last_max_e_yt", "last_max_e_yni", "last_max_e_phi"):
        assert ours[k] <= 1.05 * theirs[k], (k, ours[k], theirs[k])
    assert (
        study.modified.steady["nonuniformity_rms"] <= 1.05 * paper_mod.steady["nonuniformity_rms"]
    )


def test_y3_is_set_by_the_design_once_the_imposed_outputs_track(imposed_study, paper_imposed):
    """Why the static part must not be imposed: with the imposed outputs tracked exactly in
    steady state (the periodic inverse) the non-imposed motion is fixed by the mechanics, and
    both our modification and the paper's Table-1 one move y3 further from the desired motion
    than the original does (a static bend), while y1 and y5 come much closer."""
    study, paper_design = imposed_study, paper_imposed
    from workbench.solver.pipeline.solving import solve

    paper_mod = paper_design.with_modification([v.paper or 0.0 for v in paper_design.dsm.variables])
    orig = solve(paper_design, method="periodic").steady["errors_rms"]
    for des in (study.dsm.design, paper_mod):
        e = solve(des, method="periodic").steady["errors_rms"]
        assert e["y3"] > 1.3 * orig["y3"]
        assert e["y1"] < 0.5 * orig["y1"] and e["y5"] < 0.5 * orig["y5"]


def test_the_papers_chain_reproduces_table_2_with_the_zero_mean_soft_start(study, paper_design):
    """The paper's file (static part free, 3-period soft start), causal chain: max e_yt,
    e_yni, e_phi cut by at least 42 % (paper 49 / 50 / 46 %; the modified design's exact
    periodic inverse gives -43.1 %, which the chain reaches with its imposed outputs tracked
    to a micrometre), e_y3 RMS by at least 55 % (paper 80 %), every y1/y3/y5 row improves,
    and every imposed RMS of both designs stays within the paper's original figures."""
    assert paper_design.reference.static == "free" and paper_design.reference.soft_start_periods > 0
    rows = {r["key"]: r for r in study.table2}
    for k in ("max_e_yt", "max_e_yni", "max_e_phi"):
        assert rows[k]["variation_pct"] <= -42, (k, rows[k]["variation_pct"])
    assert rows["rms_y3"]["variation_pct"] <= -55
    for lab in ("y1", "y3", "y5"):
        for kind in ("rms", "max"):
            assert rows[f"{kind}_{lab}"]["modified"] < rows[f"{kind}_{lab}"]["original"], (
                kind,
                lab,
            )
    for o in paper_design.outputs:
        for which in ("original", "modified"):
            assert rows[f"rms_{o}"][which] <= paper_design.published_table2[f"rms_{o}"][0], (
                o,
                which,
            )
    # the static offset row: a zero-mean motion leaves none in steady state
    assert rows["static_offset_yt"]["original"] == 0 and rows["static_offset_yt"]["modified"] == 0


def test_the_exact_periodic_inverse_vibration_falls_on_the_table_1_design(paper_design):
    """Steady vibration (static part removed) of the non-imposed nodes under the exact periodic
    inverse: the paper's Table-1 design cuts y3 by more than half and y1, y5 by about half
    (SPEC §2; it was the static bend that made y3 look worse)."""
    from workbench.solver.pipeline.solving import solve

    mod = paper_design.with_modification([v.paper or 0.0 for v in paper_design.dsm.variables])
    o = solve(paper_design, method="periodic").steady["vibration_rms"]
    m = solve(mod, method="periodic").steady["vibration_rms"]
    assert m["y3"] < 0.5 * o["y3"]
    assert m["y1"] < 0.6 * o["y1"] and m["y5"] < 0.6 * o["y5"]


def test_the_dsm_objectives_side_by_side_give_the_sequential_choice(study, paper_design):
    """``select_modification`` with the second objective in a forked helper: the same
    candidates, measures and winner as one after the other (the study fixture's)."""
    from workbench.forking import fork_spawn
    from workbench.solver.dsm.selection import select_modification

    dsm, record = select_modification(paper_design, spawn=fork_spawn)
    np.testing.assert_array_equal(dsm.p, study.dsm.p)
    mine = {k: v for k, v in record.items() if k in ("candidates", "winner", "original")}
    theirs = {k: v for k, v in study.selection.items() if k in mine}
    assert mine == theirs and len(record["candidates"]) == 2


def _claim_all(claims):
    import time

    out = []
    for i in claims:
        out.append(i)
        time.sleep(0.002)  # both processes claim while the other does
    return out


def test_a_tradeoffs_bounds_are_claimed_once_each_by_this_process_and_its_helper():
    """The trade-off's claims: a forked helper and this process draw from one pipe, every
    index once, each in the order given; an inline helper (run when asked) finds none left."""
    from workbench.forking import _InlineHandle, fork_spawn
    from workbench.solver.dsm.study import _Claims

    order = [7, 3, 0, 5, 1, 6, 2, 4, 300]
    claims = _Claims(order)
    helper = fork_spawn(_claim_all, claims)
    mine = _claim_all(claims)
    theirs = helper.result()
    claims.close()
    assert sorted(mine + theirs) == sorted(order)  # none twice, none lost
    assert mine == [i for i in order if i in mine] and theirs == [i for i in order if i in theirs]
    claims = _Claims(order)
    late = _InlineHandle(_claim_all, (claims,))
    assert _claim_all(claims) == order and late.result() == []
    claims.close()


class _DeadHelper:
    """A helper that claims the first bound and dies before giving it back."""

    def __init__(self, fn, *args):
        self.took = next(iter(args[3]), None)  # _bounds_work's claims

    def result(self):
        return [], [], None

    def parent_idle(self):
        pass

    def cancel(self):
        pass


def test_what_a_dead_helper_claimed_is_computed_here(paper_design):
    """A trade-off whose helper claimed a bound and died still has every row, the same as one
    computed in this process alone."""
    from dataclasses import replace

    from workbench.solver.dsm.study import floor_tradeoff
    from workbench.solver.inverse.redefinition import RedefinitionCache

    d = paper_design.with_changes(
        dsm=replace(paper_design.dsm, homotopy_steps=2),
        simulation=replace(paper_design.simulation, duration=0.15),
    )
    helpers = []

    def spawn(fn, *args):
        helpers.append(_DeadHelper(fn, *args))
        return helpers[-1]

    rows = floor_tradeoff(d, [1.2], spawn=spawn, cache=RedefinitionCache())
    alone = floor_tradeoff(d, [1.2], cache=RedefinitionCache())
    assert helpers and helpers[0].took is not None
    for row in rows + alone:
        row.pop("seconds")
    assert rows == alone and all(r["success"] for r in rows)
