"""What a study's runs share: the model with each run's overrides, kept positionings and runs
reused only where the values that differ were never used (bit for bit the fresh run)."""

from __future__ import annotations

import pytest

from legsim.model.loader import ModelError, model_from_dict
from legsim.scenario import builtin
from legsim.scenario.run import apply_overrides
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
