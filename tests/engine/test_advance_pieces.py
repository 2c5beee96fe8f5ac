"""A run taken in many short advances is the same run, bit for bit, as one long advance.

The positioning steps in windows of a few milliseconds (``scenario.run._settle``), so what each
``Engine.advance`` prepares (the bound force arguments, the prescribed window, the compiled
loop's call) must carry nothing from one call to the next that changes the steps. The long
advance here goes through numba's dispatcher on every call, the short ones call the compiled
loop directly (``loop._run_steps``): equal records also say that both calls are the same.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from legsim.engine import loop
from legsim.engine.recording import FIELDS
from legsim.scenario import builtin
from legsim.scenario.run import prepare
from legsim.scenario.schema import scenario_from_dict

#: a positioning phase of 60 ms instead of 0.7 s (as in test_fast_path), to keep tests fast
SHORT_POSITIONING = {"start_s": -0.06, "approach_gap_mm": 1.0,
                     "approach_acceleration_m_s2": 20.0, "harness_ramp_ms": 10.0,
                     "harness_lock_s": -0.01}
#: the short advances, in recorded samples (10 steps each): 300 steps in all, the windows of
#: 64 steps crossed within and across advances
PIECES = (1, 3, 6, 10, 1, 9)


@pytest.fixture(scope="module")
def prepared(model):
    data = builtin.load("low-force-dorsiflexed").model_dump()
    data["positioning"] = SHORT_POSITIONING
    return prepare(model, scenario_from_dict(data, label="short positioning"))


def dispatcher_only(monkeypatch):
    """Every call of the compiled loop through numba's dispatcher (no fingerprint taken)."""
    def no_fingerprint(arguments):
        raise NotImplementedError

    monkeypatch.setattr(loop, "fingerprint", no_fingerprint)


def assert_same_run(a, b):
    assert len(a.snapshots) == len(b.snapshots) > 0 and a.steps == b.steps
    for field in FIELDS:
        np.testing.assert_array_equal(a.stacked(field), b.stacked(field), err_msg=field)
    assert a.data.time == b.data.time
    for name in ("qpos", "qvel", "act", "qacc_warmstart", "sensordata", "energy"):
        np.testing.assert_array_equal(getattr(a.data, name), getattr(b.data, name), name)
    for (family, x), (_, y) in zip(a.forces.families(), b.forces.families()):
        np.testing.assert_array_equal(x.state, y.state, family)
        np.testing.assert_array_equal(x.out, y.out, family)
    np.testing.assert_array_equal(a.forces.plane_contacts.plate, b.forces.plane_contacts.plate)
    np.testing.assert_array_equal(a.forces.rig.f_par, b.forces.rig.f_par)


@pytest.mark.parametrize("window", [loop.WINDOW, 64])
@pytest.mark.parametrize("footplate", ["pulse", "none"])
def test_many_short_advances_are_one_long_advance(prepared, window, footplate, monkeypatch):
    """3 ms from t = 0: the intrusion pulse prescribed ahead, or no footplate motion at all."""
    monkeypatch.setattr(loop, "WINDOW", window)
    every = prepared.scenario.steps_per_sample
    whole, pieces = copy.deepcopy(prepared.engine), copy.deepcopy(prepared.engine)
    if footplate == "none":
        whole.on_step = pieces.on_step = None
    with monkeypatch.context() as patch:
        dispatcher_only(patch)
        assert not whole.advance(sum(PIECES) * every * whole.dt, every)
    for samples in PIECES:
        assert not pieces.advance(samples * every * pieces.dt, every)
    assert whole.steps - prepared.engine.steps == 300
    assert whole.data.time > prepared.engine.data.time  # the copies went on, not the original
    assert_same_run(whole, pieces)


def test_a_table_given_new_arrays_between_advances_is_stepped_in_them(prepared):
    """The compiled loop reuses what it bound while the arrays are the same objects; arrays
    replaced between two advances (by equal copies) are the ones the next advance steps."""
    every = prepared.scenario.steps_per_sample
    kept, renewed = copy.deepcopy(prepared.engine), copy.deepcopy(prepared.engine)
    for engine in (kept, renewed):
        assert not engine.advance(10 * every * engine.dt, every)
    belts, plate = renewed.forces.belts, renewed.forces.plane_contacts
    belts.state, belts.next_state = belts.state.copy(), belts.next_state.copy()
    plate.state, plate.plate = plate.state.copy(), plate.plate.copy()
    before = belts.state.copy()
    for engine in (kept, renewed):
        assert not engine.advance(10 * every * engine.dt, every)
    assert not np.array_equal(renewed.forces.belts.state, before)  # the new arrays moved on
    assert_same_run(kept, renewed)
