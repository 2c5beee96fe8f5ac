"""The compiled step loop against the plain Python loop, on real scenario segments.

Both loops take the same steps (mj_step1, forces, mj_step2, commit) on deep copies of one
engine; the plain loop calls the scenario's footplate object once per step, the compiled loop
has it prescribe the same motion ahead (``prescribe``). Every recorded field and every raw channel
must agree to RELATIVE (the loops call the same compiled force kernel and the same libmujoco, so in
practice they agree bit for bit; the tolerance only allows for an FMA contraction somewhere).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from legsim.channels.raw import raw_result
from legsim.engine import loop
from legsim.engine.recording import FIELDS
from legsim.engine.step import SimulationError
from legsim.scenario import builtin
from legsim.scenario.run import TRAVEL, approach_locks, prepare
from legsim.scenario.schema import scenario_from_dict

RELATIVE = 1e-12
APPROACH_RELATIVE = 1e-8
#: a positioning phase of 60 ms instead of 0.7 s (the same phases, shorter), to keep tests fast
SHORT_POSITIONING = {"start_s": -0.06, "approach_gap_mm": 1.0,
                     "approach_acceleration_m_s2": 20.0, "harness_ramp_ms": 10.0,
                     "harness_lock_s": -0.01}


class HarnessRamp:
    """The harness pull rising along a half cosine over ``ramp_s`` after contact, the plate
    held by the scenario's own footplate object: ``Engine.on_step`` both ways (a per-step
    callable for the plain loop, ``prescribe`` for the compiled one)."""

    def __init__(self, plate, t_contact, ramp_s, harness_N):
        self.plate, self.t_contact, self.ramp_s, self.harness_N = (plate, t_contact, ramp_s,
                                                                   harness_N)

    def force(self, times):
        f = np.clip((np.asarray(times) - self.t_contact) / self.ramp_s, 0.0, 1.0)
        return 0.5 * (1.0 - np.cos(math.pi * f)) * self.harness_N

    def __call__(self, engine):
        self.plate(engine)
        rig = engine.forces.rig
        rig.f_par[rig.row("harness"), 6] = float(self.force(engine.data.time))

    def prescribe(self, engine, times, plate_rows, rig_rows):
        self.plate.prescribe(engine, times, plate_rows, rig_rows)
        rig_rows[:, engine.forces.rig.row("harness")] = self.force(times)


def short_scenario():
    data = builtin.load("low-force-dorsiflexed").model_dump()
    data["positioning"] = SHORT_POSITIONING
    return scenario_from_dict(data, label="short positioning")


@pytest.fixture(scope="module")
def prepared(model):
    return prepare(model, short_scenario())


def twins(engine):
    """Two independent copies of an engine: (plain loop, compiled loop only)."""
    plain, compiled = copy.deepcopy(engine), copy.deepcopy(engine)
    plain.compiled = False

    def refused(*args):
        raise AssertionError("the compiled twin fell back to the plain loop")

    compiled._advance_plain = refused
    return plain, compiled


def assert_close(actual, desired, what, rtol=RELATIVE):
    """Equal to ``rtol`` of the quantity's own scale: a value crossing zero keeps the absolute
    roundoff of the arithmetic that made it, not a relative one."""
    scale = float(np.max(np.abs(desired))) if np.size(desired) else 0.0
    np.testing.assert_allclose(actual, desired, rtol=rtol, atol=rtol * scale, err_msg=what)


def assert_same_records(plain, compiled, rtol=RELATIVE):
    assert len(plain.snapshots) == len(compiled.snapshots) > 0
    for field in FIELDS:
        a, b = plain.stacked(field), compiled.stacked(field)
        assert a.shape == b.shape and a.dtype == b.dtype, field
        assert_close(b, a, field, rtol)
    assert compiled.data.time == plain.data.time
    assert_close(compiled.data.qpos, plain.data.qpos, "qpos", rtol)
    for (family, a), (_, b) in zip(plain.forces.families(), compiled.forces.families()):
        assert_close(b.state, a.state, family, rtol)


@pytest.mark.parametrize("window", [loop.WINDOW, 64])
def test_impact_segment_matches_plain_loop(prepared, window, monkeypatch):
    """3 ms of the intrusion pulse after positioning: snapshots, channels, states, plate; in
    one call, and in calls of 64 steps (windows and records across call boundaries)."""
    monkeypatch.setattr(loop, "WINDOW", window)
    scenario = prepared.scenario
    plain, compiled = twins(prepared.engine)
    assert hasattr(compiled.on_step, "prescribe")  # the scenario's footplate prescribes ahead
    steps = scenario.steps_per_sample
    start = len(plain.snapshots)
    for engine in (plain, compiled):
        assert not engine.advance(3e-3, steps)
    assert len(compiled.snapshots) - start == 30
    assert compiled.steps - prepared.engine.steps == 300
    assert_same_records(plain, compiled)
    # the prescribed plate is the same pulse evaluated per window or per step: equal to roundoff
    assert_close(compiled.forces.plane_contacts.plate, plain.forces.plane_contacts.plate, "plate")
    # the plate moved: the pulse was applied, not a frozen plate
    travel = compiled.stacked("plate")[start:, 0:3] @ TRAVEL
    assert travel[-1] - travel[0] > 1e-3
    a = raw_result(plain, scenario.name, scenario.output_rate_hz)
    b = raw_result(compiled, scenario.name, scenario.output_rate_hz)
    assert a.names() == b.names()
    for name in a.names():
        assert_close(b[name], a[name], name)


def test_approach_with_stop_then_harness_ramp(model, prepared, monkeypatch):
    """Positioning: locked hip and knee, the plate approaching until both pads carry 5 N
    (a Python stop callback), then the harness ramping in (prescribed rig magnitudes);
    prescribed windows of 1000 steps, so the approach crosses one."""
    monkeypatch.setattr(loop, "WINDOW", 1000)
    from legsim.engine.build import build
    from legsim.engine.shapes import add_contact_geoms
    from legsim.engine.step import Engine
    from legsim.scenario.run import GRAVITY, _Plate, _rig_loads, place_leg, plate_normal

    scenario = prepared.scenario
    built = build(model, time_step=scenario.solver.time_step_s, gravity=GRAVITY,
                  decorate=add_contact_geoms(model))
    start = Engine(built, rig_loads=_rig_loads(built))
    place_leg(start, scenario)
    start.on_step = _Plate(start, scenario, plate_normal(start, scenario))
    start.data.time = scenario.positioning.start_s
    held = approach_locks(start, scenario.name)
    start.lock(*held)
    plain, compiled = twins(start)
    times = []

    def in_contact(engine):
        normal = engine.forces.plane_contacts.out[:, 0]
        return normal[0] > 5.0 and max(normal[1], normal[2]) > 5.0

    for engine in (plain, compiled):
        engine.progress = times.append
        assert engine.advance(0.1, scenario.steps_per_sample, stop=in_contact)
    # ~35 ms of the foot rolling onto the plate amplify the last-bit difference of the plate's
    # prescribed position (per window against per step)
    assert_same_records(plain, compiled, APPROACH_RELATIVE)
    assert times[:len(times) // 2] == times[len(times) // 2:]  # progress saw every snapshot
    assert times[-1] == compiled.stacked("time")[-1]
    t_contact = compiled.data.time
    for engine in (plain, compiled):
        engine.on_step.stop()
        engine.unlock(*held)
        engine.progress = None
    ramp = {"t_contact": t_contact, "ramp_s": 0.01, "harness_N": scenario.preload.harness_N}
    plain.on_step = HarnessRamp(plain.on_step, **ramp)
    compiled.on_step = HarnessRamp(compiled.on_step, **ramp)
    for engine in (plain, compiled):
        assert not engine.advance(5e-3, scenario.steps_per_sample)
    assert_same_records(plain, compiled, APPROACH_RELATIVE)
    harness = compiled.stacked("rig")[:, compiled.forces.rig.row("harness"), 0]
    assert 0.0 < harness[-1] < scenario.preload.harness_N  # ramping, half way or so
    np.testing.assert_array_equal(compiled.forces.rig.f_par, plain.forces.rig.f_par)


def test_runaway_is_reported_alike(prepared):
    """A leg thrown at 2e4 rad/s fails the speed check at the first snapshot, in both loops."""
    messages = []
    for engine in twins(prepared.engine):
        engine.on_step = None
        engine.data.qvel[0] = 2.0e4
        with pytest.raises(SimulationError) as error:
            engine.advance(1e-3, 10)
        messages.append(str(error.value))
        assert engine.steps == prepared.engine.steps + 1
    assert messages[0] == messages[1]
    assert "runaway speed" in messages[0]


def test_mujoco_reset_is_reported_alike_at_its_step(prepared):
    """A speed past MuJoCo's limit makes it reset the state (and its clock) in the first step:
    both loops stop right there, with that step's time and the coordinate MuJoCo named."""
    messages = []
    for engine in twins(prepared.engine):
        engine.on_step = None
        start = engine.data.time
        engine.data.qvel[engine.built.dofs["knee_rotation"].dof] = 1.0e11
        with pytest.raises(SimulationError) as error:
            engine.advance(0.05, 0)  # one compiled window of 4096 steps, nothing recorded
        messages.append(str(error.value))
        assert engine.steps == prepared.engine.steps + 1
        assert str(error.value).startswith(f"t = {start + engine.dt:.6f} s: unstable (MuJoCo "
                                           f"reset the state")
    assert messages[0] == messages[1]
    assert "bad velocity of knee_rotation" in messages[0]


def test_kernel_failure_stops_before_the_step(prepared):
    """A Cardan angle past its guard: the run stops before mj_step2 with the element named."""
    results = []
    for engine in twins(prepared.engine):
        engine.on_step = None
        ball = engine.built.ball_joints["midtarsal"]
        p2 = math.radians(88.0)  # rotation about the intermediate Y' axis only
        engine.data.qpos[ball.qpos:ball.qpos + 4] = (math.cos(p2 / 2), 0.0, math.sin(p2 / 2), 0.0)
        time_before = engine.data.time
        with pytest.raises(SimulationError, match="Cardan restraint") as error:
            engine.advance(1e-3, 10)
        assert engine.data.time == time_before  # the failing step was not taken
        results.append((str(error.value), engine.steps))
    assert results[0] == results[1]
