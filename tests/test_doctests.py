"""The examples in the solver API's docstrings run (load_model, assemble, Reference, the
redefinition, solve, run_study, robustness), from the project's root as the README runs
them."""

import doctest
import importlib
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODULES = [
    "workbench.modelfile.loading",
    "workbench.solver.model.assembly",
    "workbench.solver.model.reference",
    "workbench.solver.model.content",
    "workbench.solver.inverse.redefinition.redefine",
    "workbench.solver.pipeline.executor",
    "workbench.solver.pipeline.solving",
    "workbench.solver.dsm.study",
    "workbench.solver.analysis.actuators",
    "workbench.solver.analysis.robustness",
    "workbench.distributed.robustness_runs",
]


@pytest.mark.parametrize("name", MODULES)
def test_the_docstring_examples_run(name, monkeypatch):
    monkeypatch.chdir(ROOT)
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.IGNORE_EXCEPTION_DETAIL)
    assert res.attempted > 0, f"{name} has no example"
    assert res.failed == 0
    assert os.getcwd() == str(ROOT)
