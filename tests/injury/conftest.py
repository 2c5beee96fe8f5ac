"""Synthetic results and small ``[injury]`` sections for the injury tests."""

from __future__ import annotations

import numpy as np
import pytest

from legsim.channels.result import Result
from legsim.model.injury import InjurySection

#: output rate of the synthetic results, Hz (the contract's 10 kHz)
RATE_HZ = 10_000.0


def time_base(start_s: float = -0.02, end_s: float = 0.08) -> np.ndarray:
    """Sample times k / RATE_HZ from start to end inclusive, s."""
    k = np.arange(round(start_s * RATE_HZ), round(end_s * RATE_HZ) + 1)
    return k / RATE_HZ


def make_result(t: np.ndarray, channels: dict[str, np.ndarray]) -> Result:
    """A Result with the given channels (name -> values), units read from the name suffix."""
    result = Result("synthetic", t, RATE_HZ)
    for name, values in channels.items():
        unit = {"N": "N", "Nm": "N m"}[name.rsplit("_", 1)[1]]
        result.add(name, unit, values)
    return result


def quantity(value, unit, confidence="assumption"):
    return {"value": value, "unit": unit, "source": "test value", "confidence": confidence}


def section(criteria: dict | None = None, risk: dict | None = None, **extra) -> InjurySection:
    """An InjurySection from plain dicts, validated as the loader would."""
    return InjurySection.model_validate({"criteria": criteria or {}, "risk": risk or {}, **extra})


@pytest.fixture
def builtin_injury(model):
    """The built-in model's ``[injury]`` section."""
    assert model.injury is not None, "the built-in model file has no [injury] section"
    return model.injury
