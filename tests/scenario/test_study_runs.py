"""What a study's runs share: the model with each run's overrides, kept positionings and runs
reused only where the values that differ were never used (bit for bit the fresh run)."""

from __future__ import annotations

import numpy as np
import pytest

from legsim.engine.build import build
from legsim.forces import belt as blt
from legsim.forces import contact as cnt
from legsim.forces.kernel import ForceSystem
from legsim.model.loader import ModelError, model_from_dict
from legsim.scenario import builtin, reuse
from legsim.scenario.run import Prepared, apply_overrides, prepare, simulate
from legsim.scenario.schema import scenario_from_dict


def _with_overrides(name: str, overrides: dict):
    data = builtin.load(name).model_dump()
    data["model_overrides"] = overrides
    return scenario_from_dict(data, label="scenario")


def _dump(model) -> dict:
    return model.model_dump(mode="json", exclude_none=True)


def test_overrides_give_the_model_a_whole_validation_gives_and_leave_the_base_alone(model):
    """apply_overrides copies only the tables it changes: each run's model is the one the
    loader makes of the whole content with the overrides, and neither the base model nor an
    earlier run's model changes."""
    whole = model.model_dump(mode="json", exclude_none=True)
    first = {"ligaments.atfl.failure_force": 150.0, "joints.ankle.restraints.rotation.damping":
             0.7, "plane_contacts.mt1.characteristic.bottoming.tissue_thickness": 6.0}
    second = {"ligaments.atfl.failure_force": 300.0, "muscles.soleus.law.A": 50.0}
    a = apply_overrides(model, _with_overrides("low-force-dorsiflexed", first))
    b = apply_overrides(model, _with_overrides("low-force-dorsiflexed", second))
    for judged, overrides in ((a, first), (b, second)):
        assert _dump(judged) == _dump(model_from_dict(whole, overrides=overrides))
    assert a.ligaments["atfl"].failure_force.si == pytest.approx(150.0)
    assert b.ligaments["atfl"].failure_force.si == pytest.approx(300.0)
    assert _dump(b)["plane_contacts"]["mt1"] == whole["plane_contacts"]["mt1"]
    assert _dump(model) == whole


@pytest.mark.parametrize("overrides", [
    {"ligaments.atfl.failure_force": -5.0},
    {"ligaments.atfl.failure_forse": 200.0},
    {"plane_contacts.heel.characteristic.bottoming.tissue_thickness": 0.0},
    {"joints.ankle.restraints.rotation.damping": "soft"}])
def test_a_bad_override_is_refused_with_the_loaders_message(model, overrides):
    whole = model.model_dump(mode="json", exclude_none=True)
    with pytest.raises(ModelError) as loader:
        model_from_dict(whole, label="low-force-dorsiflexed model_overrides",
                        overrides=overrides)
    with pytest.raises(ModelError) as run:
        apply_overrides(model, _with_overrides("low-force-dorsiflexed", overrides))
    assert str(run.value) == str(loader.value)


# -- reuse: values a run never used ------------------------------------------------------------

SHORT = 8.0  # [ms] of impact: the positioning is what is reused


def _short(overrides: dict):
    data = builtin.load("low-force-dorsiflexed").model_dump()
    data.update(duration_ms=SHORT, model_overrides=overrides)
    return scenario_from_dict(data, label="scenario")


def _content(judged) -> dict:
    return judged.model_dump(mode="json", exclude_none=True)


@pytest.fixture(scope="module")
def positioned(model):
    """The built-in leg positioned for a short low-force-dorsiflexed run, and what it reached."""
    scenario = _short({})
    prepared = prepare(model, scenario)
    return scenario, prepared, reuse.reach(prepared.engine)


def _settings(model, positioned, overrides):
    scenario, _, reached = positioned
    old = apply_overrides(model, scenario)
    new = apply_overrides(model, _short(overrides))
    return reuse.unused_differences(reached, old, new, _content(old), _content(new))


def _same_channels(a, b) -> None:
    assert a.names() == b.names()
    np.testing.assert_array_equal(a.time_s, b.time_s)
    for name in a.names():
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert [(e.time_s, e.what, e.element, e.value) for e in a.events] == \
        [(e.time_s, e.what, e.element, e.value) for e in b.events]
    for key in ("complete", "reliable", "unreliable", "energy_error", "steps"):
        assert a.solver.get(key) == b.solver.get(key), key


def _seeded_unused(rng, model, reached) -> dict:
    """Values the positioning never used, drawn over what the schema accepts: failure forces
    from the highest tension a belt carried (below the force it ran with, too) to 3 times that
    force, bottoming past every pad's deepest penetration, damping of the contacts that never
    touched."""
    rows = reached.rows
    overrides = {}
    for name in model.ligaments:
        if rng.random() < 0.5:
            row = rows[("belts", f"ligament_{name}")]
            highest = max(reached.highest[row], 1.0)
            overrides[f"ligaments.{name}.failure_force"] = float(
                rng.uniform(highest, 3.0 * reached.failure[row]))
    soleus = rows[("belts", "muscle_soleus")]
    overrides["achilles.failure_force"] = float(rng.uniform(
        reached.group_highest[soleus], 2.0 * model.achilles.failure_force.si))
    for section in ("plane_contacts", "ellipsoid_contacts"):
        table = reuse.CONTACT_TABLES[section]
        for name, contact in getattr(model, section).items():
            peak = reached.peak[table][rows[(table, name)]]
            key = f"{section}.{name}.characteristic"
            if contact.characteristic.bottoming is not None:
                overrides[f"{key}.bottoming.tissue_thickness"] = float(
                    1e3 * peak + rng.uniform(0.01, 10.0))  # [mm], the file's unit
                overrides[f"{key}.bottoming.bone_stiffness"] = float(rng.uniform(1.0, 60.0))
            if peak == 0.0 and contact.characteristic.damping is not None:
                overrides[f"{key}.damping"] = float(rng.uniform(0.0, 400.0))
    return overrides


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_positioning_retargeted_to_unused_values_gives_the_fresh_run_bit_for_bit(
        model, positioned, seed):
    _, prepared, reached = positioned
    rng = np.random.default_rng(seed)
    overrides = _seeded_unused(rng, model, reached)
    settings = _settings(model, positioned, overrides)
    assert settings, "seeded values the positioning never used must be reusable"
    varied = _short(overrides)
    judged = apply_overrides(model, varied)
    engine = reuse.retarget(prepared.engine, settings, judged)
    retargeted = Prepared(model, varied, engine, prepared.events)
    fresh = simulate(model, varied)
    _same_channels(simulate(model, varied, prepared=retargeted), fresh)
    tables = ForceSystem(build(judged))  # the values the new model's tables hold
    for attribute, columns in (("belts", (blt.FAILURE, blt.GROUP_FAILURE)),
                               *((a, (cnt.TISSUE_THICKNESS, cnt.BONE_STIFFNESS, cnt.DAMPING))
                                 for a in reuse.CONTACT_TABLES.values())):
        for column in columns:
            np.testing.assert_array_equal(getattr(engine.forces, attribute).f_par[:, column],
                                          getattr(tables, attribute).f_par[:, column])
    np.testing.assert_array_equal(prepared.engine.forces.belts.f_par[:, blt.FAILURE],
                                  reached.failure)  # the kept positioning left as it was


def test_values_the_positioning_did_use_are_positioned_again(model, positioned):
    """A failure force below the highest tension a belt carried, a tissue thickness below a
    pad's deepest penetration, the damping of a contact that touched, any other value: not
    reusable; and each does change the run (the check is not vacuous)."""
    _, prepared, reached = positioned
    rows = reached.rows
    tension = prepared.engine.stacked("belt")[:, rows[("belts", "ligament_pitfl")],
                                              blt.OUT_TENSION]
    peak_mt1 = reached.peak["plane_contacts"][rows[("plane_contacts", "mt1")]]
    lower = float(reached.highest[rows[("belts", "ligament_ptfl")]] * 0.9)
    assert tension.max() <= reached.highest[rows[("belts", "ligament_pitfl")]]
    assert _settings(model, positioned, {"ligaments.ptfl.failure_force": lower}) is None
    assert _settings(model, positioned, {"muscles.soleus.law.A": 50.0}) is None
    assert _settings(model, positioned,
                     {"plane_contacts.heel.characteristic.damping": 200.0}) is None
    engaging = {"ligaments.pitfl.failure_force": float(0.5 * tension.max()),
                "plane_contacts.mt1.characteristic.bottoming.tissue_thickness":
                    float(0.5e3 * peak_mt1)}
    for key, value in engaging.items():
        assert _settings(model, positioned, {key: value}) is None, key
        varied = prepare(model, _short({key: value}))
        assert not np.array_equal(varied.engine.stacked("qpos"),
                                  prepared.engine.stacked("qpos")), key


# -- reuse: belts that stayed slack, the side of a restraint never reached --------------------

def _slack_belts(model, reached) -> list[tuple[str, str]]:
    """(section, name) of every belt whose longest length stayed within both its slacks."""
    slack = []
    for section in ("ligaments", "muscles"):
        for name, belt in getattr(model, section).items():
            row = reached.rows[("belts", f"{section[:-1]}_{name}")]
            if all(reached.longest[row] <= s for s in reuse._slacks(belt)):
                slack.append((section, name))
    return slack


def _seeded_never_engaged(rng, model, reached) -> dict:
    """Values of belts that stayed slack (law A and B, Maxwell spring and damper, each 0.1-10
    times the model's, log-uniform) and of the ankle's plantarflexion side, which the
    dorsiflexed positioning never reached (A and B 0.2-5 times), drawn over what the schema
    accepts."""
    overrides = {}
    for section, name in _slack_belts(model, reached):
        belt = getattr(model, section)[name]
        key = f"{section}.{name}"
        values = {f"{key}.law.A": belt.law.A, f"{key}.law.B": belt.law.B}
        if belt.maxwell is not None:
            values[f"{key}.maxwell.spring.k"] = belt.maxwell.spring.k
            values[f"{key}.maxwell.damping"] = belt.maxwell.damping.value
        for path, value in values.items():
            if value is not None and rng.random() < 0.7:
                overrides[path] = float(value * np.exp(rng.uniform(np.log(0.1), np.log(10.0))))
    ankle = model.joints["ankle"].restraints["rotation"].loading
    for letter in ("A", "B"):
        overrides[f"joints.ankle.restraints.rotation.loading.{letter}"] = float(
            getattr(ankle, letter) * np.exp(rng.uniform(np.log(0.2), np.log(5.0))))
    return overrides


def test_the_positioning_leaves_four_belts_slack_and_the_ankle_plantarflexion_side_unreached(
        model, positioned):
    """What the rules below stand on, for the dorsiflexed positioning: belts whose longest
    length stayed within their slacks (their Maxwell dampers at exactly 0), and the ankle's
    positive (plantarflexion) side with a peak of exactly 0."""
    _, prepared, reached = positioned
    slack = _slack_belts(model, reached)
    assert len(slack) >= 2
    rows = [reached.rows[("belts", f"{section[:-1]}_{name}")] for section, name in slack]
    assert np.all(reached.damper[rows] == 0.0)
    recorded = prepared.engine.stacked("belt")[:, :, blt.OUT_LENGTH].max(axis=0)
    assert np.all(reached.longest >= recorded)  # the samples are some of the steps
    assert reached.positive[reached.rows[("restraints", "ankle_rotation")]] == 0.0


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_positioning_retargeted_to_a_slack_belts_or_an_unreached_sides_values_is_the_fresh_one(
        model, positioned, seed):
    """Laws, Maxwell springs and dampers of belts that stayed slack, and the ankle's law on the
    side it never reached, at seeded values: the retargeted positioning gives the fresh run's
    channels, events and solver flags bit for bit, and its belt parameters and law tables are
    those of a fresh build of the new model."""
    _, prepared, reached = positioned
    overrides = _seeded_never_engaged(np.random.default_rng(seed), model, reached)
    settings = _settings(model, positioned, overrides)
    assert settings, "values the positioning never used must be reusable"
    varied = _short(overrides)
    judged = apply_overrides(model, varied)
    engine = reuse.retarget(prepared.engine, settings, judged)
    tables = ForceSystem(build(judged))
    for array in ("f_par", "i_par"):
        np.testing.assert_array_equal(getattr(engine.forces.belts, array),
                                      getattr(tables.belts, array))
    for array in ("law_x", "law_y", "law_n"):
        np.testing.assert_array_equal(getattr(engine.forces, array), getattr(tables, array))
    engine.forces.hasten_creep(1.0)  # the model's creep rates it restores are the new ones too
    np.testing.assert_array_equal(engine.forces.belts.f_par, tables.belts.f_par)
    _same_channels(simulate(model, varied, prepared=Prepared(model, varied, engine,
                                                             prepared.events)),
                   simulate(model, varied))
    kept = ForceSystem(build(apply_overrides(model, _short({}))))
    np.testing.assert_array_equal(prepared.engine.forces.law_y, kept.law_y)  # left as it was


def test_values_a_taut_belt_or_a_reached_side_used_are_positioned_again(model, positioned):
    """A taut belt's law, a slack length short enough that the belt would have pulled, the
    ankle's law on the side it reached (and, by the energies, which run through the negative
    side's node integrals, not its unreached side either way), and a restraint reached on both
    sides: not reusable, and each does change the positioning (the check is not vacuous)."""
    _, prepared, reached = positioned
    atfl = reached.longest[reached.rows[("belts", "ligament_atfl")]]
    engaging = {"ligaments.ptfl.law.A": 2.0 * model.ligaments["ptfl"].law.A,
                "ligaments.atfl.slack_length": float(1e3 * atfl - 1.0),  # [mm]: 1 mm taut
                "joints.ankle.restraints.rotation.loading.A_negative": 3.0,
                "joints.subtalar.restraints.rotation.loading.A":
                    2.0 * model.joints["subtalar"].restraints["rotation"].loading.A}
    for key, value in engaging.items():
        assert _settings(model, positioned, {key: value}) is None, key
        again = prepare(model, _short({key: value}))
        assert not np.array_equal(again.engine.stacked("qpos"),
                                  prepared.engine.stacked("qpos")), key
    assert _settings(model, positioned, {"ligaments.atfl.slack_length":
                                         float(1e3 * atfl + 5.0)}) is None  # L - L0: a channel
