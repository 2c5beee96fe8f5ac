"""The model file decides which joints a scenario's posture sets and the positioning holds
(``[posture]``): no joint name is the code's."""

from __future__ import annotations

import re

import numpy as np
import pytest

from legsim import cli
from legsim.model.loader import ModelError, builtin_model_path, model_from_dict
from legsim.scenario import builtin
from legsim.scenario.run import approach_locks, prepare

RENAMED = {"hip": "rig_hip", "knee": "tibiofemoral"}


def _renamed(data: dict) -> dict:
    """The built-in model with its hip and knee joints under other names."""
    data["joints"] = {RENAMED.get(name, name): joint for name, joint in data["joints"].items()}
    posture = data["posture"]
    posture["hip"], posture["knee"] = RENAMED["hip"], RENAMED["knee"]
    posture["locked_while_approaching"] = [RENAMED[j] for j in posture["locked_while_approaching"]]
    return data


def test_renamed_joints_are_placed_held_and_released_as_the_built_in_ones(model, model_dict):
    scenario = builtin.load("low-force-dorsiflexed")
    renamed = model_from_dict(_renamed(model_dict), label="renamed")
    ours, theirs = prepare(model, scenario), prepare(renamed, scenario)
    assert approach_locks(theirs.engine, scenario.name) == (
        "rig_hip_rotation", "rig_hip_slide", "tibiofemoral_rotation", "tibiofemoral_slide")
    # the same leg at t = 0, bit for bit: the posture, the locks and their release acted alike
    np.testing.assert_array_equal(theirs.engine.data.qpos, ours.engine.data.qpos)
    np.testing.assert_array_equal(theirs.engine.data.qvel, ours.engine.data.qvel)
    events = [e.what for e in theirs.events]
    assert "positioning start: rig_hip and tibiofemoral locked, footplate approaching" in events
    assert "rig_hip and tibiofemoral unlocked; harness mass released" in events


@pytest.mark.parametrize("role, value, message", [
    ("knee", "thigh", "posture.knee: no joint 'thigh' in [joints]"),
    ("ankle", "mtp", None),  # a joint that exists and rotates: accepted
    ("hip", "tibia_mid_bracket",
     "posture.hip: joint 'tibia_mid_bracket' (bracket) has no rotation"),
    ("locked_while_approaching", ["hip", "pelvis"],
     "posture.locked_while_approaching: no joint 'pelvis' in [joints]"),
])
def test_a_posture_naming_a_missing_or_fixed_joint_is_refused(model_dict, role, value, message):
    model_dict["posture"][role] = value
    if message is None:
        model_from_dict(model_dict, label="posture")
        return
    with pytest.raises(ModelError, match=re.escape(message)):
        model_from_dict(model_dict, label="posture")


def test_a_model_file_without_posture_runs_no_scenario_and_says_what_to_add(tmp_path, capsys):
    text = builtin_model_path().read_text()
    start = text.index("[posture]")
    end = text.index("\n\n", start)
    path = tmp_path / "no_posture.toml"
    path.write_text(text[:start] + text[end:])
    code = cli.main(["run", "free-swing", "--model", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "the model file has no [posture] section" in err[0]
    assert not (tmp_path / "out").exists()
