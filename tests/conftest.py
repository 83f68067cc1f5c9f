"""Shared fixtures: the model files shipped with the project.

Importing workbench (below) applies its single-threaded BLAS policy (workbench/blas.py) to the
whole test run.
"""

from pathlib import Path

import pytest

from workbench.modelfile import load_model

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"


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
    from workbench.solver.pipeline import solve

    return solve(paper_imposed)


@pytest.fixture(scope="session")
def paper_solve(paper_design):
    from workbench.solver.pipeline import solve

    return solve(paper_design)


@pytest.fixture(scope="session")
def long_solve(long_design):
    from workbench.solver.pipeline import solve

    return solve(long_design)


@pytest.fixture(scope="session")
def paper_study(paper_design):
    from workbench.forking import fork_spawn
    from workbench.solver.study import run_study

    return run_study(paper_design, spawn=fork_spawn)  # as the CLI runs it: the modified half forked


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
