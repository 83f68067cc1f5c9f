"""The executor protocol: inline_spawn is a Handle, and the solver cancels what it spawned when
the work beside it fails (no probing of the handles)."""

from types import SimpleNamespace

import pytest

from workbench.solver.pipeline.executor import Handle, Inline, inline_spawn


def test_inline_spawn_is_a_handle_computed_at_result():
    calls = []

    def work(x):
        calls.append(x)
        return 2 * x

    h = inline_spawn(work, 21)
    assert isinstance(h, Handle) and isinstance(h, Inline)
    assert calls == []  # nothing before result()
    h.parent_idle()
    assert h.result() == 42 and calls == [21]
    h.cancel()  # nothing to stop: a no-op

    def boom():
        raise ValueError("bad")

    with pytest.raises(ValueError, match="bad"):
        inline_spawn(boom).result()


def test_an_object_without_cancel_is_no_handle():
    class ResultOnly:
        def result(self):
            return 1

    assert not isinstance(ResultOnly(), Handle)


class _Recorded:
    """A handle that never computes and records what it was told."""

    def __init__(self, fn, args):
        self.fn, self.args, self.told = fn, args, []

    def result(self):
        raise AssertionError("not expected")

    def cancel(self):
        self.told.append("cancel")

    def parent_idle(self):
        self.told.append("parent_idle")


def _recording_spawn():
    made = []

    def spawn(fn, *args):
        made.append(_Recorded(fn, args))
        return made[-1]

    return spawn, made


def test_the_dsm_selection_cancels_its_helpers_when_the_first_objective_fails(
    paper_design, monkeypatch
):
    from workbench.solver.dsm import selection

    def failing(design, ref, callback=None):
        raise RuntimeError("the first objective failed")

    monkeypatch.setattr(selection, "_candidate", failing)
    spawn, made = _recording_spawn()
    with pytest.raises(RuntimeError, match="first objective"):
        selection.select_modification(paper_design, spawn=spawn)
    assert len(made) == 1 and made[0].told == ["cancel"]  # the other objective's helper


def test_the_study_cancels_its_helper_when_the_original_fails(paper_design, monkeypatch):
    from workbench.solver.dsm import study

    def failing(design, *args, **kwargs):
        raise RuntimeError("the original failed")

    monkeypatch.setattr(study, "_half", failing)
    spawn, made = _recording_spawn()
    modification = (
        SimpleNamespace(design=paper_design),
        {"original_limit": 0.0, "kept_original": True, "candidates": []},
    )
    with pytest.raises(RuntimeError, match="original failed"):
        study.run_study(paper_design, spawn=spawn, modification=modification)
    assert len(made) == 1 and made[0].told == ["cancel"]
