"""The redefinition's cache, warm starts and progress events (issue 14).

A design seen is returned from the cache with the cold solve's forces; an edited design is
searched from the previous fictitious output and its candidates, in far fewer evaluations,
and tracks and drives about as well as a cold solve; progress reaches its callback.
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from workbench.forking import fork_spawn
from workbench.modelfile import load_model
from workbench.runs import execute
from workbench.solver.assembly import assemble
from workbench.solver.pipeline import solve
from workbench.solver.redefinition import RedefinitionCache, redefinition_key

MODELS = Path(__file__).resolve().parents[2] / "models"


def imposed_rms(r):
    return np.array(
        [
            np.sqrt(np.mean((r.desired[o] - r.simulation.z[:, r.system.index(o)]) ** 2))
            for o in r.design.outputs
        ]
    )


def force_rms(r):
    return np.sqrt(np.mean(r.inversion.f**2, axis=0))


def edited(design, factor, actuator=1):
    """The design with one leaf spring's stiffness scaled (a one-parameter edit)."""
    acts = list(design.actuators)
    acts[actuator] = replace(acts[actuator], stiffness=acts[actuator].stiffness * factor)
    return replace(design, actuators=tuple(acts))


@pytest.fixture(scope="module")
def cold_with_cache(paper_design):
    cache = RedefinitionCache()
    events = []
    record = execute(paper_design, "solve", cache=cache, progress=events.append)
    return cache, record, events


def test_a_design_seen_is_not_solved_again_and_gives_the_cold_forces(
    paper_design, paper_solve, cold_with_cache
):
    cache, record, _ = cold_with_cache
    assert record.status == "ok" and cache.misses == 1 and len(cache) == 1
    # the first solve through the cache is the plain cold one (its starts run two at a time:
    # the same result as the sequential search of the fixture)
    first = cache.last
    assert not first.cached and first.warm_starts == 0
    np.testing.assert_array_equal(first.S_tilde, paper_solve.redefinition.S_tilde)
    # the same content (the model file read again: new objects) is a hit, with the same forces
    again = solve(load_model(MODELS / "paper-feeder.toml"), cache=cache)
    assert (
        again.redefinition.cached
        and cache.hits == 1
        and again.redefinition.evaluations == first.evaluations
    )
    np.testing.assert_array_equal(again.inversion.f, paper_solve.inversion.f)
    np.testing.assert_array_equal(again.simulation.z, paper_solve.simulation.z)
    assert len(first.candidate_maps) == len(first.candidates)


def test_the_key_follows_the_content(paper_design):
    s = assemble(paper_design)
    S = s.selection(paper_design.outputs)
    args = (1.0, np.ones(3), np.ones(4), {"sigma": 30.0})
    k = redefinition_key(s, S, *args, context=(paper_design.reference, 0.3))
    assert k == redefinition_key(
        assemble(load_model(MODELS / "paper-feeder.toml")),
        S.copy(),
        *args,
        context=(paper_design.reference, 0.3),
    )
    assert k != redefinition_key(
        assemble(edited(paper_design, 1 + 1e-12)), S, *args, context=(paper_design.reference, 0.3)
    )
    assert k != redefinition_key(
        s, S, *args[:3], {"sigma": 30.000001}, context=(paper_design.reference, 0.3)
    )
    assert k != redefinition_key(s, S, *args, context=(paper_design.reference, 0.6))
    ref2 = replace(paper_design.reference, samples_t=(0.0, 1.0), samples_h=(0.0, 1e-3))
    assert k != redefinition_key(s, S, *args, context=(ref2, 0.3))


def test_progress_reports_starts_rounds_and_the_choice(cold_with_cache):
    _, _, events = cold_with_cache
    stages = [e["stage"] for e in events]
    assert (
        stages[0] == "start" and stages[-1] == "done" and "round" in stages and "select" in stages
    )
    fractions = [e["fraction"] for e in events]
    assert (
        all(0.0 <= f <= 1.0 for f in fractions)
        and fractions == sorted(fractions)
        and fractions[-1] == 1.0
    )
    assert all(isinstance(e["text"], str) and e["text"] for e in events)
    # never more than 100 evaluations between two events, but for a start that ran in the
    # helper beside the one reported (execute runs a lone solve's starts two at a time)
    with_ev = [e for e in events if "evaluations" in e]
    for prev, e in zip(with_ev, with_ev[1:], strict=False):
        assert e["evaluations"] - prev["evaluations"] <= 101 or "beside" in e["text"], e["text"]


def test_an_edit_starts_warm_and_stays_as_good_as_a_cold_solve(paper_design, paper_solve):
    cache = RedefinitionCache()
    cache.last = paper_solve.redefinition  # as after a cold solve of the unedited design
    d2 = edited(
        paper_design, 1.01
    )  # a 1 % edit of a leaf spring (5 % leaves the warm candidates behind: cold starts too)
    warm = solve(d2, cache=cache)
    cold = solve(d2)
    assert warm.success and cold.success
    rw, rc = warm.redefinition, cold.redefinition
    assert rw.warm_starts >= 1 and not rw.cached
    # with the soft-started reference the cold search needs fewer evaluations (541 measured)
    # and the warm one about 240
    assert rw.evaluations < rc.evaluations / 2
    # imposed errors and forces about those of the cold solve (its multi-start lands in one
    # of several equally good optima: the README's "best forces from rest")
    assert np.all(imposed_rms(warm) <= 1.25 * imposed_rms(cold))
    # the warm solve continues the previous design's choice, so its forces move a little from
    # the unedited design's; a cold solve may land in another optimum (with the soft-started
    # reference its least-force candidate needed 0.6x these forces: see issue 14's note)
    assert np.all(np.abs(force_rms(warm) / force_rms(paper_solve) - 1) <= 0.25)
    # and the edited design is now in the cache
    again = solve(d2, cache=cache)
    assert again.redefinition.cached
    np.testing.assert_array_equal(again.inversion.f, warm.inversion.f)


class _NoScoreCache(RedefinitionCache):
    """A warm cache that does not hand on the previous choice's score: every warm start then
    runs and the tie rule chooses among them (the search before the early stop)."""

    def last_score(self):
        return None


def test_an_edit_that_keeps_the_previous_choice_runs_no_other_start(paper_design, paper_solve):
    """The first warm start (the previous choice, continued) tracks within the tolerance of its
    score there: it is taken at once, and it is what running every warm start chooses too."""
    d2 = replace(paper_design, beam=replace(paper_design.beam, EI=paper_design.beam.EI * 1.01))
    quick, full = RedefinitionCache(), _NoScoreCache()
    quick.last = full.last = paper_solve.redefinition
    a, b = solve(d2, cache=quick), solve(d2, cache=full)
    ra, rb = a.redefinition, b.redefinition
    assert ra.warm_starts == rb.warm_starts >= 2
    previous = paper_solve.redefinition.candidates[paper_solve.redefinition.chosen]["score"]
    tol = paper_design.redefinition.score_tolerance
    assert len(ra.candidates) == 1 and ra.chosen == 0
    assert ra.candidates[0]["score"] <= (1 + tol) * previous
    assert len(rb.candidates) >= 2 and ra.evaluations < rb.evaluations
    np.testing.assert_array_equal(ra.S_tilde, rb.S_tilde)
    np.testing.assert_array_equal(a.inversion.f, b.inversion.f)
    # the cold search anchors on its own choice; the continued choice carries that anchor on
    assert paper_solve.redefinition.anchor_score == previous
    assert ra.anchor_score == previous
    # a chain of edits cannot drift by the tolerance each time: against an anchor that the
    # warm candidates all miss, every warm start runs and the cold starts too, and the
    # choice then anchors afresh on its own score
    drifted = RedefinitionCache()
    drifted.last = replace(paper_solve.redefinition, anchor_score=previous / 10)
    rc = solve(d2, cache=drifted).redefinition
    assert len(rc.candidates) >= len(rb.candidates) + paper_design.redefinition.candidates
    assert rc.anchor_score == rc.candidates[rc.chosen]["score"]
    assert rc.candidates[rc.chosen]["score"] <= (1 + tol) * min(c["score"] for c in rc.candidates)


def test_a_negligible_edit_of_the_long_feeder_keeps_its_figures(long_design, long_solve):
    cache = RedefinitionCache()
    cache.last = long_solve.redefinition
    warm = solve(edited(long_design, 1 + 1e-6), cache=cache)
    assert warm.success and warm.redefinition.warm_starts >= 1
    assert warm.redefinition.evaluations < long_solve.redefinition.evaluations / 3
    assert np.all(imposed_rms(warm) <= 1.25 * imposed_rms(long_solve))
    assert np.all(force_rms(warm) <= 1.25 * force_rms(long_solve))


def test_cli_solve_prints_the_progress_on_stderr(capsys, no_store):
    from workbench.cli import main

    assert main(["solve", str(MODELS / "paper-feeder.toml"), "--progress"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) >= 4 and all(line.startswith("workbench solve: redefinition: ") for line in err)
    assert "done" in err[-1]


def test_starts_two_at_a_time_give_the_sequential_result(paper_design, paper_solve):
    par = solve(paper_design, spawn=fork_spawn)  # the next start in a forked helper
    assert par.redefinition.evaluations == paper_solve.redefinition.evaluations
    np.testing.assert_array_equal(par.redefinition.S_tilde, paper_solve.redefinition.S_tilde)
    np.testing.assert_array_equal(par.inversion.f, paper_solve.inversion.f)


class _ThreadSpawn:
    """A spawn of the convention ``spawn(fn, *args) -> handle``, ``handle.result()``: a
    thread (not a forked process), so the test sees the search's use of ``spawn`` alone."""

    def __init__(self):
        self.calls = 0

    def __call__(self, fn, *args):
        import threading

        self.calls += 1
        out = {}

        def run():
            try:
                out["value"] = fn(*args)
            except BaseException as exc:  # noqa: BLE001 - handed back by result()
                out["error"] = exc

        th = threading.Thread(target=run)
        th.start()

        class Handle:
            def result(self):
                th.join()
                if "error" in out:
                    raise out["error"]
                return out["value"]

        return Handle()


def _search_inputs(design):
    from workbench.solver import Reference
    from workbench.solver.partition import output_map, partition

    s = assemble(design)
    part = partition(s)
    actual = output_map(part, s.selection(design.outputs))
    ref = Reference(design.reference)
    rd = design.redefinition
    return (
        s,
        part,
        actual,
        ref.omega,
        ref.gains(design.outputs),
        ref.shape_coefficients(rd.harmonics),
    )


def test_a_spawned_start_gives_the_inline_result_and_the_settings_object_is_used(paper_design):
    from workbench.solver.redefinition import output_redefinition

    args = _search_inputs(paper_design)
    rd = replace(paper_design.redefinition, candidates=3)  # three: a start runs beside another
    inline = output_redefinition(*args, rd, max_pole=5e4)
    spawn = _ThreadSpawn()
    beside = output_redefinition(*args, rd, max_pole=5e4, spawn=spawn)
    assert inline.success and beside.success and spawn.calls >= 1
    assert beside.evaluations == inline.evaluations
    np.testing.assert_array_equal(beside.S_tilde, inline.S_tilde)
    # a setting reaches the search through the object: another margin, other poles
    other = output_redefinition(*args, replace(rd, sigma=60.0, candidates=1), max_pole=5e4)
    assert other.stabilized_poles.real.max() <= -60.0 < inline.stabilized_poles.real.max()


def test_an_unset_pole_bound_is_refused_with_the_field(paper_design):
    from workbench.solver.redefinition import output_redefinition

    rd = replace(paper_design.redefinition, max_pole=None)
    with pytest.raises(ValueError, match="redefinition.max_pole"):
        output_redefinition(*_search_inputs(paper_design), rd)


def test_a_study_seen_again_takes_both_redefinitions_from_the_cache(paper_design, paper_study):
    from workbench.solver.study import cached_selection, run_study

    def cached_dsm(design, cache):
        return cached_selection(design, cache)[0]

    cache = RedefinitionCache()
    from workbench.forking import fork_spawn

    first = run_study(paper_design, cache=cache, spawn=fork_spawn)  # modified half forked
    orig, mod = cache.view("study original"), cache.view("study modified")
    # both designs stored (the helper's entry travelled back), each line's own last one
    assert len(cache) == 2 and orig.last is not None and mod.last is not None
    assert not first.original.redefinition.cached and not first.modified.redefinition.cached
    # an empty cache changes nothing: the forces of the study without one
    np.testing.assert_array_equal(first.original.inversion.f, paper_study.original.inversion.f)
    np.testing.assert_array_equal(first.modified.inversion.f, paper_study.modified.inversion.f)
    assert len(cache.modifications) == 1  # and the DSM's selection, by the design's content
    again = run_study(paper_design, cache=cache)
    assert again.original.redefinition.cached and again.modified.redefinition.cached
    assert orig.hits == 1 and mod.hits == 1
    assert again.dsm is first.dsm and again.selection == first.selection
    np.testing.assert_array_equal(first.dsm.p, paper_study.dsm.p)  # as computed alone
    edited = paper_design.with_floor_ratio(1e6)  # another design: its own DSM
    assert cached_dsm(edited, cache) is not first.dsm and len(cache.modifications) == 2
    np.testing.assert_array_equal(again.modified.inversion.f, first.modified.inversion.f)
    assert [r["key"] for r in again.table2] == [r["key"] for r in first.table2]
    for a, b in zip(again.table2, first.table2, strict=True):
        assert a["modified"] == b["modified"] and a["original"] == b["original"]
