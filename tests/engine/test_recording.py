"""Snapshots in preallocated segments still read as a list of dicts, oldest first."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from legsim.engine.build import build
from legsim.engine.recording import FIELDS, SEGMENT_ROWS, Recording, row_layout
from legsim.engine.step import Engine


@pytest.fixture(scope="module")
def swung(skeleton):
    """The bare skeleton released under gravity for 25 ms, recorded every 10 steps."""
    engine = Engine(build(skeleton, gravity=(0.0, 0.0, -9.81)))
    engine.set_coordinate("knee", "rotation", 1.0)
    engine.advance(0.025, record_every=10)
    return engine


def test_rows_are_the_snapshot_times_in_order(swung):
    snaps = swung.snapshots
    assert len(snaps) == 250  # 2500 steps, every 10th recorded
    times = swung.stacked("time")
    np.testing.assert_allclose(np.diff(times), 10 * swung.dt, rtol=1e-9)
    assert times[0] == 0.0 and snaps[-1]["time"] == times[-1]
    # the knee falls: its coordinate changes between the first and the last snapshot
    knee = swung.built.dof("knee", "rotation").qpos
    assert abs(snaps[-1]["qpos"][knee] - snaps[0]["qpos"][knee]) > 1e-3


def test_indexing_iteration_and_stacking_agree(swung):
    snaps = swung.snapshots
    assert set(snaps[0]) == set(FIELDS)
    for field in ("qpos", "sensor", "belt", "eq_active"):
        stacked = swung.stacked(field)
        assert stacked.shape[0] == len(snaps)
        np.testing.assert_array_equal(stacked[7], snaps[7][field])
        np.testing.assert_array_equal(stacked[-1], snaps[-1][field])
    assert [s["time"] for s in snaps] == list(swung.stacked("time"))
    with pytest.raises(IndexError):
        snaps[len(snaps)]


def test_segments_fill_in_order_and_survive_a_deep_copy(swung):
    recording = Recording()
    layout = row_layout(swung.data, swung.forces)
    first = recording.room(layout, 3)
    first.used = SEGMENT_ROWS - 1
    assert recording.room(layout, 1) is first  # one row still free
    second = recording.room(layout, 2)
    assert second is not first and len(recording.segments) == 2
    twin = copy.deepcopy(swung)
    assert len(twin.snapshots) == len(swung.snapshots)
    np.testing.assert_array_equal(twin.stacked("qvel"), swung.stacked("qvel"))
    twin.snapshots.segments[0].arrays["qvel"][0] += 1.0
    assert not np.array_equal(twin.stacked("qvel"), swung.stacked("qvel"))


def test_an_empty_recording_says_so():
    recording = Recording()
    assert not recording and len(recording) == 0
    with pytest.raises(ValueError, match="no samples"):
        recording.stacked("time")


def test_a_copy_shares_finished_segments_read_only_and_grows_on_its_own(skeleton):
    """A copied engine (a kept positioning's copy for one run) shares the rows nothing writes
    again and steps on as the original would, bit for bit; the original is left as it was."""
    engine = Engine(build(skeleton, gravity=(0.0, 0.0, -9.81)))
    engine.set_coordinate("knee", "rotation", 1.0)
    engine.advance(500 * engine.dt, record_every=1)
    engine.advance(1000 * engine.dt, record_every=1)  # no room left in the first segment
    assert len(engine.snapshots.segments) == 2
    before = engine.stacked("qpos").copy()
    twin = copy.deepcopy(engine)
    first = engine.snapshots.segments[0]
    assert twin.snapshots.segments[0] is first and twin.built.model is engine.built.model
    assert twin.snapshots.segments[-1] is not engine.snapshots.segments[-1]
    with pytest.raises(ValueError, match="read-only"):
        first.arrays["qpos"][0] += 1.0
    twin.advance(300 * twin.dt, record_every=1)
    np.testing.assert_array_equal(engine.stacked("qpos"), before)
    engine.advance(300 * engine.dt, record_every=1)  # the original goes on as the twin did
    for field in ("qpos", "qvel", "belt", "sensor", "time"):
        np.testing.assert_array_equal(twin.stacked(field), engine.stacked(field))


def test_a_tail_read_is_the_tail_of_the_stacked_field(skeleton):
    """``stacked(key, start=k)`` (``_settle``'s read of its last window) equals the stacked field
    from row k on, for k before, at and after segment boundaries, negative, and past the end."""
    engine = Engine(build(skeleton, gravity=(0.0, 0.0, -9.81)))
    engine.set_coordinate("knee", "rotation", 1.0)
    for steps in (700, 500, 900):  # a segment (1024 rows) each: no room left in the one before
        engine.advance(steps * engine.dt, record_every=1)
    assert [s.used for s in engine.snapshots.segments] == [700, 500, 900]
    total = len(engine.snapshots)
    for start in (0, 1, 699, 700, 1199, 1200, 1201, total - 1, -1, -250, -total, -total - 5):
        for key, index in (("qvel", ()), ("time", ()), ("restraint", (2, 0)),
                           ("xpos", (slice(None), 2))):
            whole = engine.stacked(key, index)
            tail = engine.stacked(key, index, start=start)
            assert tail.dtype == whole.dtype
            np.testing.assert_array_equal(tail, whole[start:], err_msg=f"{key} from {start}")
    for start in (total, total + 3):  # nothing left: no rows, a row's shape
        empty = engine.stacked("xpos", start=start)
        assert empty.shape == (0,) + engine.stacked("xpos").shape[1:]
    tail = engine.stacked("qvel", start=total - 3)
    tail += 1.0  # a new array, not a view of the record
    np.testing.assert_array_equal(engine.stacked("qvel")[-3:] + 1.0, tail)
