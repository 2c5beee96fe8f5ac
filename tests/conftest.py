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


#: model-file sections of the soft tissues and contacts (issue 3), absent from the bare skeleton
TISSUE_SECTIONS = ("ligaments", "muscles", "achilles", "contact_ellipsoids", "plane_contacts",
                   "ellipsoid_contacts", "injury")


@pytest.fixture(scope="session")
def skeleton(model_data):
    """The built-in leg without soft tissues and contacts: bodies, joints and restraints."""
    from legsim.model.loader import model_from_dict

    data = {k: v for k, v in copy.deepcopy(model_data).items() if k not in TISSUE_SECTIONS}
    return model_from_dict(data, label="skeleton")
