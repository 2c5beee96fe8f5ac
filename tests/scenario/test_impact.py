"""The plantar-impact experiment: phases, preload, energy, convergence, footplate roll."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from legsim.channels import metrics
from legsim.forces import contact_plane as cp
from legsim.model.loader import model_from_dict, read_toml
from legsim.scenario import builtin
from legsim.scenario.run import approach_locks, prepare, simulate
from legsim.scenario.schema import scenario_from_dict


@pytest.fixture(scope="module")
def condition_a(model):
    return simulate(model, builtin.load("low-force-dorsiflexed"))


def _event(result, fragment):
    return next(e.time_s for e in result.events if fragment in e.what)


def test_phases_come_in_order(condition_a):
    r = condition_a
    start = _event(r, "positioning start")
    contact = _event(r, "heel and ball contact")
    unlocked = _event(r, "hip and knee unlocked")
    locked = _event(r, "harness mass locked")
    intrusion = _event(r, "intrusion start")
    assert start == pytest.approx(-0.7)
    assert start < contact <= unlocked < locked < intrusion
    assert contact < 0.0 and locked == pytest.approx(-0.01, abs=1e-9)
    assert intrusion == pytest.approx(0.0, abs=1e-9)


def test_hip_and_knee_are_unlocked_after_contact(model, condition_a):
    prepared = prepare(model, builtin.load("low-force-dorsiflexed"))
    engine = prepared.engine
    contact = _event(condition_a, "heel and ball contact")
    times = engine.stacked("time")
    active = engine.stacked("eq_active")
    held = approach_locks(engine, "low-force-dorsiflexed")
    assert held == ("hip_rotation", "hip_slide", "knee_rotation", "knee_slide")
    locks = [engine.built.dofs[name].lock for name in held]
    assert np.all(active[times < contact - 1e-4][:, locks] == 1)
    assert np.all(active[times > contact + 1e-4][:, locks] == 0)


def test_tibia_preload_is_half_body_weight(condition_a):
    r = condition_a
    preload = metrics.preload_level(r.time_s, r["tibia_compression_N"])
    assert preload == pytest.approx(350.0, abs=25.0)
    # and the foot sits on heel and ball: both carry load at t = 0
    i0 = int(np.argmin(np.abs(r.time_s)))
    assert r["heel_contact_N"][i0] > 50.0
    assert r["mt1_contact_N"][i0] + r["mt5_contact_N"][i0] > 20.0


def test_energy_balance_closes_with_every_dissipative_element_on(condition_a):
    assert condition_a.solver["energy_error"] < 0.01


def test_gastrocnemius_stays_slack_with_the_knee_flexed(condition_a):
    # the paper: the knee is flexed, so intrusion compresses the passive gastrocnemius
    assert np.max(condition_a["gastrocnemius_tension_N"]) < 10.0


def _dissipation_free(model_data):
    d = copy.deepcopy(model_data)
    for joint in d["joints"].values():
        for r in joint.get("restraints", {}).values():
            r.pop("damping", None)
    for belt in list(d["ligaments"].values()) + list(d["muscles"].values()):
        belt.pop("damping", None)
        belt.pop("maxwell", None)
    for table in ("plane_contacts", "ellipsoid_contacts"):
        for c in d[table].values():
            ch = c["characteristic"]
            for key in ("unloading_slope", "elastic_limit", "damping", "damping_ramp"):
                ch.pop(key, None)
            if "friction" in ch:
                ch["friction"]["value"] = 0.0
    return model_from_dict(d, label="dissipation-free")


def test_energy_is_conserved_without_dissipation(model_data):
    """Damping, hysteresis, Maxwell dampers and friction off: a footplate driven up into the
    standing leg (qpos = 0, hanging from the hip) and stopped; kinetic + gravity + contact, belt
    and restraint energy change by the plate's work to within 0.5 %."""
    from legsim.channels.raw import raw_result
    from legsim.engine.build import build
    from legsim.engine.step import Engine
    from legsim.scenario.energy import energy_balance
    from legsim.scenario.pulse import Pulse

    model = _dissipation_free(model_data)
    engine = Engine(build(model, gravity=(0.0, 0.0, -9.81)))
    engine.forward()
    engine.forces.relax_maxwell(engine.data, engine.dt)
    engine.forces.restraints.engage("all", engine.coordinates())
    pulse = Pulse(velocity=0.4, rise=0.002, stroke=0.008)  # up 8 mm, then held
    plates = engine.forces.plane_contacts

    def move_plate(eng):
        u, v = pulse(eng.data.time)
        plates.set_plate((0.0, 0.0, -0.080 + float(u)), (0.0, 0.0, 1.0), (0.0, 0.0, float(v)))

    engine.on_step = move_plate
    engine.advance(0.04, record_every=1)  # every step: the plate work is a sum over samples
    result = raw_result(engine, "drop", 1e5)
    balance = energy_balance(result)
    assert np.max(result["contact_heel_normal_N"]) > 100.0  # the foot was loaded
    assert np.max(result["element_dissipated_energy_J"]) == pytest.approx(0.0, abs=1e-9)
    # semi-implicit Euler leaves a bounded O(omega dt) ripple (omega dt ~ 0.03 for the heel
    # pad's bottoming branch on the foot); what must not grow is its mean, after the plate stops
    work = balance["footplate_work_J"][-1]
    late = result.time_s > 0.030
    assert abs(np.mean(balance["residual_J"][late])) / work < 0.005
    assert balance["energy_error"] < 0.03


def test_halving_the_step_changes_the_tibia_peak_little(model):
    peaks = []
    for dt in (1e-5, 5e-6):
        data = read_toml(builtin.path("low-force-dorsiflexed"))
        data["duration_ms"] = 15.0
        data["solver"] = {"time_step_s": dt}
        r = simulate(model, scenario_from_dict(data))
        keep = r.time_s >= 0
        peaks.append(metrics.peak(r.time_s[keep], r["tibia_compression_N"][keep]))
    (f1, t1), (f2, t2) = peaks
    assert abs(f1 - f2) / f2 < 0.01
    assert abs(t1 - t2) < 1e-4


@pytest.fixture(scope="module")
def rolled(model):
    """{roll [deg]: condition A with its plate rolled}, 25 ms of the impact."""
    out = {}
    for roll in (20.0, 0.0, -20.0):
        data = read_toml(builtin.path("low-force-dorsiflexed"))
        data["duration_ms"] = 25.0
        data["footplate"]["rotation_x_deg"] = roll
        out[roll] = simulate(model, scenario_from_dict(data))
    return out


def _turn_to_plate_peak(r):
    """Inversion (ankle + subtalar) at the footplate-force peak minus at t = 0 [deg]."""
    inversion = r["ankle_inversion_deg"] + r["subtalar_inversion_deg"]
    _, t_peak = metrics.peak(r.time_s, r["footplate_force_N"])
    return float(inversion[r.time_s == t_peak][0] - inversion[np.searchsorted(r.time_s, 0.0)])


@pytest.mark.parametrize("roll_deg, sign", [(20.0, 1.0), (-20.0, -1.0)])
def test_footplate_roll_inverts_or_everts_the_foot(rolled, roll_deg, sign):
    """+ rotation_x_deg inverts the foot, - everts it (docs/validation-contract.md), against the
    same impact on the flat plate: the rolled plate meets one metatarsal head and the load turns the
    foot about its long axis. With the femur potted (no sideways travel) the preloaded foot cannot
    lie flat on a rolled plate, and under axial load the subtalar joint inverts on any plate (the
    heel pad is medial of the Inman axis); the plate's normal force, tilted with the plate, also
    pushes the sole down the slope, which turns the foot against the roll. Measured at the plate
    peak beside the flat plate's turn: +0.15 deg (+20 deg roll), -0.84 deg (-20 deg) (a femur
    sliding along the hip axis let the foot conform by 5-7 deg)."""
    turn = _turn_to_plate_peak(rolled[roll_deg]) - _turn_to_plate_peak(rolled[0.0])
    assert sign * turn > 0.1, f"turn beside the flat plate: {turn:.2f} deg"


LATERAL, DELTOID = ("atfl", "cfl"), ("attl", "tcl", "pttl")
#: a ligament counts as loaded by the impact once it carries this much more than at t = 0 [N]
LOADED_N = 5.0


def _first_loaded(r, ligaments):
    """Earliest time after t = 0 at which one of ``ligaments`` gains LOADED_N [N] (inf: none)."""
    t = r.time_s
    keep = t >= 0.0
    times = []
    for name in ligaments:
        f = r[f"ligament_{name}_N"][keep]
        rise = np.nonzero(f - f[0] > LOADED_N)[0]
        times.append(t[keep][rise[0]] if len(rise) else np.inf)
    return min(times)


def test_an_inverting_plate_loads_the_cfl_before_the_deltoid_and_leaves_the_atfl_slack(rolled):
    """The CFL restrains inversion, the deltoid eversion. The ATFL joins the CFL only in
    plantarflexion: it spans talus and fibula, so subtalar inversion leaves it as it is, and with
    the ankle dorsiflexed 10 deg it is 5.2 mm short of taut (in vivo it shortens from 16.3 mm at
    neutral to 13.9 mm in dorsiflexion, de Asla 2009; cutting it changes no inversion angle at
    10 deg dorsiflexion, Li 2019: docs/parameters.md)."""
    r = rolled[20.0]
    assert _first_loaded(r, ("cfl",)) < _first_loaded(r, DELTOID)
    assert np.max(r["ligament_atfl_N"][r.time_s >= 0.0]) < LOADED_N


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_inverting_plates_load_no_deltoid_part_while_the_plate_drives(model, seed):
    """Over the domain (roll 10-25 deg, ankle 10 deg plantarflexion to 15 deg dorsiflexion, knee,
    preload), seeded: while the plate drives and holds, the deltoid gains less than LOADED_N and
    the CFL at least as much as any deltoid part; the ATFL, slack over this flexion range (taut
    from about 17 deg plantarflexion), stays unloaded. Measured CFL gains 10.4, 0, 7.5 N."""
    rng = np.random.default_rng(seed)
    roll, flexion = rng.uniform(10.0, 25.0), rng.uniform(-10.0, 15.0)
    knee, harness = rng.uniform(40.0, 80.0), rng.uniform(200.0, 800.0)
    data = read_toml(builtin.path("low-force-dorsiflexed"))
    data["duration_ms"] = 10.0
    del data["footplate"]["rotation_y_deg"]  # the positioning pitches it for the ankle
    data["ankle"]["initial_flexion_deg"] = flexion
    data["knee"]["initial_flexion_deg"] = knee
    data["preload"]["harness_N"] = harness
    data["footplate"]["rotation_x_deg"] = roll
    scenario = scenario_from_dict(data)
    r = simulate(model, scenario)
    driven = (r.time_s >= 0.0) & (r.time_s <= scenario.footplate.pulse.build().return_start)
    gain = {n: float(np.max(r[f"ligament_{n}_N"][driven]) - r[f"ligament_{n}_N"][driven][0])
            for n in ("atfl", "cfl", *DELTOID)}
    deltoid = max(gain[n] for n in DELTOID)
    assert deltoid < LOADED_N and gain["cfl"] >= deltoid, (roll, flexion, gain)
    assert np.max(r["ligament_atfl_N"][driven]) < LOADED_N, (roll, flexion, gain)


def test_an_everting_plate_loads_the_deltoid_before_the_lateral_ligaments(rolled):
    r = rolled[-20.0]
    assert _first_loaded(r, DELTOID) < _first_loaded(r, LATERAL)


@pytest.mark.parametrize("name", ["low-force-dorsiflexed", "high-force-plantarflexed"])
def test_preloaded_foot_rests_on_the_pitched_plate(model, name):
    """At t = 0 the preloaded foot sticks to the plate: each pad slides slower than 1 mm/s (a
    friction that cannot stick let it creep at 22-31 mm/s), with its in-plane load below mu F_n."""
    out = prepare(model, builtin.load(name)).engine.forces.plane_contacts.out
    assert np.all(out[:, cp.OUT_NORMAL] > 5.0)  # the positioning's contact force (B: MT1 6 N)
    assert np.all(out[:, cp.OUT_SLIP] < 1e-3), out[:, cp.OUT_SLIP]
    assert np.all(out[:, cp.OUT_FRICTION] < 0.6 * out[:, cp.OUT_NORMAL])


@pytest.mark.parametrize("roll_deg", [20.0, -20.0])
def test_the_potted_femur_does_not_slide_along_the_hip_axis(model, roll_deg):
    """The UVA specimens were potted at mid-femur: under a +-20 deg rolled plate, whose
    in-plane load pushes the leg sideways, the femur moves less than 2 mm along the hip axis
    over the whole run (a 1e4 N/m centring spring let it travel 8-27 mm)."""
    data = read_toml(builtin.path("high-force-plantarflexed"))
    data["duration_ms"] = 30.0
    data["footplate"]["rotation_x_deg"] = roll_deg
    r = simulate(model, scenario_from_dict(data))
    assert np.max(np.abs(r["hip_slide_m"])) < 2e-3
