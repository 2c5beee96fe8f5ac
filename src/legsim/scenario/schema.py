"""The scenario file: what is simulated, for how long, and how it is sampled.

Keys (validation.md; the footplate and preload sections arrive with the plantar-impact
experiment)::

    name = "free-swing"
    duration_ms = 100.0          # simulated time after t = 0
    output_rate_hz = 10000       # channel sample rate; the step must divide its period
    [ankle]
    initial_flexion_deg = 0.0    # + dorsiflexion, - plantarflexion
    [knee]
    initial_flexion_deg = 60.0   # + flexion
    [solver]                     # optional; defaults are the converged ones (README)
    time_step_s = 1e-5
    [model_overrides]            # optional: dotted paths into the model file
    "joints.knee.restraints.slide.damping" = 400.0
"""

from __future__ import annotations

import math
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from legsim.model.loader import describe, read_toml

DEFAULT_TIME_STEP = 1e-5
_FROZEN = ConfigDict(extra="forbid", frozen=True)


class ScenarioError(ValueError):
    """A scenario file or value that cannot be used; the message says what to fix."""


class JointStart(BaseModel):
    model_config = _FROZEN
    initial_flexion_deg: float = Field(0.0, ge=-90.0, le=150.0, allow_inf_nan=False)


class Solver(BaseModel):
    model_config = _FROZEN
    time_step_s: float = Field(DEFAULT_TIME_STEP, gt=0.0, le=1e-3, allow_inf_nan=False)


class Scenario(BaseModel):
    """A validated scenario."""

    model_config = _FROZEN

    name: str = Field(min_length=1)
    duration_ms: float = Field(gt=0.0, le=10_000.0, allow_inf_nan=False)
    output_rate_hz: float = Field(10_000.0, gt=0.0, le=1e6, allow_inf_nan=False)
    ankle: JointStart = JointStart()
    knee: JointStart = JointStart(initial_flexion_deg=60.0)
    solver: Solver = Solver()
    model_overrides: dict[str, float | int | str | list[float]] = {}

    @model_validator(mode="after")
    def _rate_fits_step(self):
        ratio = 1.0 / (self.output_rate_hz * self.solver.time_step_s)
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise ValueError(
                f"output_rate_hz ({self.output_rate_hz:g}) must sample every whole number of "
                f"solver steps (time_step_s = {self.solver.time_step_s:g})")
        return self

    @property
    def steps_per_sample(self) -> int:
        """Solver steps between two output samples."""
        return int(round(1.0 / (self.output_rate_hz * self.solver.time_step_s)))

    @property
    def knee_flexion_rad(self) -> float:
        return math.radians(self.knee.initial_flexion_deg)

    @property
    def ankle_rotation_rad(self) -> float:
        """The ankle joint coordinate: plantarflexion positive, so minus the flexion key."""
        return -math.radians(self.ankle.initial_flexion_deg)


def scenario_from_dict(data: dict, label: str = "scenario") -> Scenario:
    """Validate a scenario given as nested dicts (``label`` names it in errors)."""
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(f"{label}: {describe(exc)}") from None


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario TOML file; raises :class:`ScenarioError`."""
    path = Path(path)
    return scenario_from_dict(read_toml(path, error=ScenarioError), label=path.name)
