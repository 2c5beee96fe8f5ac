"""A leg at rest after the harness ramp creeps on hastened (its Maxwell dampers and friction slip
faster, up to a creep speed) and the clock is held for the time saved
(``positioning.hold_at_rest``): it reaches t = 0 as the leg stepped through the whole phase
does.

For the built-in conditions, rolled, pitched and heavily preloaded variants and seeded points
spread over the scenario's domain (plate pitch and roll, harness and bracing preload up to
heavy, knee and ankle start), a held run and one stepped throughout (``hold_at_rest = false``)
agree at t = 0: tibia preload (mean over -10...0 ms), plantar and footplate forces within
0.01 %, ankle and subtalar angles within 0.002 deg, and the impact peaks of footplate and tibia
within 0.01 %. A leg not at rest early enough (a plate pitched -20 deg, its forefoot sliding) is
stepped throughout.
"""

from __future__ import annotations

import numpy as np
import pytest

from legsim.channels import metrics
from legsim.engine.build import build
from legsim.forces import belt as blt
from legsim.forces import contact as cnt
from legsim.forces.kernel import ForceSystem
from legsim.model.loader import read_toml
from legsim.scenario import builtin
from legsim.scenario.run import simulate
from legsim.scenario.schema import scenario_from_dict

ANGLES = ("ankle_dorsiflexion_deg", "ankle_inversion_deg", "subtalar_inversion_deg")
FORCES = ("heel_contact_N", "mt1_contact_N", "mt5_contact_N", "footplate_force_N")
PEAKS = ("footplate_force_N", "tibia_compression_N")
REL, ANGLE_DEG = 1e-4, 0.002


def _seeded_points(count=4, seed=17):
    """Scenario changes spread over the domain (Latin-hypercube-like strata per axis)."""
    rng = np.random.default_rng(seed)
    axes = {"roll": (-20.0, 20.0), "pitch": (-15.0, 15.0), "harness": (200.0, 2000.0),
            "bracing": (0.0, 400.0), "knee": (30.0, 90.0), "ankle": (-20.0, 20.0)}
    strata = {k: rng.permutation(count) for k in axes}
    points = []
    for i in range(count):
        point = {k: lo + (strata[k][i] + rng.random()) / count * (hi - lo)
                 for k, (lo, hi) in axes.items()}
        points.append(point)
    return points


def _variant(base: str, point: dict | None, hold: bool):
    data = read_toml(builtin.path(base))
    data["duration_ms"] = 20.0  # both built-in pulses peak within it
    if point is not None:
        data["footplate"]["rotation_x_deg"] = point["roll"]
        data["footplate"]["rotation_y_deg"] = point["pitch"]
        data["preload"] = {"harness_N": point["harness"], "bracing_N": point["bracing"]}
        data["knee"] = {"initial_flexion_deg": point["knee"]}
        data["ankle"] = {"initial_flexion_deg": point["ankle"]}
    data["positioning"] = {"hold_at_rest": hold}
    return scenario_from_dict(data)


def _changed(base: str, **changes) -> dict:
    """A built-in's own values with ``changes`` (roll, pitch, harness, bracing, knee, ankle)."""
    s = builtin.load(base)
    point = {"roll": s.footplate.rotation_x_deg, "pitch": s.footplate.rotation_y_deg,
             "harness": s.preload.harness_N, "bracing": s.preload.bracing_N,
             "knee": s.knee.initial_flexion_deg, "ankle": s.ankle.initial_flexion_deg}
    return {**point, **changes}


#: variants of the built-ins that come to rest early and are held: rolled, pitched and heavily
#: preloaded
HELD = [("high-force-plantarflexed", _changed("high-force-plantarflexed", roll=-15.0)),
        ("high-force-plantarflexed", _changed("high-force-plantarflexed", roll=15.0)),
        ("high-force-plantarflexed", _changed("high-force-plantarflexed", pitch=10.0)),
        ("low-force-dorsiflexed", _changed("low-force-dorsiflexed", harness=2000.0)),
        ("low-force-dorsiflexed", _changed("low-force-dorsiflexed", harness=1500.0,
                                           bracing=300.0))]
#: a plate pitched -20 deg: the forefoot slides, the leg is not at rest early enough
SLIDING = ("low-force-dorsiflexed", _changed("low-force-dorsiflexed", pitch=-20.0))
#: the built-ins, the variants above, and seeded points (of these four only the last comes to
#: rest early enough: the others are stepped throughout and must agree exactly)
CASES = [("low-force-dorsiflexed", None), ("high-force-plantarflexed", None), *HELD, SLIDING] + [
    ("low-force-dorsiflexed" if i % 2 == 0 else "high-force-plantarflexed", p)
    for i, p in enumerate(_seeded_points())]
IDS = ["A", "B", "B-rolled-15", "B-rolled+15", "B-pitched+10", "A-harness-2000",
       "A-harness-1500-bracing-300", "A-pitched-20"] + [f"seeded{i}" for i in range(4)]


@pytest.fixture(scope="module", params=range(len(CASES)), ids=IDS)
def runs(request, model):
    """(held run, run stepped throughout) of one case."""
    base, point = CASES[request.param]
    return simulate(model, _variant(base, point, True)), simulate(model, _variant(base, point,
                                                                                  False))


def _at_zero(result, name):
    return float(result[name][int(np.argmin(np.abs(result.time_s)))])


def _held_ms(result):
    return [e.value * 1e3 for e in result.events if e.what.startswith("leg at rest")]


def test_the_built_ins_are_held_and_take_fewer_steps(model):
    for name in ("low-force-dorsiflexed", "high-force-plantarflexed"):
        held, stepped = (simulate(model, _variant(name, None, h)) for h in (True, False))
        assert _held_ms(held) and _held_ms(held)[0] > 100.0
        assert not _held_ms(stepped)
        step = held.solver["positioning_time_step_s"]
        saved = stepped.solver["steps"] - held.solver["steps"]
        assert saved == round(_held_ms(held)[0] * 1e-3 / step)  # the held time, no step in it


def test_rolled_pitched_and_heavily_preloaded_legs_are_held(model):
    held = [bool(_held_ms(simulate(model, _variant(b, p, True)))) for b, p in HELD]
    assert held == [True] * len(HELD)


def test_a_leg_not_at_rest_early_enough_is_stepped_throughout(model):
    held, stepped = (simulate(model, _variant(*SLIDING, hold)) for hold in (True, False))
    assert not _held_ms(held)
    assert held.solver["steps"] == stepped.solver["steps"]
    np.testing.assert_array_equal(held["mt1_contact_N"], stepped["mt1_contact_N"])


def _friction(table, row, speed, factor):
    """The regularised friction force (stick spring off) of contact ``row`` sliding at
    ``speed`` [m/s] under a 100 N normal force, its rates hastened ``factor`` times."""
    f_par = table.f_par.copy()
    f_par[row, cnt.FRICTION_STIFFNESS] = 0.0
    inv_mass = f_par[row, cnt.INV_MASS] + 0.01 * f_par[row, cnt.INV_INERTIA]  # |r| = 0.1 m
    state, out = np.zeros_like(table.state), np.zeros_like(table.out)
    cnt.friction_force(f_par, row, 100.0, np.array([speed, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]),
                       2.5e-5, inv_mass, state, state.copy(), out)
    return out[row, cnt.OUT_FRICTION_VEC]


def test_the_hastened_creep_gives_the_forces_of_the_slower_one(model):
    """``hasten_creep(s)``: at s times the speed the friction of every plantar pad (below its
    slip velocity, where it is rate dependent) and the Maxwell dampers' rates are those of the
    leg's own speed; ``hasten_creep(1)`` gives back the model's values bit for bit."""
    forces = ForceSystem(build(model))
    pads, belts = forces.plane_contacts, forces.belts
    before = {name: getattr(forces, name).f_par.copy() for name in ("plane_contacts", "belts")}
    slow = [_friction(pads, row, 1e-3, 1.0) for row in range(len(pads.names))]
    forces.hasten_creep(8.0)
    for row, own in enumerate(slow):
        assert abs(own) > 0.1  # a real friction force, below the 60 N of sliding at mu 0.6
        assert _friction(pads, row, 8e-3, 8.0) == pytest.approx(own, rel=1e-12)
    maxwell = before["belts"][:, blt.MAXWELL_DAMPING]
    np.testing.assert_allclose(belts.f_par[:, blt.MAXWELL_DAMPING], maxwell / 8.0, rtol=1e-15)
    forces.hasten_creep(1.0)
    for name, f_par in before.items():
        np.testing.assert_array_equal(getattr(forces, name).f_par, f_par)


def test_the_record_keeps_one_rate_and_holds_the_state(runs):
    held, stepped = runs
    np.testing.assert_allclose(held.time_s, stepped.time_s, rtol=0.0, atol=1e-9)
    for event in held.events:
        if event.what.startswith("leg at rest"):
            half = 0.5 / held.output_rate_hz  # the held samples: from the event to its end
            inside = ((held.time_s > event.time_s - half)
                      & (held.time_s < event.time_s + event.value - half))
            assert inside.sum() > 100
            angle = held["ankle_dorsiflexion_deg"][inside]
            assert np.ptp(angle) == 0.0  # held: the state of the sample before it


def test_tibia_preload_matches(runs):
    held, stepped = runs
    a, b = (metrics.preload_level(r.time_s, r["tibia_compression_N"]) for r in (held, stepped))
    assert a == pytest.approx(b, rel=REL)


@pytest.mark.parametrize("channel", ANGLES)
def test_foot_angles_at_t0_match(runs, channel):
    held, stepped = runs
    assert _at_zero(held, channel) == pytest.approx(_at_zero(stepped, channel), abs=ANGLE_DEG)


@pytest.mark.parametrize("channel", FORCES)
def test_plantar_and_footplate_forces_at_t0_match(runs, channel):
    held, stepped = runs
    value = _at_zero(stepped, channel)
    if value < 5.0:  # a pad off the plate (a rolled plate lifts one metatarsal head)
        assert _at_zero(held, channel) < 5.0
        return
    assert _at_zero(held, channel) == pytest.approx(value, rel=REL)


@pytest.mark.parametrize("channel", PEAKS)
def test_impact_peaks_match(runs, channel):
    held, stepped = runs
    peaks = [metrics.peak(r.time_s[r.time_s >= 0], r[channel][r.time_s >= 0])[0]
             for r in (held, stepped)]
    assert peaks[0] == pytest.approx(peaks[1], rel=REL)
