"""The contact stop checked in the compiled loop against the same condition as a Python ``stop``.

``ContactStop`` ends the positioning's approach at the first snapshot at which a heel pad and a
ball pad each carry more than 5 N. The compiled loop checks it itself; a Python callable makes
the loop return at every snapshot instead. Both must end at the same step with the same state,
bit for bit, and the plain loop (which calls ``ContactStop`` like any callable) must agree with
the compiled one as the other compiled-against-plain tests ask.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from legsim.engine import loop
from legsim.engine.contact_stop import ContactStop, reached
from legsim.engine.recording import FIELDS
from legsim.forces.contact_plane import OUT_NORMAL
from legsim.model.loader import read_toml
from legsim.scenario import builtin
from legsim.scenario import run as scenario_run
from legsim.scenario.schema import scenario_from_dict

APPROACH_RELATIVE = 1e-8  # as tests/engine/test_fast_path.py: plate prescribed per window/step


def _python_stop(groups, force_N):
    """The same condition as a plain Python callable (the loop returns at every snapshot)."""
    condition = ContactStop(groups, force_N)
    return lambda engine: condition(engine)


def _rolled_pitched():
    data = read_toml(builtin.path("high-force-plantarflexed"))
    data["footplate"]["rotation_x_deg"] = 12.0
    data["footplate"]["rotation_y_deg"] = -4.0
    return scenario_from_dict(data, label="rolled and pitched")


CASES = {"A": lambda: builtin.load("low-force-dorsiflexed"),
         "B": lambda: builtin.load("high-force-plantarflexed"),
         "B-rolled-12-pitched-4": _rolled_pitched}


def _contact_time(prepared) -> float:
    return next(e.time_s for e in prepared.events if e.what.startswith("heel and ball contact"))


@pytest.mark.parametrize("case", list(CASES))
def test_positioning_is_the_same_bit_for_bit(model, case, monkeypatch):
    """The whole positioning to t = 0: the same contact time, steps, state and records."""
    scenario = CASES[case]()
    compiled_stop = scenario_run.prepare(model, scenario)
    monkeypatch.setattr(scenario_run, "ContactStop", _python_stop)
    python_stop = scenario_run.prepare(model, scenario)
    a, b = compiled_stop.engine, python_stop.engine
    assert _contact_time(compiled_stop) == _contact_time(python_stop)
    assert -0.7 < _contact_time(compiled_stop) < -0.2  # the approach ran, and stopped early
    assert a.steps == b.steps and a.time == b.time
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
    np.testing.assert_array_equal(a.data.qvel, b.data.qvel)
    assert len(a.snapshots) == len(b.snapshots) > 0
    for field in FIELDS:
        np.testing.assert_array_equal(a.stacked(field), b.stacked(field), err_msg=field)
    for (family, x), (_, y) in zip(a.forces.families(), b.forces.families()):
        np.testing.assert_array_equal(x.state, y.state, err_msg=family)
        np.testing.assert_array_equal(x.out, y.out, err_msg=family)


def _approach_start(model, monkeypatch):
    """The leg hanging with hip and knee locked, the plate about to approach (the scenario's
    own footplate object), in windows of 1000 steps so the approach crosses one."""
    monkeypatch.setattr(loop, "WINDOW", 1000)
    from legsim.engine.build import build
    from legsim.engine.shapes import add_contact_geoms
    from legsim.engine.step import Engine

    scenario = builtin.load("low-force-dorsiflexed")
    built = build(model, time_step=scenario.solver.positioning_time_step_s,
                  gravity=scenario_run.GRAVITY, decorate=add_contact_geoms(model))
    engine = Engine(built, rig_loads=scenario_run._rig_loads(built))
    scenario_run.place_leg(engine, scenario)
    engine.on_step = scenario_run._Plate(engine, scenario,
                                         scenario_run.plate_normal(engine, scenario))
    engine.data.time = scenario.positioning.start_s
    engine.lock(*scenario_run.approach_locks(engine, scenario.name))
    groups = [r for r in scenario_run.heel_and_ball(model, engine.forces.plane_contacts.names)
              if r]
    return engine, ContactStop(groups, scenario_run.CONTACT_FORCE_N), scenario


def _assert_close(actual, desired, what):
    scale = float(np.max(np.abs(desired))) if np.size(desired) else 0.0
    np.testing.assert_allclose(actual, desired, rtol=APPROACH_RELATIVE,
                               atol=APPROACH_RELATIVE * scale, err_msg=what)


def test_the_plain_loop_stops_at_the_same_step(model, monkeypatch):
    """The approach in the plain loop (ContactStop called per snapshot), the compiled loop
    checking it itself, and the compiled loop with a Python callable: one stop step."""
    start, stop, scenario = _approach_start(model, monkeypatch)
    plain, compiled, callback = (copy.deepcopy(start) for _ in range(3))
    plain.compiled = False

    def refused(*args):
        raise AssertionError("the compiled engine fell back to the plain loop")

    compiled._advance_plain = callback._advance_plain = refused
    times = {}
    for name, engine, condition in (("plain", plain, stop), ("compiled", compiled, stop),
                                    ("callback", callback, lambda e: stop(e))):
        engine.progress = times.setdefault(name, []).append
        assert engine.advance(0.6, scenario.positioning_steps_per_sample, stop=condition)
    assert plain.steps == compiled.steps == callback.steps
    assert plain.time == compiled.time == callback.time
    assert times["plain"] == times["compiled"] == times["callback"]  # progress saw each sample
    normal = compiled.forces.plane_contacts.out[:, OUT_NORMAL]
    assert all(normal[rows].max() > scenario_run.CONTACT_FORCE_N for rows in stop.groups)
    for field in FIELDS:
        np.testing.assert_array_equal(compiled.stacked(field), callback.stacked(field))
        _assert_close(compiled.stacked(field), plain.stacked(field), field)
    np.testing.assert_array_equal(compiled.data.qpos, callback.data.qpos)
    _assert_close(compiled.data.qpos, plain.data.qpos, "qpos")
    _assert_close(compiled.data.qvel, plain.data.qvel, "qvel")


def test_an_approach_that_never_touches_runs_to_its_end(model, monkeypatch):
    """Too short an advance: no stop, every step taken, False as with a Python callable."""
    start, stop, scenario = _approach_start(model, monkeypatch)
    steps = start.steps
    assert not start.advance(0.05, scenario.positioning_steps_per_sample, stop=stop)
    assert start.steps - steps == round(0.05 / start.dt)


def test_the_compiled_check_is_the_python_condition():
    """Seeded tables of normal forces (NaN among them): the compiled check and ``max`` of each
    group compared in Python agree, over several group layouts."""
    rng = np.random.default_rng(17)
    layouts = [[[0], [1, 2]], [[3, 0, 5], [2], [1, 4]], [[0, 1, 2, 3, 4, 5]]]
    for _ in range(400):
        out = np.zeros((6, OUT_NORMAL + 4))
        out[:, OUT_NORMAL] = rng.uniform(-2.0, 12.0, 6)
        if rng.random() < 0.2:
            out[rng.integers(6), OUT_NORMAL] = np.nan
        for groups in layouts:
            stop = ContactStop(groups, 5.0)
            expected = all(out[rows, OUT_NORMAL].max() > 5.0 for rows in stop.groups)
            assert reached(out, stop.rows, stop.ends, 5.0) == expected
