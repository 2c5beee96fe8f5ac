"""The scenario file: what is simulated, for how long, and how it is sampled.

Keys (docs/validation-contract.md)::

    name = "low-force-dorsiflexed"
    duration_ms = 60.0           # simulated time after t = 0
    output_rate_hz = 10000       # channel sample rate; the step must divide its period
    [ankle]
    initial_flexion_deg = 10.0   # + dorsiflexion, - plantarflexion (-50 ... 30)
    [knee]
    initial_flexion_deg = 60.0   # + flexion (-10 ... 150)
    [footplate]                  # optional: without it the leg just hangs in the rig
    rotation_y_deg = 0.0         # about the leg's Y (pitch): + conforms a plantarflexed foot;
                                 # absent: the positioning pitches the plate so that the ankle
                                 # is at ankle.initial_flexion_deg at t = 0
    rotation_x_deg = 0.0         # about the leg's X: + inverts the conformed foot, - everts
    friction = 0.6               # foot-plate Coulomb coefficient (paper)
    [footplate.pulse]            # parametric ...
    velocity_m_s = 1.0
    rise_ms = 2.0
    stroke_mm = 10.0
    [footplate.pulse.unloading]  # optional: hold at the stroke, then return to 0 (params G11)
    hold_ms = 3.0
    return_ms = 10.0
    # ... or a table: time_ms = [...], displacement_mm = [...]
    [footplate.impactor]         # ... or, instead of a pulse, an impactor drive: the plate a free
    mass_kg = 10.0               # mass on its axis (pendulum toepan, linear impactor), the leg
    speed_m_s = 3.0              # slows it and pushes it back; speed toward the leg at t = 0
    rig_stiffness_N_m = 0.0      # optional: a spring behind the plate to its t = 0 position
    rig_damping_N_s_m = 0.0      # optional: a damper behind the plate
    stroke_mm = 80.0             # optional: the rig's travel, an elastic end stop beyond it
    [preload]
    harness_N = 350.0            # ankle preload by the harness (paper: half body weight)
    bracing_N = 0.0              # downward pull on the knee
    [positioning]                # optional; defaults follow the paper
    start_s = -0.7
    approach_gap_mm = 5.0
    approach_acceleration_m_s2 = 2.0
    harness_ramp_ms = 200.0
    harness_lock_s = -0.01
    hold_at_rest = true          # false: step the whole positioning (see scenario.run)
    [solver]                     # optional; defaults are the converged ones (README)
    time_step_s = 1e-5           # from the harness lock (t = -10 ms) on, the impact included
    positioning_time_step_s = 2.5e-5 # before the harness lock (approach and harness ramp)
    [model_overrides]            # optional: dotted paths into the model file
    "ligaments.atfl.failure_force_N" = 200.0
    stop_after_failure_ms = 2.0  # optional (a top-level key): end 2 ms after the first failure
"""

from __future__ import annotations

import math
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from legsim.model.loader import describe, read_toml

DEFAULT_TIME_STEP = 1e-5
#: positioning before the harness lock: preload and foot pose at t = 0 within 1 % of an all-1e-5 s
#: run (tests/scenario/test_positioning_step.py) in 40 % of the steps; half the step at which the
#: stiffest mode (tarsometatarsal restraint, omega ~ 3e4 rad/s, 30 % damped) goes unstable (~5e-5)
DEFAULT_POSITIONING_TIME_STEP = 2.5e-5
#: strict: a number must be a number (true or "60" is refused, not read as 1.0 or 60.0)
#: the most output samples one run holds: the recording streams to disk past 8,192 rows
#: (legsim.engine.recording), what stays in memory is the channels, 175 floats a sample on the
#: built-in leg, and the filters' work: under 2 KB a sample (benchmarks/run.py measures 10 s at
#: 10 kHz), so 2,000,000 samples (20 s at 100 kHz) take about 4 GB
MAX_SAMPLES = 2_000_000
BYTES_PER_SAMPLE = 2_000
_FROZEN = ConfigDict(extra="forbid", frozen=True, strict=True)


class ScenarioError(ValueError):
    """A scenario file or value that cannot be used; the message says what to fix."""


class JointStart(BaseModel):
    """A joint's angle at the start of the positioning phase, deg (+ flexion)."""

    model_config = _FROZEN
    initial_flexion_deg: float = Field(0.0, ge=-90.0, le=150.0, allow_inf_nan=False)


# Anatomical ranges of motion (American Academy of Orthopaedic Surgeons, Greene & Heckman 1994,
# "The Clinical Measurement of Joint Motion"): ankle plantarflexion 0-50 deg, dorsiflexion
# 0-20 deg; knee flexion 0-140 deg from full extension. The bounds add a margin for loaded and
# cadaveric joints (assumption): dorsiflexion to 30 deg, knee flexion to 150 deg and 10 deg of
# hyperextension.
class AnkleStart(JointStart):
    """The ankle: + dorsiflexion, - plantarflexion, deg (50 PF ... 30 DF)."""

    initial_flexion_deg: float = Field(0.0, ge=-50.0, le=30.0, allow_inf_nan=False)


class KneeStart(JointStart):
    """The knee: + flexion, deg (10 of hyperextension ... 150 of flexion)."""

    initial_flexion_deg: float = Field(60.0, ge=-10.0, le=150.0, allow_inf_nan=False)


class Unloading(BaseModel):
    """The parametric pulse's end (params G11): a hold at the stroke, then the return to 0."""

    model_config = _FROZEN
    hold_ms: float = Field(ge=0.0, le=1000.0, allow_inf_nan=False)
    return_ms: float = Field(gt=0.0, le=1000.0, allow_inf_nan=False)


class Pulse(BaseModel):
    """The intrusion: a parametric velocity pulse (optionally with an ``unloading``) or a
    displacement table."""

    model_config = _FROZEN
    velocity_m_s: float | None = Field(None, gt=0.0, le=8.0, allow_inf_nan=False)
    rise_ms: float | None = Field(None, gt=0.0, le=100.0, allow_inf_nan=False)
    stroke_mm: float | None = Field(None, gt=0.0, le=80.0, allow_inf_nan=False)
    time_ms: list[float] | None = None
    displacement_mm: list[float] | None = None
    unloading: Unloading | None = None

    @model_validator(mode="after")
    def _one_form(self):
        parametric = [self.velocity_m_s, self.rise_ms, self.stroke_mm]
        table = [self.time_ms, self.displacement_mm]
        if all(v is not None for v in parametric) and all(v is None for v in table):
            if self.stroke_mm * 1e-3 < self.velocity_m_s * self.rise_ms * 1e-3 * (1 - 1e-12):
                raise ValueError(f"stroke_mm ({self.stroke_mm:g}) is shorter than the two velocity "
                                 f"ramps need (velocity_m_s x rise_ms = "
                                 f"{self.velocity_m_s * self.rise_ms:g} mm)")
            return self
        if self.unloading is not None:
            raise ValueError("unloading belongs to the parametric pulse (a table gives its own "
                             "return)")
        if all(v is not None for v in table) and all(v is None for v in parametric):
            t, u = self.time_ms, self.displacement_mm
            if len(t) != len(u) or len(t) < 2:
                raise ValueError("time_ms and displacement_mm need the same length, at least 2")
            if not all(math.isfinite(x) for x in t + u):
                raise ValueError("time_ms and displacement_mm must be finite")
            if t[0] != 0.0 or u[0] != 0.0:
                raise ValueError("the table must start at time_ms = 0 with displacement_mm = 0")
            if any(b <= a for a, b in zip(t, t[1:])):
                raise ValueError("time_ms must increase strictly")
            if max(abs(x) for x in u) > 80.0:
                raise ValueError("displacement_mm beyond the 80 mm stroke of the rig")
            return self
        raise ValueError("give either velocity_m_s, rise_ms and stroke_mm, or time_ms and "
                         "displacement_mm")

    def build(self):
        """The :class:`legsim.scenario.pulse.Pulse` this describes (SI)."""
        from legsim.scenario.pulse import Pulse as PulseShape

        if self.time_ms is not None:
            return PulseShape(times=[x * 1e-3 for x in self.time_ms],
                              displacements=[x * 1e-3 for x in self.displacement_mm])
        if self.unloading is not None:
            return PulseShape(self.velocity_m_s, self.rise_ms * 1e-3, self.stroke_mm * 1e-3,
                              hold=self.unloading.hold_ms * 1e-3,
                              return_time=self.unloading.return_ms * 1e-3)
        return PulseShape(self.velocity_m_s, self.rise_ms * 1e-3, self.stroke_mm * 1e-3)


#: largest sqrt(k / m) dt of an impactor's rig spring: the plate's explicit update stays accurate
#: (its energy error about half this) and far from its stability limit 2
IMPACTOR_OMEGA_DT = 0.05


class Impactor(BaseModel):
    """The impactor drive: the footplate a free mass on its axis from t = 0
    (:mod:`legsim.engine.free_plate`; docs/validation-contract.md, scenario files): mass [kg],
    speed toward the leg [m/s], rig spring to the t = 0 position [N/m], damper [N s/m], the
    rig's travel before its end stop [mm]."""

    model_config = _FROZEN
    mass_kg: float = Field(ge=0.5, le=500.0, allow_inf_nan=False)
    speed_m_s: float = Field(gt=0.0, le=10.0, allow_inf_nan=False)
    rig_stiffness_N_m: float = Field(0.0, ge=0.0, le=1.0e7, allow_inf_nan=False)
    rig_damping_N_s_m: float = Field(0.0, ge=0.0, le=1.0e5, allow_inf_nan=False)
    #: the rig's travel; an elastic end stop beyond it (the prescribed pulse's 80 mm at most)
    stroke_mm: float = Field(80.0, gt=0.0, le=80.0, allow_inf_nan=False)


class Footplate(BaseModel):
    """The footplate and its drive: a ``pulse`` (prescribed) or an ``impactor`` (free mass)."""

    model_config = _FROZEN
    #: None: the positioning solves the pitch for the ankle angle asked at t = 0
    rotation_y_deg: float | None = Field(None, ge=-45.0, le=45.0, allow_inf_nan=False)
    rotation_x_deg: float = Field(0.0, ge=-45.0, le=45.0, allow_inf_nan=False)
    friction: float = Field(0.6, ge=0.0, le=2.0, allow_inf_nan=False)
    pulse: Pulse | None = None
    impactor: Impactor | None = None

    @model_validator(mode="after")
    def _one_drive(self):
        if (self.pulse is None) == (self.impactor is None):
            raise ValueError("give the footplate one drive: either [footplate.pulse] or "
                             "[footplate.impactor]")
        return self


class Preload(BaseModel):
    model_config = _FROZEN
    harness_N: float = Field(350.0, ge=0.0, le=2000.0, allow_inf_nan=False)
    bracing_N: float = Field(0.0, ge=0.0, le=2000.0, allow_inf_nan=False)


class Positioning(BaseModel):
    """The pre-impact phase (paper: from t = -0.7 s; harness locked at t = -0.01 s)."""

    model_config = _FROZEN
    start_s: float = Field(-0.7, lt=-0.05, ge=-5.0, allow_inf_nan=False)
    approach_gap_mm: float = Field(5.0, gt=0.0, le=50.0, allow_inf_nan=False)
    approach_acceleration_m_s2: float = Field(2.0, gt=0.0, le=100.0, allow_inf_nan=False)
    harness_ramp_ms: float = Field(200.0, gt=0.0, le=2000.0, allow_inf_nan=False)
    harness_lock_s: float = Field(-0.01, lt=0.0, ge=-1.0, allow_inf_nan=False)
    #: once the leg is at rest after the harness ramp, take its slow Maxwell creep up to the lock
    #: hastened and hold the clock for the time saved (scenario.run._settle); False steps the
    #: whole phase (the reference the held positioning is checked against)
    hold_at_rest: bool = True


class Solver(BaseModel):
    """Fixed solver steps [s]: ``time_step_s`` from the harness lock on (the preload window and
    the impact), ``positioning_time_step_s`` before it (the quasi-static approach and ramp)."""

    model_config = _FROZEN
    time_step_s: float = Field(DEFAULT_TIME_STEP, gt=0.0, le=1e-3, allow_inf_nan=False)
    positioning_time_step_s: float = Field(DEFAULT_POSITIONING_TIME_STEP, gt=0.0, le=1e-3,
                                           allow_inf_nan=False)


class Scenario(BaseModel):
    """A validated scenario."""

    model_config = _FROZEN

    name: str = Field(min_length=1)
    duration_ms: float = Field(gt=0.0, le=10_000.0, allow_inf_nan=False)
    output_rate_hz: float = Field(10_000.0, gt=0.0, le=1e6, allow_inf_nan=False)
    ankle: AnkleStart = AnkleStart()
    knee: KneeStart = KneeStart()
    footplate: Footplate | None = None
    preload: Preload = Preload()
    positioning: Positioning = Positioning()
    solver: Solver = Solver()
    model_overrides: dict[str, float | int | str | list[float]] = {}
    #: end the run this long after the first failure (a criterion of the model's [injury]
    #: exceeded): legsim has no fracture mechanics; None runs the whole duration
    stop_after_failure_ms: float | None = Field(None, ge=0.0, le=1000.0, allow_inf_nan=False)

    @field_validator("name")
    @classmethod
    def _a_name_not_a_path(cls, name: str):
        # the name is the default output folder out/<name>: it must not reach elsewhere
        if ("/" in name or "\\" in name or name.strip(". ") == "" or ".." in name
                or any(ord(c) < 32 for c in name)):
            raise ValueError(f"{name!r} is a name, not a path: no '/', '\\', '..' or control "
                             f"characters")
        return name

    @model_validator(mode="after")
    def _rate_fits_step(self):
        # one output rate for the whole record: both steps must divide the sample period
        for key in ("time_step_s", "positioning_time_step_s"):
            step = getattr(self.solver, key)
            ratio = 1.0 / (self.output_rate_hz * step)
            if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
                raise ValueError(
                    f"output_rate_hz ({self.output_rate_hz:g}) must sample every whole number "
                    f"of solver steps (solver.{key} = {step:g})")
        return self

    @model_validator(mode="after")
    def _fits_in_memory(self):
        start = self.positioning.start_s if self.footplate is not None else 0.0
        samples = (self.duration_ms * 1e-3 - start) * self.output_rate_hz
        if samples > MAX_SAMPLES:
            raise ValueError(
                f"duration_ms, output_rate_hz: the record would hold {samples:,.0f} samples, "
                f"about {samples * BYTES_PER_SAMPLE / 1e9:.1f} GB in memory; legsim holds at "
                f"most {MAX_SAMPLES:,} (shorten duration_ms or lower output_rate_hz)")
        return self

    @model_validator(mode="after")
    def _impactor_fits_step(self):
        from legsim.engine.free_plate import STOP_OMEGA

        impactor = self.footplate.impactor if self.footplate is not None else None
        if impactor is not None:
            omega = max(math.sqrt(impactor.rig_stiffness_N_m / impactor.mass_kg), STOP_OMEGA)
            omega_dt = omega * self.solver.time_step_s
            if omega_dt > IMPACTOR_OMEGA_DT:
                raise ValueError(
                    f"footplate.impactor: its rig (spring, end stop) needs sqrt(k / m) x "
                    f"solver.time_step_s <= {IMPACTOR_OMEGA_DT:g}, it is {omega_dt:.3g}; lower "
                    "rig_stiffness_N_m, raise mass_kg or lower solver.time_step_s")
        return self

    @model_validator(mode="after")
    def _phases_fit(self):
        p = self.positioning
        if p.harness_lock_s <= p.start_s:
            raise ValueError("positioning.harness_lock_s must come after positioning.start_s")
        return self

    @property
    def steps_per_sample(self) -> int:
        """Solver steps between two output samples (``time_step_s``)."""
        return round(1.0 / (self.output_rate_hz * self.solver.time_step_s))

    @property
    def positioning_steps_per_sample(self) -> int:
        """Positioning steps between two output samples (``positioning_time_step_s``)."""
        return round(1.0 / (self.output_rate_hz * self.solver.positioning_time_step_s))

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
