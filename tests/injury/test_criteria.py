"""Failure criteria on synthetic results: closed-form peaks, crossings, TI and RTI by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from legsim.channels.leg import add_leg_channels
from legsim.channels.result import Event
from legsim.injury.criteria import (
    evaluate_injuries,
    first_exceedance,
    margin_histories,
    revised_tibia_index,
    tibia_index,
)
from tests.injury.conftest import make_result, quantity, section, time_base

#: TI / RTI agree with the unfiltered hand values to this: the CFC 600 filter changes a
#: Gaussian pulse of sigma = 4 ms by 0.023 N in 9 kN (2.5e-6 relative), the index by < 1e-6
INDEX_TOLERANCE = 1e-5


def gaussian(t, centre_s, sigma_s=0.004):
    return np.exp(-0.5 * ((t - centre_s) / sigma_s) ** 2)


def test_tibia_index_by_hand():
    fz = [-4000.0, 0.0, 2000.0]          # compression negative, as a J211 tibia cell reads
    mx = [60.0, 0.0, -30.0]
    my = [80.0, 0.0, 40.0]               # resultant moments 100, 0, 50 N m
    expected = [100 / 225 + 4000 / 35900, 0.0, 50 / 225 + 2000 / 35900]
    np.testing.assert_allclose(tibia_index(fz, mx, my), expected, rtol=1e-15)
    np.testing.assert_allclose(tibia_index(fz, mx, my, 35.9e3, 225.0), expected, rtol=1e-15)
    rti = [100 / 240 + 4000 / 12000, 0.0, 50 / 240 + 2000 / 12000]
    np.testing.assert_allclose(revised_tibia_index(fz, mx, my), rti, rtol=1e-15)


def test_tibia_index_rejects_nonpositive_critical_values():
    with pytest.raises(ValueError, match="critical values"):
        tibia_index([1.0], [1.0], [1.0], fc=0.0, mc=225.0)


def _index_criterion(fc_kN, mc_Nm):
    return {"structure": "tibia", "kind": "combined_axial_bending", "load_cell": "tibia_distal",
            "critical_force": quantity(fc_kN, "kN"), "critical_moment": quantity(mc_Nm, "N m"),
            "threshold": quantity(1.0, "1")}


@pytest.fixture
def pulse_result():
    """Distal tibia: a 9 kN compression pulse at 20 ms, a 120 N m bending pulse at 40 ms."""
    t = time_base()
    moment = 120.0 * gaussian(t, 0.040)
    return make_result(t, {"tibia_distal_force_z_N": -9000.0 * gaussian(t, 0.020),
                           "tibia_distal_moment_x_Nm": 0.6 * moment,
                           "tibia_distal_moment_y_Nm": 0.8 * moment})


def test_tibia_index_peaks_at_the_moment_peak_not_the_force_peak(pulse_result):
    overlap = math.exp(-0.5 * (0.020 / 0.004) ** 2)  # each pulse's tail at the other's peak
    ti_at_moment_peak = 120 / 225 + 9000 / 35900 * overlap
    rti_at_force_peak = 9000 / 12000 + 120 / 240 * overlap
    injuries = evaluate_injuries(pulse_result, section({"ti": _index_criterion(35.9, 225.0),
                                                        "rti": _index_criterion(12.0, 240.0)}))
    ti, rti = injuries
    assert ti.peak == pytest.approx(ti_at_moment_peak, abs=INDEX_TOLERANCE)
    assert ti.peak_time_s == pytest.approx(0.040, abs=1e-12)   # the bending pulse, not 20 ms
    assert rti.peak == pytest.approx(rti_at_force_peak, abs=INDEX_TOLERANCE)
    assert rti.peak_time_s == pytest.approx(0.020, abs=1e-12)  # RTI weights force more
    assert not ti.failed and not rti.failed and ti.time_s is None
    assert ti.margin == pytest.approx(ti.peak) and ti.unit == "1"


def test_bending_criterion_reads_the_resultant_moment(pulse_result):
    criterion = {"structure": "tibia", "kind": "peak_bending", "load_cell": "tibia_distal",
                 "threshold": quantity(100.0, "N m")}
    (bending,) = evaluate_injuries(pulse_result, section({"bending": criterion}))
    assert bending.peak == pytest.approx(120.0, abs=0.01)      # sqrt(72^2 + 96^2)
    assert bending.failed and bending.margin == pytest.approx(1.2, abs=1e-4)
    # first exceedance of 100 N m on the Gaussian: 40 ms - sigma sqrt(2 ln 1.2)
    assert bending.time_s == pytest.approx(0.040 - 0.004 * math.sqrt(2 * math.log(1.2)),
                                           abs=2e-6)


def test_contract_and_raw_channels_agree_on_sign():
    """The mid tibia in compression: + in tibia_compression_N, |Fz| in the index."""
    t = time_base()
    raw = {"tibia_mid_force_z_N": -6000.0 * gaussian(t, 0.020),
           "tibia_mid_moment_x_Nm": np.zeros_like(t), "tibia_mid_moment_y_Nm": np.zeros_like(t)}
    result = make_result(t, raw)
    add_leg_channels(result)
    crit = {"axial": {"structure": "tibia", "kind": "peak_compression",
                      "channel": "tibia_compression_N", "threshold": quantity(8.0, "kN")},
            "ti": {**_index_criterion(35.9, 225.0), "load_cell": "tibia_mid"}}
    axial, ti = evaluate_injuries(result, section(crit))
    assert axial.peak == pytest.approx(6000.0, abs=0.1)
    assert ti.peak == pytest.approx(6000.0 / 35900.0, abs=INDEX_TOLERANCE)


def test_first_exceedance_interpolates():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    y = np.array([0.0, 10.0, 30.0, 20.0])
    assert first_exceedance(t, y, 20.0) == pytest.approx(1.5, abs=1e-15)
    assert first_exceedance(t, y, 30.0) is None          # reaching is not exceeding
    assert first_exceedance(t, y, -1.0) == 0.0           # above from the first sample


def _triangle(t, peak, at_s):
    """0 at t = 0, linear to ``peak`` at ``at_s``, back to 0 at 2 at_s."""
    return peak * np.clip(1.0 - np.abs(t - at_s) / at_s, 0.0, None)


@pytest.fixture
def tendon_section():
    return section({
        "achilles_rupture": {"structure": "achilles_tendon", "kind": "peak_force",
                             "channel": "achilles_tension_N", "threshold": quantity(4600, "N")},
        "atfl_rupture": {"structure": "atfl", "kind": "peak_force", "channel": "ligament_atfl_N",
                         "threshold": quantity(231.0, "N"), "rupture_elements": ["ligament_atfl"]},
        "medial_malleolus": {"structure": "medial_malleolus", "kind": "peak_compression",
                             "channel": "malleolus_medial_contact_N",
                             "threshold": quantity(1.7, "kN")}})


@pytest.fixture
def tendon_result():
    t = time_base()
    return make_result(t, {"achilles_tension_N": _triangle(t, 5000.0, 0.008),
                           "ligament_atfl_N": _triangle(t, 200.0, 0.010)})


def test_crossing_channel_fails_with_interpolated_time(tendon_result, tendon_section):
    achilles, atfl, _ = evaluate_injuries(tendon_result, tendon_section)
    assert achilles.failed and achilles.evaluated
    # 5000 N at 8 ms on a straight ramp: 4600 N at 7.36 ms, between the 7.3 and 7.4 ms samples
    assert achilles.time_s == pytest.approx(0.00736, abs=1e-12)
    assert achilles.peak == pytest.approx(5000.0, abs=1e-9)
    assert achilles.peak_time_s == pytest.approx(0.008, abs=1e-12)
    assert achilles.margin == pytest.approx(5000.0 / 4600.0, rel=1e-12) and achilles.margin > 1
    assert not atfl.failed and atfl.time_s is None
    assert atfl.margin == pytest.approx(200.0 / 231.0, rel=1e-12)


def test_missing_channel_is_reported_not_skipped(tendon_result, tendon_section):
    *_, malleolus = evaluate_injuries(tendon_result, tendon_section)
    assert not malleolus.evaluated and not malleolus.failed
    assert malleolus.peak is None and malleolus.margin is None
    assert malleolus.note == "not evaluated: channel malleolus_medial_contact_N missing"


def test_missing_load_cell_channel_is_named():
    t = time_base()
    result = make_result(t, {"tibia_distal_force_z_N": np.zeros_like(t),
                             "tibia_distal_moment_x_Nm": np.zeros_like(t)})
    (ti,) = evaluate_injuries(result, section({"ti": _index_criterion(35.9, 225.0)}))
    assert ti.note == "not evaluated: channel tibia_distal_moment_y_Nm missing"


def test_rupture_event_fails_the_structure_between_samples(tendon_result, tendon_section):
    # the engine ruptured the ATFL at 233 N between two output samples the channel shows < 231 N
    tendon_result.events.append(Event(0.00905, "rupture", "ligament_atfl", 233.0))
    tendon_result.events.append(Event(0.0, "rupture", "ligament_cfl", 400.0))  # another element
    _, atfl, _ = evaluate_injuries(tendon_result, tendon_section)
    assert atfl.failed and atfl.time_s == pytest.approx(0.00905)
    assert atfl.peak == 233.0 and atfl.margin == pytest.approx(233.0 / 231.0)
    assert "ligament_atfl ruptured" in atfl.note


def test_margin_histories(tendon_result, tendon_section):
    histories = margin_histories(tendon_result, tendon_section)
    assert list(histories) == ["achilles_rupture", "atfl_rupture", "medial_malleolus"]
    np.testing.assert_allclose(histories["achilles_rupture"],
                               tendon_result["achilles_tension_N"] / 4600.0, rtol=1e-15)
    assert histories["medial_malleolus"].shape == tendon_result.time_s.shape
    assert np.all(np.isnan(histories["medial_malleolus"]))


def test_positioning_transients_are_not_judged_but_ruptures_are(tendon_section):
    """A 5 kN spike at -15 ms (the set-up before the intrusion) fails nothing; the judged peak is
    the intrusion's. An engine rupture at -15 ms still fails its structure."""
    t = time_base()
    result = make_result(t, {"achilles_tension_N": _triangle(t + 0.02, 5000.0, 0.005)
                             + _triangle(t, 1000.0, 0.008),
                             "ligament_atfl_N": _triangle(t + 0.02, 400.0, 0.005)})
    achilles, atfl, _ = evaluate_injuries(result, tendon_section)
    assert not achilles.failed and achilles.peak == pytest.approx(1000.0)
    assert achilles.peak_time_s == pytest.approx(0.008, abs=1e-12)
    assert not atfl.failed and atfl.peak == pytest.approx(0.0)
    result.events.append(Event(-0.015, "rupture", "ligament_atfl", 400.0))
    _, atfl, _ = evaluate_injuries(result, tendon_section)
    assert atfl.failed and atfl.time_s == pytest.approx(-0.015)
