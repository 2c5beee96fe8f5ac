"""Running a scenario: build the leg, place it in the rig, step, and collect the channels.

Rig frame (validation.md): X forward, Z up, gravity -Z. The leg is placed with its tibia along
+X (knee behind, foot ahead, toes up), the posture of the UVA toepan rig whose plate travels
along the tibia; the knee flexion of the scenario sets the femur's angle, and the hip angle
follows as -(90 deg + knee flexion).
"""

from __future__ import annotations

import math

from legsim.channels.leg import add_leg_channels
from legsim.channels.result import Event, Result
from legsim.engine.build import build
from legsim.engine.record import raw_result
from legsim.engine.step import Engine
from legsim.model.loader import model_from_dict
from legsim.model.schema import Model
from legsim.scenario.schema import Scenario

GRAVITY = (0.0, 0.0, -9.81)


def apply_overrides(model: Model, scenario: Scenario) -> Model:
    """The model with the scenario's ``model_overrides`` applied (validated again)."""
    if not scenario.model_overrides:
        return model
    data = model.model_dump(mode="json", exclude_none=True)
    return model_from_dict(data, label=f"{scenario.name} model_overrides",
                           overrides=dict(scenario.model_overrides))


def place_leg(engine: Engine, scenario: Scenario) -> None:
    """Set the initial posture: knee and ankle from the scenario, tibia along the rig's +X."""
    knee = scenario.knee_flexion_rad
    engine.set_coordinate("knee", "rotation", knee)
    engine.set_coordinate("hip", "rotation", -math.pi / 2 - knee)
    engine.set_coordinate("ankle", "rotation", scenario.ankle_rotation_rad)
    engine.forward()


def simulate(model: Model, scenario: Scenario) -> Result:
    """Run ``scenario`` on ``model`` and return its channels.

    Raises
    ------
    SimulationError
        When the run goes unstable; the message names the element and the time.
    """
    model = apply_overrides(model, scenario)
    engine = Engine(build(model, time_step=scenario.solver.time_step_s, gravity=GRAVITY))
    place_leg(engine, scenario)
    engine.advance(scenario.duration_ms * 1e-3, record_every=scenario.steps_per_sample)
    result = raw_result(engine, scenario.name, scenario.output_rate_hz)
    add_leg_channels(result)
    result.events.append(Event(0.0, "simulation start"))
    result.events.append(Event(float(result.time_s[-1]), "simulation end"))
    return result
