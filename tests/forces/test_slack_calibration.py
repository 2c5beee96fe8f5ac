"""Ligament slack from the range of motion, muscle slack from a pose, and the file writer.

The paper: each ligament tensed to 30-50 N at the limits of normal motion (15 deg dorsiflexion,
25 deg plantarflexion, 10 deg inversion, 12 deg eversion). Forces are evaluated with the compiled
belt kernel on the shipped model, Maxwell branches relaxed (quasi-static, as the calibration is).
"""

import math
import shutil

import mujoco
import numpy as np
import pytest

from legsim.calibration.slack import (
    LIMITS,
    MUSCLE_POSES,
    NEUTRAL,
    belt_lengths,
    calibrate,
    calibrate_ligament_slack,
    muscle_slack_lengths,
    slack_for_force,
    write_slack_lengths,
)
from legsim.engine.build import build
from legsim.forces import belt as B
from legsim.forces.laws import LawPool
from legsim.model.loader import builtin_model_path, load_model

DF, PF, INV, EV = "15 deg dorsiflexion", "25 deg plantarflexion", "10 deg inversion", \
    "12 deg eversion"
#: the kernel evaluates the exponential law as a 101-point table; its chord error at 40 N is
#: below 0.1 % (measured 0.03 %)
TABLE_RTOL = 1e-3


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def calibration(model):
    return calibrate(model, 40.0)


@pytest.fixture(scope="module")
def static_tension(model):
    """{pose: {ligament: quasi-static tension [N]}} at neutral and the four limits."""
    built = build(model)
    data = mujoco.MjData(built.mj)
    pool = LawPool()
    table = B.BeltTable(built, pool)
    law = pool.arrays()
    result = {}
    for pose, angles in {NEUTRAL: {}, **LIMITS}.items():
        data.qpos[:] = built.mj.qpos0
        for (joint, dof), angle in angles.items():
            data.qpos[built.dof(joint, dof).qpos] = math.radians(angle)
        mujoco.mj_forward(built.mj, data)
        table.state[:] = 0.0
        args = (data.xpos, data.xmat, data.xipos, data.cvel, data.subtree_com,
                built.mj.body_rootid, *law, table.i_par, table.f_par, table.points)
        B.belt_forces(0.0, 1e-5, *args, table.state, table.next_state, table.out,
                      np.zeros((built.mj.nbody, 6)), table.work)
        table.state[:, B.E_D] = np.maximum(  # relaxed
            table.out[:, B.OUT_LENGTH] - table.f_par[:, B.MAXWELL_SLACK], 0.0)
        B.belt_forces(0.0, 1e-5, *args, table.state, table.next_state, table.out,
                      np.zeros((built.mj.nbody, 6)), table.work)
        assert np.all(table.out[:, B.OUT_MAXWELL] == 0.0)
        result[pose] = {name.removeprefix("ligament_"): float(t) for name, t in
                        zip(table.names, table.out[:, B.OUT_TENSION]) if name.startswith("lig")}
    return result


def test_every_ligament_carries_30_to_50_N_at_its_limit(calibration, static_tension):
    for name, c in calibration.items():
        tension = static_tension[c.limit][name]
        assert 30.0 <= tension <= 50.0, name
        assert tension == pytest.approx(40.0, rel=TABLE_RTOL), name
        for pose in LIMITS:  # the limit that sets the slack is the one stretching it most
            assert static_tension[pose][name] <= tension * (1 + 1e-12), (name, pose)


def test_the_shipped_model_holds_the_calibration(model, calibration):
    assert calibrate_ligament_slack(model) == {n: c.slack_length for n, c in calibration.items()}
    for name, c in calibration.items():
        # written with 7 significant digits
        assert model.ligaments[name].slack_length.si == pytest.approx(c.slack_length, rel=1e-6)
        assert model.ligaments[name].slack_length.source.endswith(f"40 N at {c.limit}") or \
            c.limit == NEUTRAL
    for name, (slack, _) in muscle_slack_lengths(model).items():
        assert model.muscles[name].slack_length.si == pytest.approx(slack, rel=1e-6)


def test_limits_that_set_the_slack_follow_anatomy_where_the_geometry_does(calibration):
    """PF stretches the anterior ligaments, DF the posterior ones, eversion the deltoid."""
    assert calibration["atfl"].limit == PF and calibration["attl"].limit == PF
    assert calibration["ptfl"].limit == DF and calibration["pttl"].limit == DF
    assert calibration["tcl"].limit == EV


def test_at_inversion_the_deltoid_is_not_loaded_and_at_eversion_it_is(static_tension):
    for name in ("tcl", "pttl", "attl"):
        assert static_tension[INV][name] == 0.0
    assert static_tension[EV]["tcl"] == pytest.approx(40.0, rel=TABLE_RTOL)


def test_cfl_is_stretched_most_by_inversion_and_slack_in_eversion(model, calibration,
                                                               static_tension):
    """The CFL runs from the malleolar tip posterior-inferior to the lateral calcaneal wall: it
    restrains inversion (the sprain's ligament, with the ATFL) and slackens in eversion; the
    tip lies on the talocrural axis, so dorsiflexion leaves it no shorter than neutral."""
    assert calibration["cfl"].limit == INV
    assert static_tension[EV]["cfl"] == 0.0
    lengths = belt_lengths(model, {NEUTRAL: {}, **LIMITS})["ligament_cfl"]
    assert lengths[INV] - lengths[NEUTRAL] > 1e-3       # +1.7 mm at 10 deg inversion
    assert lengths[EV] - lengths[NEUTRAL] < -0.5e-3     # -1.0 mm at 12 deg eversion
    assert lengths[DF] >= lengths[NEUTRAL] >= lengths[PF]


def test_at_inversion_the_cfl_is_taut_and_the_atfl_is_not_moved(model, static_tension):
    """Inversion is subtalar only: it leaves the talus (ATFL) where it is; the CFL stays taut."""
    assert static_tension[INV]["cfl"] > 10.0
    lengths = belt_lengths(model, {NEUTRAL: {}, INV: LIMITS[INV]})["ligament_atfl"]
    assert lengths[INV] == pytest.approx(lengths[NEUTRAL], abs=1e-12)


def test_atfl_lengthens_in_plantarflexion_as_in_vivo_and_not_with_inversion(model):
    """de Asla 2009 (in vivo, docs/parameters.md): the ATFL goes from 16.3 mm at neutral to 20.8 mm
    at maximal plantarflexion (+4.5) and 13.9 mm at maximal dorsiflexion (-2.4). It spans talus
    and fibula: subtalar inversion leaves it as it is, and tilting the talus 5 deg in the mortise
    stretches it 0.4 mm against the CFL's 2.1 mm, so with the ankle near neutral the CFL is the
    collateral that restrains inversion (cutting the ATFL changes no inversion angle between
    10 deg dorsiflexion and 10 deg plantarflexion, Li 2019)."""
    tilt = "5 deg talar tilt"
    poses = {NEUTRAL: {}, **LIMITS, tilt: {("ankle", "second_rotation"): 5.0}}
    lengths = belt_lengths(model, poses)
    atfl = {pose: 1e3 * (length - lengths["ligament_atfl"][NEUTRAL])
            for pose, length in lengths["ligament_atfl"].items()}  # mm from neutral
    cfl_tilt = 1e3 * (lengths["ligament_cfl"][tilt] - lengths["ligament_cfl"][NEUTRAL])
    assert 2.5 < atfl[PF] < 6.5   # +4.9 mm at 25 deg
    assert -4.0 < atfl[DF] < -1.0  # -2.4 mm at 15 deg
    assert atfl[INV] == pytest.approx(0.0, abs=1e-9) and atfl[EV] == pytest.approx(0.0, abs=1e-9)
    assert 0.0 < atfl[tilt] < 0.5 * cfl_tilt


def test_syndesmosis_holds_the_fibula_at_neutral(model, calibration, static_tension):
    lengths = belt_lengths(model, {NEUTRAL: {}, **LIMITS})
    for name in ("aitfl", "pitfl"):
        at = lengths[f"ligament_{name}"]
        assert max(at.values()) - min(at.values()) < 1e-12
        assert calibration[name].limit == NEUTRAL
        for pose in static_tension:
            assert static_tension[pose][name] == pytest.approx(40.0, rel=TABLE_RTOL)


def test_slack_for_force_inverts_the_law(model):
    law = model.ligaments["atfl"].law  # in strain
    slack = slack_for_force(law, 0.0226, 40.0)
    assert float(law.evaluate((0.0226 - slack) / slack)) == pytest.approx(40.0, rel=1e-12)
    # the closed form of A (exp(B eps) - 1) = F
    assert slack == pytest.approx(0.0226 / (1 + math.log1p(40.0 / law.A) / law.B), rel=1e-12)


def test_muscle_slack_is_the_path_length_at_its_pose(model):
    slack = muscle_slack_lengths(model)
    for name, (pose, _) in MUSCLE_POSES.items():
        assert slack[name][0] == belt_lengths(model, {"pose": pose})[f"muscle_{name}"]["pose"]
    # a flexed knee shortens the gastrocnemius path (the paper: slack when seated)
    flexed = belt_lengths(model, {"pose": {("knee", "rotation"): 60.0,
                                           ("ankle", "rotation"): -20.0}})
    assert flexed["muscle_gastrocnemius"]["pose"] < slack["gastrocnemius"][0] - 0.01


def test_write_slack_lengths_rewrites_only_those_lines(tmp_path, model):
    path = tmp_path / "model.toml"
    shutil.copy(builtin_model_path(), path)
    before = path.read_text().splitlines(keepends=True)
    values = {"atfl": 0.0201234567, "pitfl": 0.0175}
    write_slack_lengths(path, values, {"atfl": "40 N at 25 deg plantarflexion"})
    after = path.read_text().splitlines(keepends=True)
    changed = [i for i, (a, b) in enumerate(zip(before, after)) if a != b]
    assert len(before) == len(after) and len(changed) == 2
    assert all(after[i].startswith("slack_length = {value = ") for i in changed)
    edited = load_model(path)
    # 7 significant digits in the file's unit (mm): 0.1 micrometre
    assert edited.ligaments["atfl"].slack_length.si == pytest.approx(0.0201234567, rel=5e-7)
    assert edited.ligaments["atfl"].slack_length.unit == "mm"
    assert edited.ligaments["atfl"].slack_length.source == (
        "calibrated by legsim.calibration.slack: 40 N at 25 deg plantarflexion")
    assert edited.ligaments["pitfl"].slack_length.si == pytest.approx(0.0175, rel=1e-12)
    assert edited.ligaments["cfl"].model_dump() == model.ligaments["cfl"].model_dump()


def test_write_slack_lengths_leaves_the_file_alone_on_an_unknown_name(tmp_path):
    path = tmp_path / "model.toml"
    shutil.copy(builtin_model_path(), path)
    text = path.read_text()
    with pytest.raises(ValueError, match="no slack_length in \\[ligaments.atfll\\]"):
        write_slack_lengths(path, {"atfl": 0.02, "atfll": 0.02})
    assert path.read_text() == text
