"""A long record streams to disk: the same snapshots and channels, bit for bit, with a bounded
number of rows in memory; deep copies share the files, which go when the last copy does."""

from __future__ import annotations

import copy
import gc

import numpy as np
import pytest

from legsim.channels.raw import raw_result
from legsim.engine import recording
from legsim.engine.build import build
from legsim.engine.recording import FIELDS, Segment, Spilled
from legsim.engine.step import Engine
from legsim.model.loader import load_model
from legsim.scenario import builtin
from legsim.scenario.run import simulate

SPILL = 120  # rows held before a spill, in these tests
SEGMENT = 50


def _swing(skeleton, seconds=0.06):
    engine = Engine(build(skeleton, gravity=(0.0, 0.0, -9.81)))
    engine.set_coordinate("knee", "rotation", 1.0)
    engine.advance(seconds, record_every=10)
    return engine


@pytest.fixture
def small_spills(monkeypatch):
    monkeypatch.setattr(recording, "SPILL_ROWS", SPILL)
    monkeypatch.setattr(recording, "SEGMENT_ROWS", SEGMENT)


def test_a_spilled_record_reads_back_bit_for_bit(skeleton, monkeypatch):
    whole = _swing(skeleton)
    monkeypatch.setattr(recording, "SPILL_ROWS", SPILL)
    monkeypatch.setattr(recording, "SEGMENT_ROWS", SEGMENT)
    spilled = _swing(skeleton)
    kinds = [type(s) for s in spilled.snapshots.segments]
    assert Spilled in kinds and not any(isinstance(s, Spilled) for s in whole.snapshots.segments)
    *finished, last = spilled.snapshots.segments
    assert isinstance(last, Segment)  # in memory: the segment being written, and fewer than
    assert sum(s.used for s in finished if isinstance(s, Segment)) < SPILL  # SPILL rows before
    assert len(spilled.snapshots) == len(whole.snapshots) == 600
    for field in FIELDS:
        np.testing.assert_array_equal(spilled.stacked(field), whole.stacked(field))
    np.testing.assert_array_equal(spilled.stacked("restraint", (2, 0)),
                                  whole.stacked("restraint")[:, 2, 0])
    np.testing.assert_array_equal(spilled.stacked("restraint", (slice(None), 1)),
                                  whole.stacked("restraint")[:, :, 1])
    for i in (0, 119, 120, 333, -1):
        a, b = spilled.snapshots[i], whole.snapshots[i]
        assert a.keys() == b.keys() and a["time"] == b["time"]
        for key in FIELDS:
            np.testing.assert_array_equal(a[key], b[key])
    ra, rb = raw_result(spilled, "swing", 1e4), raw_result(whole, "swing", 1e4)
    assert ra.names() == rb.names()
    for name in ra.names():
        np.testing.assert_array_equal(ra[name], rb[name])


def test_a_tail_read_of_a_spilled_record_is_the_tail_of_the_whole(skeleton, monkeypatch):
    """``stacked(key, start=k)`` on a record partly on disk equals the record held in memory
    from row k on: k in a spilled block, at its end, in the segments in memory, negative."""
    def pieces():  # 600 rows in six advances: segments of 100 rows, spilled two by two
        engine = _swing(skeleton, 0.01)
        for _ in range(5):
            engine.advance(0.01, record_every=10)
        return engine

    whole = pieces()
    monkeypatch.setattr(recording, "SPILL_ROWS", SPILL)
    monkeypatch.setattr(recording, "SEGMENT_ROWS", SEGMENT)
    spilled = pieces()
    blocks = [(type(s), s.used) for s in spilled.snapshots.segments]
    assert [kind for kind, _ in blocks].count(Spilled) >= 2 and blocks[-1][0] is Segment, blocks
    edges = np.cumsum([used for _, used in blocks])
    starts = {0, 1, 599, -1, -130, -600, *edges[:-1].tolist(), *(edges[:-1] - 1).tolist(),
              *(edges[:-1] + 7).tolist()}
    for start in sorted(starts):
        for key, index in (("qpos", ()), ("time", ()), ("restraint", (2, 0)),
                           ("restraint", (slice(None), 1))):
            np.testing.assert_array_equal(spilled.stacked(key, index, start=start),
                                          whole.stacked(key, index)[start:],
                                          err_msg=f"{key} {index} from {start}")


def test_copies_share_the_files_which_go_with_the_last_copy(skeleton, small_spills):
    engine = _swing(skeleton)
    block = next(s for s in engine.snapshots.segments if isinstance(s, Spilled))
    folder = block.folder
    twin = copy.deepcopy(engine)
    assert any(s is block for s in twin.snapshots.segments)
    twin.advance(0.02, record_every=10)  # the copy goes on; the original is unchanged
    assert len(twin.snapshots) == 800 and len(engine.snapshots) == 600
    np.testing.assert_array_equal(twin.stacked("qpos")[:600], engine.stacked("qpos"))
    del engine, block
    gc.collect()
    assert folder.is_dir()  # still used by the copy
    del twin
    gc.collect()
    assert not folder.exists()


def test_a_scenario_streamed_to_disk_gives_the_same_channels(small_spills, monkeypatch):
    model = load_model()
    scenario = builtin.load("free-swing").model_copy(update={"duration_ms": 40.0})
    streamed = simulate(model, scenario)
    monkeypatch.setattr(recording, "SPILL_ROWS", 10**9)
    held = simulate(model, scenario)
    assert streamed.names() == held.names()
    for name in held.names():
        np.testing.assert_array_equal(streamed[name], held[name])
