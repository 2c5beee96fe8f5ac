"""A worker reuses a kept run, or a kept positioning, for a point whose model differs only in
values that run never used; the rows are bit for bit those of fresh runs."""

from __future__ import annotations

import math

import pytest

from legsim.scenario import builtin
from legsim.sweep import worker

PARAMETERS = ("model_overrides.ligaments.pitfl.failure_force",
              "model_overrides.plane_contacts.mt1.characteristic.bottoming.tissue_thickness",
              "model_overrides.muscles.soleus.law.A", "model_overrides.ligaments.atfl.law.A",
              "model_overrides.joints.ankle.restraints.rotation.loading.A")
#: (pitfl failure force [N], mt1 tissue thickness [mm], soleus law A, atfl law A, ankle law A
#: [N m]) of consecutive points, and what the worker may do for each given the points before it
POINTS = [
    ((700.0, 11.0, 66.21, 23.72, 1.5), "fresh"),
    ((800.0, 11.0, 66.21, 23.72, 1.5), "run"),   # a higher failure force than any tension reached
    ((800.0, 14.0, 66.21, 23.72, 1.5), "run"),   # a thicker pad than the deepest compression
    ((500.0, 14.0, 66.21, 23.72, 1.5), "run"),   # lower, still above the highest tension
    ((500.0, 14.0, 50.0, 23.72, 1.5), "fresh"),  # a law the run used
    ((500.0, 1.0, 50.0, 23.72, 1.5), "fresh"),   # a pad thinner than the compression: bottoms out
    ((80.0, 14.0, 66.21, 23.72, 1.5), "positioning"),  # ruptures in the impact, not before
    ((90.0, 14.0, 66.21, 23.72, 1.5), "positioning"),  # the kept run ruptured: its positioning
    ((90.0, 14.0, 66.21, 40.0, 1.5), "run"),     # the law of a ligament that stayed slack
    ((90.0, 14.0, 66.21, 40.0, 2.5), "run"),     # the ankle's plantarflexion side: not reached
    ((10.0, 14.0, 66.21, 40.0, 2.5), "fresh"),   # below the positioning's highest tension
]


def _jobs():
    scenario = builtin.load("low-force-dorsiflexed").model_dump(mode="json")
    scenario["duration_ms"] = 20.0
    return [worker.Job(f"r{i}", PARAMETERS, values, scenario, None)
            for i, (values, _) in enumerate(POINTS)]


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a)
                      and math.isnan(b))


def test_reused_runs_and_positionings_give_the_fresh_rows(monkeypatch):
    jobs = _jobs()
    worker.warm()
    done = []
    for name, label in (("trusted_on", "run"), ("simulate_on", "simulated")):
        original = getattr(worker, name)
        monkeypatch.setattr(worker, name, lambda *a, _f=original, _l=label, **k:
                            done.append(_l) or _f(*a, **k))
    retarget = worker.reuse.retarget
    monkeypatch.setattr(worker.reuse, "retarget",
                        lambda *a: done.append("positioning") or retarget(*a))
    prepare = worker.prepare
    monkeypatch.setattr(worker, "prepare", lambda *a: done.append("fresh") or prepare(*a))
    rows = worker.run_points(jobs)
    steps = []
    for label in done:  # one entry per point: what it was computed from
        if label == "simulated":
            continue
        steps.append(label)
    assert steps == [expected for _, expected in POINTS]
    assert rows[6]["status"] == "ok" and rows[6]["first_injury"] != rows[0]["first_injury"]

    worker.warm()  # the same points, each run afresh
    monkeypatch.setattr(worker.reuse, "unused_differences", lambda *a: None)
    fresh = worker.run_points(jobs)
    assert [r["run_id"] for r in rows] == [r["run_id"] for r in fresh]
    for row, again in zip(rows, fresh, strict=True):
        assert row.keys() == again.keys()
        assert all(_same(row[k], again[k]) for k in row), row["run_id"]


@pytest.mark.parametrize("left, workers, expected", [(1110, 2, 8), (20, 2, 5), (3, 2, 1),
                                                      (0, 2, 1), (100, 16, 3)])
def test_chains_shorten_toward_the_end_of_a_sweep(left, workers, expected):
    from legsim.sweep.runner import chain_length

    assert chain_length(left, workers) == expected


@pytest.mark.parametrize("runs, workers", [(1110, 2), (37, 2), (5, 3), (2, 4), (96, 16)])
def test_lanes_send_every_point_once_in_consecutive_chains(runs, workers):
    """Each worker's lane is a contiguous part of the design sent in order, chains of at most
    CHAIN points; a lane that runs dry takes the back half of the longest other one, so every
    point goes out exactly once and the lanes end together (taken in turn, as workers that
    take equally long would)."""
    from legsim.sweep.runner import CHAIN, Lanes

    lanes = Lanes(range(runs), workers)
    sizes = [len(lane) for lane in lanes.lanes]
    assert sum(sizes) == runs and max(sizes) - min(sizes) <= 1
    sent, taken = [], [[] for _ in range(workers)]
    active = list(range(workers))
    while active:
        for lane in list(active):
            chain = lanes.take(lane)
            if not chain:
                active.remove(lane)
                continue
            assert len(chain) <= CHAIN and chain == list(range(chain[0], chain[0] + len(chain)))
            taken[lane].extend(chain)
            sent.extend(chain)
    assert sorted(sent) == list(range(runs))
    # a lane's next chain continues its last one, but where it took another lane's back half:
    # a point whose predecessor ran elsewhere once per lane and per steal, not once per chain
    breaks = sum(1 for lane in taken for a, b in zip(lane, lane[1:]) if b != a + 1)
    assert breaks <= 2 * workers
    assert max(len(lane) for lane in taken) - min(len(lane) for lane in taken) <= CHAIN + 1


def test_a_solved_footplate_pitch_is_never_reused(model):
    """A positioning whose pitch is solved is the last of several, and only its own reach is
    kept: a value it never used may have changed another and so the pitch. Such a run is not
    reused; the same difference is, with the pitch given."""
    from legsim.engine.build import build
    from legsim.engine.step import Engine
    from legsim.scenario import reuse

    reached = reuse.reach(Engine(build(model)))  # nothing reached: no tension, no contact
    old, old_data = worker._judged(model, _scenario({}))
    new, new_data = worker._judged(model, _scenario({"ligaments.atfl.failure_force": 400.0}))
    for pitch, reusable in ((-6.236, True), (None, False)):
        rest = {"footplate": {"rotation_y_deg": pitch}}
        kept = worker.Kept(model, rest, None, old, old_data, None, reached)
        settings = worker._unused(kept, model, rest, new, new_data)
        assert (settings is not None) == reusable, pitch


def _scenario(overrides):
    from legsim.scenario.schema import scenario_from_dict

    data = builtin.load("low-force-dorsiflexed").model_dump(mode="json")
    data["model_overrides"] = overrides
    return scenario_from_dict(data, label="scenario")
