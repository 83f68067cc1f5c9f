"""Shared fixtures: the model files shipped with the project.

The test run is an entry point: it applies the workbench's single-threaded BLAS policy
(workbench/blas.py), for itself and the processes it starts.

The run shares one redefinition store (``workbench.store``, ``WORKBENCH_CACHE_DIR``) among
all its processes -- the test workers, the CLI, dashboard and Dask processes they start --
in a fresh folder of its own: a design's cold search is made once per test run, and every
other test that meets that design reads its result (what a cold search gives, bitwise).
Tests of the search itself pass their own caches or none; ``no_store`` takes the variable
away for a test whose subprocess must search.
"""

import os
import shutil
import tempfile
from pathlib import Path

import pytest

from workbench import blas
from workbench.modelfile import load_model
from workbench.store import ENV as STORE_ENV

blas.apply()

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"


def pytest_configure(config):
    # the controller (or a run without xdist) makes the folder, whatever the user's own store
    # is (the run reads nothing it did not compute); xdist workers inherit it
    if not hasattr(config, "workerinput"):
        config._store_before = os.environ.get(STORE_ENV)
        config._store_dir = tempfile.mkdtemp(prefix="workbench-test-store-")
        os.environ[STORE_ENV] = config._store_dir


def pytest_unconfigure(config):
    folder = getattr(config, "_store_dir", None)
    if folder:
        shutil.rmtree(folder, ignore_errors=True)
        before = getattr(config, "_store_before", None)
        if before is None:
            os.environ.pop(STORE_ENV, None)
        else:
            os.environ[STORE_ENV] = before


def _store():
    from workbench.store import default_store

    return default_store()


@pytest.fixture(scope="session")
def shared_store():
    """The run's shared redefinition store, for a test that needs a design's solve or study but
    does not test the search: the design's cold search is made once per run (its result is the
    cold search's, bitwise)."""
    return _store()


@pytest.fixture
def no_store(monkeypatch):
    """No shared store for this test (nor the processes it starts)."""
    monkeypatch.delenv(STORE_ENV, raising=False)


@pytest.fixture(scope="session")
def paper_design():
    return load_model(MODELS / "paper-feeder.toml")


@pytest.fixture(scope="session")
def long_design():
    return load_model(MODELS / "long-feeder-8x2.toml")


def imposed_static(design):
    """``design`` with the reference's static part imposed and no soft start: the motion of
    SPEC §2 from rest, as the workbench ran it before the soft start (today's figures)."""
    from dataclasses import replace

    return replace(
        design, reference=replace(design.reference, static="imposed", soft_start_periods=0.0)
    )


@pytest.fixture(scope="session")
def paper_imposed(paper_design):
    return imposed_static(paper_design)


@pytest.fixture(scope="session")
def paper_imposed_solve(paper_imposed):
    from workbench.solver.pipeline.solving import solve

    return solve(paper_imposed, cache=_store())


@pytest.fixture(scope="session")
def paper_solve(paper_design):
    from workbench.solver.pipeline.solving import solve

    return solve(paper_design, cache=_store())


@pytest.fixture(scope="session")
def long_solve(long_design):
    from workbench.solver.pipeline.solving import solve

    return solve(long_design, cache=_store())


@pytest.fixture(scope="session")
def paper_study(paper_design):
    from workbench.forking import fork_spawn
    from workbench.solver.dsm.study import run_study

    # as the CLI runs it: the modified half forked
    return run_study(paper_design, spawn=fork_spawn, cache=_store())


def min_phase_design(design, **sim):
    """The paper's feeder with the actuator strokes s_i as outputs: relative degree 2, minimum
    phase."""
    from dataclasses import replace

    ref = replace(
        design.reference,
        desired={**design.reference.desired, "s1": "throw", "s2": "throw", "s3": "throw"},
    )
    return replace(
        design,
        outputs=("s1", "s2", "s3"),
        reference=ref,
        redefinition=replace(design.redefinition, mode="none", sigma=0.0),
        simulation=replace(design.simulation, **sim),
    )
