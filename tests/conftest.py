"""Shared fixtures: the built-in model parsed once, and small helpers."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from legsim.model.loader import builtin_model_path, load_model

FIXTURES = Path(__file__).parent / "fixtures"


@pytest.fixture(scope="session")
def model():
    """The built-in 50th-percentile male model."""
    return load_model()


@pytest.fixture(scope="session")
def model_data():
    """The built-in model file as parsed TOML (copy before changing it)."""
    with open(builtin_model_path(), "rb") as fh:
        data = tomllib.load(fh)
    return data


@pytest.fixture
def model_dict(model_data):
    """A fresh, mutable copy of the built-in model file's content."""
    return copy.deepcopy(model_data)
