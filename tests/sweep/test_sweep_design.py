"""The sweep file: designs, run ids, paths and the errors of bad files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from legsim.scenario.schema import scenario_from_dict
from legsim.sweep.design import SweepError, apply_point, load_sweep

KNEE = "knee.initial_flexion_deg"
DAMPING = "model_overrides.joints.knee.restraints.slide.damping"


def test_grid_runs_every_combination_in_file_order(sweep_file):
    plan = load_sweep(sweep_file("""
        design = "grid"
        [parameters]
        "knee.initial_flexion_deg" = [40.0, 60.0, 80.0]
        model_overrides."joints.knee.restraints.slide.damping" = [400.0, 600.0]
        """))
    assert plan.parameters == (KNEE, DAMPING)  # TOML's dotted key joined into one path
    assert [p.values for p in plan] == [(40.0, 400.0), (40.0, 600.0), (60.0, 400.0),
                                        (60.0, 600.0), (80.0, 400.0), (80.0, 600.0)]
    assert len(plan) == 6


def test_run_ids_are_stable_and_follow_base_and_values(sweep_file, short_base, tmp_path):
    body = """
        design = "grid"
        [parameters]
        "knee.initial_flexion_deg" = [40.0, 60.0]
        """
    first = [p.run_id for p in load_sweep(sweep_file(body))]
    again = [p.run_id for p in load_sweep(sweep_file(body, name="copy.toml"))]
    assert first == again and len(set(first)) == 2
    other_base = tmp_path / "longer.toml"
    other_base.write_text(short_base.read_text().replace("duration_ms = 12.0",
                                                         "duration_ms = 13.0"))
    moved = [p.run_id for p in load_sweep(sweep_file(body, name="o.toml", base=other_base))]
    assert set(moved).isdisjoint(first)  # a changed base never resumes the old runs


def test_latin_hypercube_puts_one_point_in_every_stratum(sweep_file):
    n = 20
    text = f"""
        design = "lhs"
        samples = {n}
        seed = 7
        [parameters]
        "knee.initial_flexion_deg" = {{min = 30.0, max = 90.0}}
        model_overrides."joints.knee.restraints.slide.damping" = {{min = 250.0, max = 750.0}}
        """
    values = np.array([p.values for p in load_sweep(sweep_file(text))])
    assert values.shape == (n, 2)
    for column, (low, high) in zip(values.T, [(30.0, 90.0), (250.0, 750.0)], strict=True):
        strata = np.floor((column - low) / (high - low) * n).astype(int)
        assert sorted(strata) == list(range(n))  # the Latin property, exactly
    same = np.array([p.values for p in load_sweep(sweep_file(text, name="again.toml"))])
    assert np.array_equal(values, same)
    other = load_sweep(sweep_file(text.replace("seed = 7", "seed = 8"), name="seed8.toml"))
    assert not np.array_equal(values, np.array([p.values for p in other]))


def test_random_design_is_uniform_within_the_range(sweep_file):
    plan = load_sweep(sweep_file("""
        design = "random"
        samples = 400
        seed = 2
        [parameters]
        "ankle.initial_flexion_deg" = {min = -10.0, max = 30.0}
        """))
    x = np.array([p.values[0] for p in plan])
    assert x.min() >= -10.0 and x.max() < 30.0
    # the mean of 400 uniform draws: 10 +- 40/sqrt(12 * 400) = 0.58 (1 sd); 4 sd allowed
    assert abs(x.mean() - 10.0) < 4 * 40.0 / math.sqrt(12 * 400)


def test_a_point_validates_through_the_scenario_schema(sweep_file):
    plan = load_sweep(sweep_file("""
        design = "grid"
        [parameters]
        "knee.initial_flexion_deg" = [45.0]
        "solver.time_step_s" = [2e-5]
        model_overrides."joints.knee.restraints.slide.damping" = [420.0]
        """))
    point = next(iter(plan))
    data = apply_point(plan.scenario, plan.parameters, point.values)
    scenario = scenario_from_dict(data)
    assert scenario.knee.initial_flexion_deg == 45.0
    assert scenario.solver.time_step_s == 2e-5  # a table the base lacks is created
    assert scenario.model_overrides == {"joints.knee.restraints.slide.damping": 420.0}
    assert "solver" not in plan.scenario  # the base is left as it was


LHS4 = 'design = "lhs"\nsamples = 4\n[parameters]\n"knee.initial_flexion_deg" = '


@pytest.mark.parametrize("body, message", [
    ('design = "grid"\n[parameters]\n"knee.initial_flexon_deg" = [40.0]\n',
     'parameters."knee.initial_flexon_deg": the scenario has no key'),
    (('design = "grid"\n[parameters]\nmodel_overrides."joints.knee.restraints.slide.dampng" '
      '= [1.0]\n'), "the model file has no key 'joints.knee.restraints.slide.dampng'"),
    ('design = "grid"\n[parameters]\nmodel_overrides."joints.knee.restraints.slide" = [1.0]\n',
     "is a table of the model file; name one of its keys (loading, "),
    ('design = "lhs"\nsamples = 4\n[parameters]\n"knee.initial_flexion_deg" = [40.0]\n',
     "design = 'lhs' takes a range"),
    ('design = "grid"\n[parameters]\n"knee.initial_flexion_deg" = {min = 1.0, max = 2.0}\n',
     "design = 'grid' takes a list of values"),
    (LHS4 + '{min = 50.0, max = 40.0}\n',
     'parameters."knee.initial_flexion_deg": min (50) must be'),
    (LHS4 + '{min = 1.0, maxx = 2.0}\n',
     'parameters."knee.initial_flexion_deg".maxx: unknown key'),
    (LHS4 + '{min = 1.0, max = inf}\n', 'parameters."knee.initial_flexion_deg".max:'),
    ('design = "lhs"\n[parameters]\n"knee.initial_flexion_deg" = {min = 1.0, max = 2.0}\n',
     "samples: design = 'lhs' needs samples >= 1"),
    ('design = "grid"\nsamples = 5\n[parameters]\n"knee.initial_flexion_deg" = [1.0]\n',
     "samples: only for lhs/random"),
    ('design = "grid"\n[parameters]\n"knee.initial_flexion_deg" = [1.0, 1.0]\n',
     "a value is listed twice"),
    ('design = "latin"\n[parameters]\n"knee.initial_flexion_deg" = [1.0]\n', "design: Input"),
    ('design = "grid"\nsampels = 0\n[parameters]\n"knee.initial_flexion_deg" = [1.0]\n',
     "sampels: unknown key"),
    ('design = "grid"\n[parameters]\n', "parameters: "),
    ('design = "grid"\n[parameters\n', "not valid TOML"),
])
def test_bad_sweep_files_name_the_key(sweep_file, body, message):
    with pytest.raises(SweepError, match="^sweep.toml: ") as info:
        load_sweep(sweep_file(body))
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_bad_base_and_model_name_their_key(sweep_file, tmp_path):
    body = 'design = "grid"\n[parameters]\n"knee.initial_flexion_deg" = [1.0]\n'
    with pytest.raises(SweepError, match=r"^sweep.toml: base: no built-in scenario 'nope'"):
        load_sweep(sweep_file(body, base="nope"))
    with pytest.raises(SweepError, match=r"^sweep.toml: model: .*no such file"):
        load_sweep(sweep_file('model = "missing.toml"\n' + body))
