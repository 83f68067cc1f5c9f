"""Shared fixtures: the model files shipped with the project."""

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
