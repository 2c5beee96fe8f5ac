"""Plane contacts (heel pad, MT heads on the footplate) against closed forms and the reference.

Closed forms
------------
* static load W: F_L(delta) = W; heel law inverted: delta = ln(1 + W/a)/b below the switch,
  x_s + (W - F_L(x_s))/k above;
* tilted ellipse (semi-axes a_x, a_z, tilt t about y): lowest point at the centre plus
  ((a_x^2 - a_z^2) sin t cos t / h, 0, -h), h = sqrt(a_x^2 sin^2 t + a_z^2 cos^2 t);
* regularised Coulomb below v_s is linear: on a slope t below atan(mu) the body creeps at
  v_c = v_s tan t / mu with time constant tau = v_s / (mu g cos t), so
  s(T) = v_c (T - tau (1 - exp(-T/tau))) <= v_c T; sliding: dv/dt = g (sin t - mu cos t);
* hysteresis model 1: a load-unload cycle to Fu dissipates I_L(d_max) - Fu^2 / (2 s).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from legsim.engine.build import build
from legsim.forces import contact_plane as cp
from legsim.forces.laws import LawPool
from legsim.model.contacts import PlaneContact
from legsim.model.loader import ModelError, load_model, model_from_dict

try:  # tests/forces is a rootdir-less folder today; keep working if it becomes a package
    from . import contact_reference as ref
except ImportError:
    import contact_reference as ref

G = 9.81
HEEL = {"kind": "exponential_linear", "A": 80.0, "B": 0.186, "x_switch": 11.0, "k": 3000.0,
        "x_unit": "mm", "y_unit": "N"}
HEEL_SWITCH_FORCE = 80.0 * math.expm1(0.186 * 11.0)


def heel_inverse(w):
    """Penetration [m] of the analytic heel law at force w [N]."""
    if w <= HEEL_SWITCH_FORCE:
        return math.log1p(w / 80.0) / 0.186 * 1e-3
    return (11.0 + (w - HEEL_SWITCH_FORCE) / 3000.0) * 1e-3


def heel_integral(d):
    """Integral of the analytic heel law from 0 to d [m], in J."""
    mm = d * 1e3
    e = min(mm, 11.0)
    energy = 80.0 * (math.expm1(0.186 * e) / 0.186 - e)
    if mm > 11.0:
        energy += (mm - 11.0) * (HEEL_SWITCH_FORCE + 0.5 * 3000.0 * (mm - 11.0))
    return energy * 1e-3


def plane_table(char, semi_axes, rotation_deg=None, force_point="surface", mj=None):
    pool = LawPool()
    contact = PlaneContact(ellipsoid="e", characteristic=char, force_point=force_point)
    table = cp.PlaneContactTable.from_parts(
        {"c": contact}, {"e": ref.ellipsoid_model("body", semi_axes, rotation_deg)},
        {"body": 1}, {"body": np.zeros(3)}, pool, mj)
    return table, pool.arrays()


def kernel_for(m, table, laws, dt=None):
    lx, ly, ln = laws
    dt = m.opt.timestep if dt is None else dt

    def call(d):
        return cp.plane_contact_forces(dt, d.xpos, d.xmat, d.xipos, d.cvel, d.subtree_com,
                                       m.body_rootid, lx, ly, ln, table.plate, table.i_par,
                                       table.f_par, table.shapes, table.state,
                                       table.next_state, table.out, d.xfrc_applied, table.work)
    return call


def call_arrays(arrays, table, laws, xfrc, dt=1e-4, with_energy=True):
    xpos, xmat, xipos, cvel, sub, rootid = arrays
    return cp.plane_contact_forces(dt, xpos, xmat, xipos, cvel, sub, rootid, *laws, table.plate,
                                   table.i_par, table.f_par, table.shapes, table.state,
                                   table.next_state, table.out, xfrc, table.work, with_energy)


def random_body(rng, n_plate, p0, semi_axes, depth):
    """A body state whose ellipsoid (centred at the frame origin) penetrates by ``depth``."""
    R = ref.random_rotation(rng)
    h = math.sqrt(n_plate @ R @ np.diag(semi_axes ** 2) @ R.T @ n_plate)
    pos = p0 + rng.normal(0, 0.05, 3)
    pos += (h - depth - n_plate @ (pos - p0)) * n_plate
    return {"pos": pos, "R": R, "com": pos + R @ rng.normal(0, 0.01, 3),
            "v_com": rng.normal(0, 1.0, 3), "omega": rng.normal(0, 10.0, 3)}


# -- semantics against the plain-numpy reference -------------------------------------------------


def test_kernel_matches_reference_on_random_states():
    rng = np.random.default_rng(11)
    stick_rng = np.random.default_rng(12)  # the friction's stick draws, apart from the poses
    for trial in range(300):
        semi = rng.uniform(0.01, 0.04, 3)
        char = ref.characteristic(HEEL, slope=rng.choice([None, 4.4e6]), damping=300.0,
                                  ramp=rng.choice([None, 0.002]), mu=0.6,
                                  v_s=rng.choice([0.01, 0.05]), k_t=stick_rng.choice([None, 2e5]))
        fp = ["deepest", "midway", "surface"][trial % 3]
        table, laws = plane_table(char, semi, rotation_deg=rng.uniform(-90, 90, 3),
                                  force_point=fp)
        n = rng.normal(size=3)
        p0 = rng.normal(0, 0.1, 3)
        table.set_plate(p0, n, rng.normal(0, 1.0, 3))
        n = table.plate[3:6]
        # states: apart, shallow, on the bottoming branch; peaks above and below
        depth = rng.choice([-0.003, rng.uniform(0, 0.011), rng.uniform(0.011, 0.014)])
        body = random_body(rng, n, p0, semi, depth)
        table.state[0] = [rng.uniform(0, 0.014), 0.0, rng.uniform(0, 1), rng.uniform(0, 1),
                          *stick_rng.uniform(-0.004, 0.004, 3)]  # a stick displacement too
        table.state[0, cp.PEAK_F] = ref.law_value(laws[0][0, :laws[2][0]],
                                                  laws[1][0, :laws[2][0]], table.state[0, 0])
        table_xy = (laws[0][0, :laws[2][0]], laws[1][0, :laws[2][0]])
        expect, expect_state = ref.plane_reference(body, table.shapes[0], table_xy,
                                                   table.f_par[0], table.plate, table.state[0],
                                                   1e-4)
        xfrc = np.zeros((2, 6))
        assert call_arrays(ref.engine_arrays([body], rng), table, laws, xfrc) == 0
        o = table.out[0]
        scale = max(abs(expect["f_n"]), 1.0)
        checks = [(xfrc[1, :3], expect["force"] if expect["f_n"] > 0 else 0 * n, scale),
                  (xfrc[1, 3:], expect["torque"] if expect["f_n"] > 0 else 0 * n, scale * 0.1),
                  (o[cp.OUT_NORMAL], expect["f_n"], scale),
                  (o[cp.OUT_ELASTIC], expect["f_el"], scale),
                  (o[cp.OUT_FRICTION_VEC:cp.OUT_FRICTION_VEC + 3], expect["f_t"], scale),
                  (o[cp.OUT_PLATE:cp.OUT_PLATE + 3], -expect["force"], scale),
                  (o[cp.OUT_PENETRATION], expect["delta"], 0.01),
                  (o[cp.OUT_RATE], expect["rate"], 1.0),
                  (o[cp.OUT_POINT:cp.OUT_POINT + 3], expect["point"], 0.1),
                  (o[cp.OUT_DEEPEST:cp.OUT_DEEPEST + 3], expect["deepest"], 0.1),
                  (o[cp.OUT_SLIP], expect["speed"], 1.0),
                  (o[cp.OUT_STORED], expect["stored"], 1.0),
                  (o[cp.OUT_DISSIPATED], expect["dissipated"], 1.0),
                  (table.next_state[0], expect_state, 1.0)]
        ref.assert_matches(checks, trial)


#: the columns a contact writes only on the steps that record energies
ENERGY_COLUMNS = [cp.OUT_STORED, cp.OUT_HYSTERESIS_LOST, cp.OUT_DISSIPATED]


def test_steps_without_energy_change_only_the_energy_columns():
    """A step that records no energies (``with_energy`` False) leaves the stored, hysteresis and
    dissipated columns as they were; loads, every other column and the trial state (damping
    and friction work included) are bit for bit those of a step that records them."""
    rng = np.random.default_rng(13)
    for trial in range(60):
        char = ref.characteristic(HEEL, slope=rng.choice([None, 4.4e6]), damping=300.0, mu=0.6,
                                  v_s=0.05, k_t=rng.choice([None, 2e5]))
        semi = rng.uniform(0.01, 0.04, 3)
        table, laws = plane_table(char, semi, rotation_deg=rng.uniform(-90, 90, 3))
        table.set_plate(rng.normal(0, 0.1, 3), rng.normal(size=3), rng.normal(0, 1.0, 3))
        depth = rng.choice([-0.003, rng.uniform(0, 0.014)])
        body = random_body(rng, table.plate[3:6], table.plate[0:3], semi, depth)
        table.state[0] = [rng.uniform(0, 0.014), 0.0, rng.uniform(0, 1), rng.uniform(0, 1),
                          *rng.uniform(-0.004, 0.004, 3)]
        arrays = ref.engine_arrays([body], rng)
        loads = []
        for with_energy in (True, False):
            table.out[:] = np.nan
            table.next_state[:] = np.nan
            xfrc = np.zeros((2, 6))
            assert call_arrays(arrays, table, laws, xfrc, with_energy=with_energy) == 0
            loads.append((xfrc, table.out.copy(), table.next_state.copy()))
        (xfrc, out, trial_state), (xfrc_lean, out_lean, trial_lean) = loads
        np.testing.assert_array_equal(xfrc_lean, xfrc)
        np.testing.assert_array_equal(trial_lean, trial_state)
        assert np.all(np.isfinite(out[0, ENERGY_COLUMNS]))
        assert np.all(np.isnan(out_lean[0, ENERGY_COLUMNS]))  # left as they were
        others = np.setdiff1d(np.arange(cp.OUT_SIZE), ENERGY_COLUMNS)
        np.testing.assert_array_equal(out_lean[0, others], out[0, others])


def test_normal_force_never_pulls_and_is_zero_when_apart():
    rng = np.random.default_rng(5)
    char = ref.characteristic(HEEL, slope=4.4e6, damping=5000.0, mu=0.6, v_s=0.05)
    semi = np.array([0.032, 0.030, 0.025])
    table, laws = plane_table(char, semi)
    clamped = 0
    for _ in range(500):
        table.set_plate(rng.normal(0, 0.1, 3), rng.normal(size=3), rng.normal(0, 3.0, 3))
        n = table.plate[3:6]
        depth = rng.uniform(-0.01, 0.013)
        body = random_body(rng, n, table.plate[0:3], semi, depth)
        body["v_com"] = body["v_com"] * 5.0  # fast separation makes the damping term pull
        table.state[0, :4] = [rng.uniform(0, 0.013), 0.0, 0.0, 0.0]
        table.state[0, 1] = ref.law_value(laws[0][0, :laws[2][0]], laws[1][0, :laws[2][0]],
                                          table.state[0, 0])
        xfrc = np.zeros((2, 6))
        call_arrays(ref.engine_arrays([body], rng), table, laws, xfrc)
        f_n = table.out[0, cp.OUT_NORMAL]
        assert f_n >= 0.0
        assert xfrc[1, :3] @ n >= 0.0
        if depth <= 0.0:
            assert np.all(xfrc == 0.0)
            assert np.all(table.out[0, [cp.OUT_NORMAL, cp.OUT_ELASTIC, cp.OUT_FRICTION,
                                        cp.OUT_RESULTANT, cp.OUT_STORED]] == 0.0)
            np.testing.assert_array_equal(table.next_state[0, :2], table.state[0, :2])
        clamped += f_n == 0.0 and depth > 0.0
    assert clamped > 20  # the clamp was exercised, not only the gap


# -- geometry ---------------------------------------------------------------------------------


@pytest.mark.parametrize("tilt_deg", [0.0, 17.0, 45.0, 73.0, 90.0, -30.0])
def test_penetration_and_point_of_a_tilted_ellipsoid(tilt_deg):
    ax, ay, az = 0.032, 0.030, 0.020
    t = math.radians(tilt_deg)
    char = ref.characteristic(HEEL)
    table, laws = plane_table(char, [ax, ay, az], rotation_deg=[0.0, tilt_deg, 0.0],
                              force_point="deepest")
    table.set_plate([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    h = math.sqrt(ax ** 2 * math.sin(t) ** 2 + az ** 2 * math.cos(t) ** 2)
    centre = np.array([0.01, -0.02, h - 0.004])
    body = {"pos": centre, "R": np.eye(3), "com": centre, "v_com": np.zeros(3),
            "omega": np.zeros(3)}
    call_arrays(ref.engine_arrays([body], np.random.default_rng(0)), table, laws,
                np.zeros((2, 6)))
    lowest = centre + [(ax ** 2 - az ** 2) * math.sin(t) * math.cos(t) / h, 0.0, -h]
    assert table.out[0, cp.OUT_PENETRATION] == pytest.approx(0.004, abs=1e-15)
    np.testing.assert_allclose(table.out[0, cp.OUT_POINT:cp.OUT_POINT + 3], lowest, atol=1e-15)


def settle(semi_axes, tilt_deg, load, steps=10000):
    """A vertical-slide body loaded with ``load`` [N] (gravity included) on a plate z = 0."""
    spec = ref.rig_spec(dt=2e-5)
    axes = ref.ellipsoid_model("b", semi_axes, [0, tilt_deg, 0]).axes()
    t = math.radians(tilt_deg)
    h = math.sqrt(semi_axes[0] ** 2 * math.sin(t) ** 2 + semi_axes[2] ** 2 * math.cos(t) ** 2)
    ref.rig_body(spec, "body", "vertical", 2.0, [1e-3] * 3, semi_axes, axes, start=(0, 0, h))
    m = spec.compile()
    d = mujoco.MjData(m)
    char = ref.characteristic(HEEL, damping=600.0, ramp=0.002)
    table, laws = plane_table(char, semi_axes, [0, tilt_deg, 0])
    table.set_plate([0, 0, 0], [0, 0, 1])

    def extra(d):
        d.xfrc_applied[1, 2] -= load - 2.0 * G  # gravity carries 2 g of the load

    ref.step_loop(m, d, kernel_for(m, table, laws), table, steps, extra=extra)
    mujoco.mj_step1(m, d)
    kernel_for(m, table, laws)(d)
    return table, laws, h, float(d.qvel[0])


@pytest.mark.parametrize("load", [300.0, 2000.0])
@pytest.mark.parametrize("tilt_deg", [0.0, 30.0])
def test_static_penetration_inverts_the_loading_law(load, tilt_deg):
    semi = [0.032, 0.030, 0.025]
    table, laws, h, speed = settle(semi, tilt_deg, load)
    delta = table.out[0, cp.OUT_PENETRATION]
    xt, yt = laws[0][0, :laws[2][0]], laws[1][0, :laws[2][0]]
    assert abs(speed) < 1e-6
    assert table.out[0, cp.OUT_NORMAL] == pytest.approx(load, rel=1e-6)
    assert delta == pytest.approx(np.interp(load, yt, xt), rel=1e-6)  # the law as tabulated
    # the analytic law: 101 samples over 30 mm misplace the exponential by < 1e-3
    assert delta == pytest.approx(heel_inverse(load), rel=1e-3)
    t = math.radians(tilt_deg)
    x_low = (semi[0] ** 2 - semi[2] ** 2) * math.sin(t) * math.cos(t) / h
    np.testing.assert_allclose(table.out[0, cp.OUT_POINT:cp.OUT_POINT + 3], [x_low, 0, 0],
                               atol=1e-9)


# -- friction -----------------------------------------------------------------------------------


def slope_rig(theta_deg, v_s, speed0=0.0, mu=0.6, dt=1e-5, k_t=None):
    """A translating 1 kg body resting (at its static penetration) on a plate through the origin
    tilted by theta about y; downhill is u = (cos t, 0, -sin t)."""
    t = math.radians(theta_deg)
    n = np.array([math.sin(t), 0.0, math.cos(t)])
    u = np.array([math.cos(t), 0.0, -math.sin(t)])
    semi = np.array([0.02, 0.02, 0.015])
    char = ref.characteristic(HEEL, damping=300.0, ramp=0.002, mu=mu, v_s=v_s, k_t=k_t)
    table, laws = plane_table(char, semi)
    table.set_plate([0, 0, 0], n)
    h = math.sqrt(n @ np.diag(semi ** 2) @ n)
    xt, yt = laws[0][0, :laws[2][0]], laws[1][0, :laws[2][0]]
    start = (h - np.interp(G * math.cos(t), yt, xt)) * n
    spec = ref.rig_spec(dt=dt)
    ref.rig_body(spec, "body", "translate", 1.0, [1e-4] * 3, semi, start=start)
    m = spec.compile()
    d = mujoco.MjData(m)
    d.qvel[:] = speed0 * u
    return m, d, table, laws, u, n


def run_slope(m, d, table, laws, u, steps, every=10):
    times, along = [], []

    def record(d, table):
        times.append(d.time)
        along.append((d.qpos[:3] @ u, d.qvel[:3] @ u))

    ref.step_loop(m, d, kernel_for(m, table, laws), table, steps, every=every, record=record)
    return np.array(times), np.array(along)


@pytest.mark.parametrize("v_s", [0.01, 0.05])
def test_body_below_the_friction_angle_creeps_no_more_than_the_smoothing_allows(v_s):
    theta, mu, duration = 20.0, 0.6, 0.1
    m, d, table, laws, u, n = slope_rig(theta, v_s)
    run_slope(m, d, table, laws, u, int(duration / m.opt.timestep))
    t = math.radians(theta)
    creep = v_s * math.tan(t) / mu
    tau = v_s / (mu * G * math.cos(t))
    moved = float(d.qpos[:3] @ u)
    assert 0.0 < moved <= creep * duration  # the bound: at most v_s tan(t)/mu per second
    assert moved == pytest.approx(creep * (duration - tau * (1 - math.exp(-duration / tau))),
                                  rel=0.01)
    assert abs(d.qvel[:3] @ n) < 1e-6  # it stays on the plate


@pytest.mark.parametrize("k_t", [1e4, 1e5])
def test_stick_stiffness_holds_a_body_below_the_friction_angle(k_t):
    """With a stick spring the body stops at the static deflection m g sin(t) / k_t instead of
    creeping; the spring holds the whole downhill load and the contact's energy account closes."""
    theta, mu, v_s = 20.0, 0.6, 0.05
    m, d, table, laws, u, n = slope_rig(theta, v_s, mu=mu, k_t=k_t)
    run_slope(m, d, table, laws, u, 20000)
    t = math.radians(theta)
    deflection = G * math.sin(t) / k_t
    assert float(d.qpos[:3] @ u) == pytest.approx(deflection, rel=0.02)
    assert abs(d.qvel[:3] @ u) < 1e-3 * v_s  # stopped, not creeping at v_s tan(t)/mu
    friction = table.out[0, cp.OUT_FRICTION_VEC:cp.OUT_FRICTION_VEC + 3]
    np.testing.assert_allclose(friction, -G * math.sin(t) * u, atol=1e-3 * G)
    stick = table.state[0, cp.STICK:cp.STICK + 3]
    assert abs(stick @ n) < 1e-12  # in the plate's plane
    assert table.out[0, cp.OUT_FRICTION_LOST] >= 0.0


@pytest.mark.parametrize("k_t", [None, 1e5])
def test_body_above_the_friction_angle_slides_with_coulomb_acceleration(k_t):
    theta, mu, v_s = 40.0, 0.6, 0.05
    m, d, table, laws, u, _ = slope_rig(theta, v_s, k_t=k_t)
    times, along = run_slope(m, d, table, laws, u, 30000)
    t = math.radians(theta)
    sliding = along[:, 1] > 2 * v_s
    rate = np.polyfit(times[sliding], along[sliding, 1], 1)[0]
    assert sliding.sum() > 1000
    assert rate == pytest.approx(G * (math.sin(t) - mu * math.cos(t)), rel=0.01)


def test_sliding_body_decelerates_at_coulomb_rate_below_the_friction_angle():
    theta, mu, v_s = 20.0, 0.6, 0.05
    m, d, table, laws, u, _ = slope_rig(theta, v_s, speed0=0.5)
    times, along = run_slope(m, d, table, laws, u, 30000)
    t = math.radians(theta)
    sliding = along[:, 1] > 2 * v_s
    rate = np.polyfit(times[sliding], along[sliding, 1], 1)[0]
    assert rate == pytest.approx(-G * (mu * math.cos(t) - math.sin(t)), rel=0.01)
    assert along[-1, 1] < v_s  # and comes to (regularised) rest


# -- friction at crash loads: the implicit gain ---------------------------------------------------

CALCANEUS_KG = 0.332


def pressed_rig(normal_load, speed0=0.0, push=0.0, implicit=True, dt=1e-5, k_t=1e5):
    """A translating calcaneus-sized body pressed on a level plate by ``normal_load`` [N] (its
    static penetration on the heel law with bottoming), sliding at ``speed0`` along x, pushed
    along x by ``push`` [N]. ``implicit`` False: the table without the body's mass (the explicit
    regularised law)."""
    semi = np.array([0.032, 0.030, 0.025])
    char = ref.characteristic(HEEL, damping=300.0, ramp=0.002, mu=0.6, v_s=0.1, k_t=k_t,
                              thickness=0.016, k_bone=2e7)
    spec = ref.rig_spec(gravity=(0.0, 0.0, 0.0), dt=dt)
    body = ref.rig_body(spec, "body", "translate", CALCANEUS_KG, [3e-4] * 3, semi)
    m = spec.compile()
    table, laws = plane_table(char, semi, mj=m if implicit else None)
    table.set_plate([0, 0, 0], [0, 0, 1])
    xt, yt = laws[0][0, :laws[2][0]], laws[1][0, :laws[2][0]]
    pad = float(np.interp(normal_load, yt, xt))
    # the static penetration: pad law below the thickness, bone spring in parallel beyond
    if pad > 0.016:
        lo, hi = 0.016, 0.025
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            f = np.interp(mid, xt, yt) + 2e7 * (mid - 0.016)
            lo, hi = (mid, hi) if f < normal_load else (lo, mid)
        pad = 0.5 * (lo + hi)
    body.pos = [0.0, 0.0, semi[2] - pad]
    m = spec.compile()
    d = mujoco.MjData(m)
    d.qvel[0] = speed0

    def extra(d):
        d.xfrc_applied[1, 2] -= normal_load
        d.xfrc_applied[1, 0] += push
    return m, d, table, laws, extra


def slide(m, d, table, laws, extra, steps):
    speeds = []
    ref.step_loop(m, d, kernel_for(m, table, laws), table, steps, extra=extra, every=1,
                  record=lambda d, t: speeds.append(float(d.qvel[0])))
    return np.array(speeds)


def test_friction_criterion_is_broken_by_the_explicit_law_at_50_kN():
    """mu F_n dt w / v_s = 0.6 x 50 kN x 1e-5 s / (0.332 kg x 0.1 m/s) = 9 > 2: without the
    body's mass the regularised damper overshoots and the body chatters about rest."""
    m, d, table, laws, extra = pressed_rig(50e3, speed0=0.05, implicit=False, k_t=None)
    speeds = slide(m, d, table, laws, extra, 400)
    assert np.sum(np.diff(np.sign(speeds[-100:])) != 0) > 50  # sign flips nearly every step
    assert np.max(np.abs(speeds[-100:])) > 0.05  # and no rest


def test_friction_is_stable_and_stops_a_sliding_calcaneus_at_50_kN():
    """Implicit gain: the tangential velocity decays monotonically to rest, it never reverses
    (no chatter), the friction never does negative work, and the body stops within the Coulomb
    stopping distance v0^2 m / (2 mu F_n) plus a step's travel (the regularised law alone: a
    stick spring would recoil elastically after the stop)."""
    speed0, load = 1.0, 50e3
    m, d, table, laws, extra = pressed_rig(load, speed0=speed0, k_t=None)
    speeds = slide(m, d, table, laws, extra, 2000)
    assert np.all(speeds >= -1e-12)  # never backwards
    assert np.all(np.diff(speeds) <= 1e-12)  # never faster
    assert abs(speeds[-1]) < 1e-6
    coulomb = speed0 ** 2 * CALCANEUS_KG / (2 * 0.6 * load)
    assert float(d.qpos[0]) < coulomb + speed0 * 1e-5
    assert table.out[0, cp.OUT_FRICTION_LOST] >= 0.0
    assert table.out[0, cp.OUT_FRICTION] <= 0.6 * table.out[0, cp.OUT_NORMAL] * (1 + 1e-12)


@pytest.mark.parametrize("dt", [1e-5, 5e-6])
def test_friction_slides_at_the_coulomb_rate_at_50_kN(dt):
    """Pushed past mu F_n the body slides with (push - mu F_n) / m, converged at both steps."""
    load, push = 50e3, 1.2 * 0.6 * 50e3
    m, d, table, laws, extra = pressed_rig(load, push=push, dt=dt)
    steps = round(2e-3 / dt)
    speeds = slide(m, d, table, laws, extra, steps)
    times = np.arange(steps) * dt
    sliding = speeds > 0.5
    rate = np.polyfit(times[sliding], speeds[sliding], 1)[0]
    assert rate == pytest.approx((push - 0.6 * load) / CALCANEUS_KG, rel=0.01)


def test_friction_holds_a_preloaded_foot_without_creep():
    """The stick spring still holds a static in-plane load below mu F_n (350 N preload, 100 N
    tangential): the body stops at the static deflection push / k_t, as the explicit law did."""
    m, d, table, laws, extra = pressed_rig(350.0, push=100.0)
    slide(m, d, table, laws, extra, 20000)
    assert float(d.qpos[0]) == pytest.approx(100.0 / 1e5, rel=0.02)
    assert abs(d.qvel[0]) < 1e-4


# -- bottoming ----------------------------------------------------------------------------------


def test_bone_spring_takes_over_past_the_tissue_thickness():
    """Past the tissue thickness t_b the force is the pad's plus k_b (delta - t_b), stored
    energy its integral; at 50 kN the heel-sized ellipsoid stays 7 mm from crossing the plate."""
    semi = [0.032, 0.030, 0.025]
    char = ref.characteristic(HEEL, thickness=0.016, k_bone=2e7)
    table, laws = plane_table(char, semi)
    table.set_plate([0, 0, 0], [0, 0, 1])
    body = {"pos": np.zeros(3), "R": np.eye(3), "com": np.zeros(3), "v_com": np.zeros(3),
            "omega": np.zeros(3)}
    arrays = ref.engine_arrays([body], np.random.default_rng(1))
    xt, yt = laws[0][0, :laws[2][0]], laws[1][0, :laws[2][0]]
    xfrc = np.zeros((2, 6))
    for delta in (0.010, 0.016, 0.017, 0.018):
        for a in (arrays[0], arrays[2], arrays[4]):
            a[1, 2] = 0.025 - delta
        call_arrays(arrays, table, laws, xfrc)
        bone = max(delta - 0.016, 0.0)
        assert table.out[0, cp.OUT_NORMAL] == pytest.approx(
            np.interp(delta, xt, yt) + 2e7 * bone, rel=1e-9)
        assert table.out[0, cp.OUT_STORED] == pytest.approx(
            ref.law_integral(xt, yt, delta) + 0.5 * 2e7 * bone ** 2, rel=1e-9)
    # 50 kN: 16 mm + (50 kN - F_pad(16 mm)) / 20 kN/mm
    depth = 0.016 + (50e3 - np.interp(0.016, xt, yt)) / 2e7
    assert 0.025 - depth > 0.007


# -- hysteresis and energy ----------------------------------------------------------------------


def cycle(table, laws, peak_force, count=2000):
    """Press an ellipsoid (axes along the world's) into a fixed plate to ``peak_force`` and pull
    it out; returns (work done on the contact, element's dissipated account, peak penetration)."""
    xt, yt = laws[0][0, :laws[2][0]], laws[1][0, :laws[2][0]]
    d_max = float(np.interp(peak_force, yt, xt))
    path = np.concatenate([np.linspace(0, d_max, count), np.linspace(d_max, -0.001, count)])
    table.set_plate([0, 0, 0], [0, 0, 1])
    h = table.shapes[0, cp.SEMI_AXES + 2]
    body = {"pos": np.zeros(3), "R": np.eye(3), "com": np.zeros(3), "v_com": np.zeros(3),
            "omega": np.zeros(3)}
    arrays = ref.engine_arrays([body], np.random.default_rng(1))
    xfrc = np.zeros((2, 6))
    forces = []
    for delta in path:  # the body at rest at each penetration of the path
        for a in (arrays[0], arrays[2], arrays[4]):  # frame origin, COM, subtree COM
            a[1, 2] = h - delta
        call_arrays(arrays, table, laws, xfrc)
        forces.append(table.out[0, cp.OUT_NORMAL])
        table.commit()
    forces = np.array(forces)
    work = float(np.sum(0.5 * (forces[1:] + forces[:-1]) * np.diff(path)))
    return work, table.out[0, cp.OUT_DISSIPATED], d_max


def test_load_unload_cycle_dissipates_the_closed_form_energy():
    slope = 4.4e6
    table, laws = plane_table(ref.characteristic(HEEL, slope=slope), [0.03, 0.03, 0.025])
    work, account, d_max = cycle(table, laws, 3000.0)
    closed = heel_integral(d_max) - 3000.0 ** 2 / (2 * slope)
    assert work == pytest.approx(closed, rel=2e-3)  # analytic law vs its 101-point table
    xt, yt = laws[0][0, :laws[2][0]], laws[1][0, :laws[2][0]]
    assert account == pytest.approx(ref.law_integral(xt, yt, d_max) - 3000.0 ** 2 / (2 * slope),
                                    rel=1e-12)
    assert account == pytest.approx(work, rel=1e-4)  # trapezoid over 4000 steps


@pytest.mark.parametrize("contact, peak, fraction", [("heel", 3000.0, 0.70),
                                                      ("mt1", 1500.0, 0.75),
                                                      ("mt5", 1500.0, 0.75)])
def test_model_pads_dissipate_their_design_fraction(contact, peak, fraction):
    model = load_model()
    pool = LawPool()
    pad = model.contact_ellipsoids[model.plane_contacts[contact].ellipsoid]
    table = cp.PlaneContactTable.from_parts(  # the pad alone, centred on a test body
        {contact: model.plane_contacts[contact]}, model.contact_ellipsoids, {pad.body: 1},
        {pad.body: np.asarray(pad.centre.si)}, pool)
    table.f_par[0, [cp.DAMPING, cp.FRICTION]] = 0.0
    laws = pool.arrays()
    work, account, d_max = cycle(table, laws, peak)
    xt, yt = laws[0][0, :laws[2][0]], laws[1][0, :laws[2][0]]
    assert account / ref.law_integral(xt, yt, d_max) == pytest.approx(fraction, abs=2e-3)
    assert work == pytest.approx(account, rel=1e-4)


def test_dropped_ellipsoid_conserves_energy_without_dissipation():
    semi = np.array([0.032, 0.030, 0.025])
    rotation = [12.0, 25.0, 0.0]
    spec = ref.rig_spec(dt=1e-5)
    axes = ref.ellipsoid_model("b", semi, rotation).axes()
    h = math.sqrt(np.array([0, 0, 1.0]) @ axes @ np.diag(semi ** 2) @ axes.T @ [0, 0, 1.0])
    ref.rig_body(spec, "body", "free", 1.0, [2e-3, 3e-3, 2.5e-3], semi, axes,
                 start=(0, 0, h + 0.01))
    m = spec.compile()
    d = mujoco.MjData(m)
    d.qvel[:] = [0.3, -0.1, 0.0, 2.0, -1.0, 0.5]
    table, laws = plane_table(ref.characteristic(HEEL), semi, rotation)
    table.set_plate([0, 0, 0], [0, 0, 1])
    energy, stored = [], []

    def record(d, table):
        energy.append(d.energy[0] + d.energy[1] + table.out[0, cp.OUT_STORED])
        stored.append(table.out[0, cp.OUT_STORED])

    ref.step_loop(m, d, kernel_for(m, table, laws), table, 80000, every=10, record=record)
    energy, stored = np.array(energy), np.array(stored)
    impact = 1.0 * G * 0.01 + 0.5 * (1.0 * (0.3 ** 2 + 0.1 ** 2))  # fall plus the sideways KE
    assert stored.max() > 0.05  # it hit the plate and bounced, maybe more than once
    assert np.max(np.abs(energy - energy[0])) / impact < 0.005
    assert np.all(table.out[0, cp.OUT_DISSIPATED] == 0.0)


# -- model file -----------------------------------------------------------------------------------


def test_model_plane_contacts_touch_the_floor_in_the_neutral_pose():
    model = load_model()
    built = build(model)
    pool = LawPool()
    table = cp.PlaneContactTable(built, pool)
    laws = pool.arrays()
    d = mujoco.MjData(built.mj)
    mujoco.mj_step1(built.mj, d)
    table.set_plate([0, 0, -0.078], [0, 0, 1])
    assert kernel_for(built.mj, table, laws, dt=1e-5)(d) == 0
    np.testing.assert_allclose(table.out[:, cp.OUT_PENETRATION], 0.0, atol=1e-12)
    assert table.names == ["heel", "mt1", "mt5"]


def _expect(data, *fragments):
    with pytest.raises(ModelError) as info:
        model_from_dict(data, label="bad.toml")
    for f in fragments:
        assert f in str(info.value), str(info.value)


def test_negative_stiffness_is_refused(model_dict):
    model_dict["plane_contacts"]["heel"]["characteristic"]["loading"]["k"] = -3000.0
    _expect(model_dict, "plane_contacts.heel.characteristic.loading", "stiffness k must be >= 0")


def test_unloading_slope_below_the_loading_slope_is_refused(model_dict):
    model_dict["plane_contacts"]["mt1"]["characteristic"]["unloading_slope"]["value"] = 2000.0
    _expect(model_dict, "plane_contacts.mt1.characteristic", "unloading_slope", "steepest")


@pytest.mark.parametrize("key, value, fragment", [("unloading_slope", -1.0, "> 0"),
                                                  ("damping", -300.0, ">= 0"),
                                                  ("friction", -0.6, ">= 0"),
                                                  ("friction_velocity", 0.0, "> 0")])
def test_negative_characteristic_values_are_refused(model_dict, key, value, fragment):
    model_dict["plane_contacts"]["mt5"]["characteristic"][key]["value"] = value
    _expect(model_dict, f"plane_contacts.mt5.characteristic.{key}", fragment)


def test_friction_without_smoothing_velocity_is_refused(model_dict):
    del model_dict["plane_contacts"]["heel"]["characteristic"]["friction_velocity"]
    _expect(model_dict, "plane_contacts.heel.characteristic", "friction_velocity: required")


def test_unknown_ellipsoid_is_refused(model_dict):
    model_dict["plane_contacts"]["heel"]["ellipsoid"] = "heel_pads"
    _expect(model_dict, "plane_contacts.heel.ellipsoid", "'heel_pads'")
