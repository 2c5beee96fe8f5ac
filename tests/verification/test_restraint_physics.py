"""Joint restraints against closed form: oscillation, energy conservation, hysteresis, Cardan."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from legsim.engine.build import build
from legsim.engine.step import Engine
from legsim.forces import restraint as rst
from legsim.forces.laws import LawPool
from legsim.model.loader import load_model, model_from_dict

from ..conftest import FIXTURES, TISSUE_SECTIONS


def _crossings(t, q):
    """Times of upward zero crossings, linearly interpolated."""
    i = np.nonzero((q[:-1] < 0) & (q[1:] >= 0))[0]
    return t[i] - q[i] * (t[i + 1] - t[i]) / (q[i + 1] - q[i])


def test_hinge_oscillates_at_sqrt_k_over_i():
    model = load_model(FIXTURES / "hinge.toml")
    engine = Engine(build(model, gravity=(0, 0, 0)))
    engine.set_coordinate("pivot", "rotation", 0.05)
    engine.advance(1.0, record_every=10)
    t = engine.stacked("time")
    q = engine.stacked("qpos")[:, 0]
    period = np.mean(np.diff(_crossings(t, q)))
    omega_exact = math.sqrt(40.0 / 0.01)  # k = 40 N m/rad, I_yy = 0.01 kg m^2
    assert 2 * math.pi / period == pytest.approx(omega_exact, rel=0.005)
    # without damping the amplitude holds (semi-implicit Euler is symplectic)
    assert np.max(np.abs(q[-2000:])) == pytest.approx(0.05, rel=0.005)


def _conservative_leg(model_dict):
    """The built-in skeleton with every restraint made linear and undamped."""
    for section in TISSUE_SECTIONS:
        model_dict.pop(section, None)
    stiffness = {"rad": 50.0, "mm": 1.0}
    for joint in model_dict["joints"].values():
        for dof, r in joint.get("restraints", {}).items():
            unit = "mm" if dof == "slide" else "rad"
            r["loading"] = {"kind": "linear", "k": stiffness[unit] * (40 if "tarso" in str(
                joint.get("description", "")) else 1), "x_unit": unit,
                            "y_unit": "kN" if unit == "mm" else "N m", "source": "test"}
            r.pop("damping", None)
    return model_from_dict(model_dict, label="conservative")


def test_whole_leg_energy_is_conserved(model_dict):
    engine = Engine(build(_conservative_leg(model_dict), gravity=(0, 0, 0)))
    rng = np.random.default_rng(7)
    engine.data.qvel[:] = rng.normal(0.0, 0.5, engine.mj.nv)
    engine.data.qvel[engine.built.dof("hip", "rotation").dof] = 0.3
    engine.advance(0.5, record_every=50)
    kinetic = engine.stacked("energy")[:, 1]
    stored = engine.stacked("restraint")[:, :, rst.OUT_STORED].sum(axis=1)
    total = kinetic + stored
    # semi-implicit Euler keeps a bounded O(omega dt) ripple on the energy; the drift is the trend,
    # measured between the means of the first and last 50 ms
    window = len(total) // 10
    drift = abs(total[-window:].mean() - total[:window].mean()) / total[:window].mean()
    assert drift < 1e-3, f"energy drift {drift:.2e}"
    assert np.max(np.abs(total - total[0])) / total[0] < 0.01
    assert np.all(engine.stacked("restraint")[:, :, rst.OUT_DISSIPATED] == 0.0)


def _single_restraint(law_table, slope, limit, damping=0.0):
    pool = LawPool()
    k = pool.add(*law_table)
    law_x, law_y, law_n = pool.arrays()
    i_par = np.array([[rst.SCALAR, 0, 0, k]], dtype=np.int64)
    f_par = np.array([[0.0, damping, slope, limit, 1.0]])  # neutral, damping, slope, limit, engaged
    return law_x, law_y, law_n, i_par, f_par


def _drive(q_path, args, dt=1e-4):
    """Prescribe q along a path through the kernel; returns moments, outputs, work done."""
    law_x, law_y, law_n, i_par, f_par = args
    state = np.zeros((1, rst.STATE_SIZE))
    nxt = np.zeros_like(state)
    out = np.zeros((1, rst.OUT_SIZE))
    moments, work = [], 0.0
    qpos, qvel, qfrc = np.zeros(1), np.zeros(1), np.zeros(1)
    for j, q in enumerate(q_path):
        qpos[0] = q
        qvel[0] = 0.0 if j == 0 else (q - q_path[j - 1]) / dt
        qfrc[0] = 0.0
        rst.restraint_forces(dt, qpos, qvel, law_x, law_y, law_n, i_par, f_par, state, nxt, out,
                             qfrc, np.zeros((3, 3)))
        state[:] = nxt
        moments.append(out[0, rst.OUT_ELASTIC])
        if j:
            work += 0.5 * (moments[-1] + moments[-2]) * (q - q_path[j - 1])
    return np.array(moments), out, work


def test_hysteresis_cycle_dissipates_the_closed_form_area():
    # stiffening loading: 20 N m/rad to 0.3 rad, 60 beyond; unloading slope 400 N m/rad
    law = ([-1.0, 0.0, 0.3, 1.0], [-50.0, 0.0, 6.0, 48.0])
    args = _single_restraint(law, slope=400.0, limit=0.05)
    q_max = 0.6
    path = np.concatenate([np.linspace(0, q_max, 6001), np.linspace(q_max, 0, 6001)[1:]])
    moments, out, work = _drive(path, args)
    f_peak = 6.0 + 60.0 * (q_max - 0.3)
    loading_work = 0.5 * 0.3 * 6.0 + 6.0 * 0.3 + 0.5 * 60.0 * 0.3**2
    area = loading_work - f_peak**2 / (2 * 400.0)
    assert work == pytest.approx(area, rel=2e-3)             # path integral of the moment
    assert out[0, rst.OUT_DISSIPATED] == pytest.approx(area, rel=2e-3)  # the element's account
    assert out[0, rst.OUT_STORED] == pytest.approx(0.0, abs=1e-12)
    residual = q_max - f_peak / 400.0
    assert np.all(moments[path < residual - 1e-6][len(path) // 2:] == 0.0)


def test_a_restraint_waiting_to_engage_keeps_no_history():
    """A rig restraint before its engagement event: no load, no loss, and its hysteresis state
    does not move: it starts fresh when engaged (before, a swing reported 4.7 J lost)."""
    law = ([-1.0, 0.0, 0.3, 1.0], [-50.0, 0.0, 6.0, 48.0])
    waiting = _single_restraint(law, slope=400.0, limit=0.05, damping=2.0)
    waiting[4][0, rst.ENGAGED] = 0.0
    swing = np.concatenate([np.linspace(0, 0.6, 3001), np.linspace(0.6, 0, 3001)[1:]])
    moments, out, _ = _drive(swing, waiting)
    assert np.all(moments == 0.0) and out[0, rst.OUT_MOMENT] == 0.0
    assert out[0, rst.OUT_DISSIPATED] == 0.0
    state = np.zeros((1, rst.STATE_SIZE))
    nxt = np.full_like(state, np.nan)
    law_x, law_y, law_n, i_par, f_par = waiting
    rst.restraint_forces(1e-4, np.array([0.6]), np.array([5.0]), law_x, law_y, law_n, i_par,
                         f_par, state, nxt, np.zeros((1, rst.OUT_SIZE)), np.zeros(1),
                         np.zeros((3, 3)))
    np.testing.assert_array_equal(nxt, state)  # the trial state is the state: nothing moved


def test_below_the_elastic_limit_nothing_is_dissipated():
    args = _single_restraint(([-1.0, 1.0], [-30.0, 30.0]), slope=300.0, limit=0.1)
    path = np.concatenate([np.linspace(0, 0.09, 901), np.linspace(0.09, -0.09, 1801)[1:],
                           np.linspace(-0.09, 0, 901)[1:]])
    _, out, work = _drive(path, args)
    assert abs(work) < 1e-9 and out[0, rst.OUT_DISSIPATED] == 0.0


@pytest.mark.parametrize("seed", range(5))
def test_cardan_angles_round_trip(seed):
    rng = np.random.default_rng(seed)
    angles = rng.uniform([-np.pi, -1.4, -np.pi], [np.pi, 1.4, np.pi])
    quat = np.zeros(4)
    parts = []
    for axis, a in zip(np.eye(3), angles):
        q = np.zeros(4)
        mujoco.mju_axisAngle2Quat(q, axis, a)
        parts.append(q)
    tmp = np.zeros(4)
    mujoco.mju_mulQuat(tmp, parts[0], parts[1])   # intrinsic X, then Y', then Z''
    mujoco.mju_mulQuat(quat, tmp, parts[2])
    p1, p2, p3 = rst.cardan_angles(quat)
    np.testing.assert_allclose([p1, p2, p3], angles, atol=1e-12)


def test_cardan_torque_is_conjugate_to_the_angles(model):
    """tau . omega = -sum M_i dp_i/dt: the Cardan restraint does exactly its own work."""
    built = build(model)
    engine = Engine(built)
    forces = engine.forces
    ball = built.ball_joints["midtarsal"]
    rng = np.random.default_rng(3)
    rows = [i for i, n in enumerate(forces.restraints.names) if n.startswith("midtarsal")]
    for _ in range(5):
        q = rng.normal(size=4)
        engine.data.qpos[ball.qpos:ball.qpos + 4] = q / np.linalg.norm(q) * np.sign(q[0])
        engine.data.qvel[ball.dof:ball.dof + 3] = rng.normal(size=3)
        forces.evaluate(engine.data, 1e-5)
        power = engine.data.qfrc_applied[ball.dof:ball.dof + 3] @ engine.data.qvel[
            ball.dof:ball.dof + 3]
        out = forces.restraints.out[rows]
        assert power == pytest.approx(-np.sum(out[:, rst.OUT_MOMENT] * out[:, rst.OUT_RATE]),
                                      rel=1e-9)


def test_cardan_singularity_stops_the_run(model):
    engine = Engine(build(model))
    ball = engine.built.ball_joints["midtarsal"]
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, np.array([0.0, 1.0, 0.0]), math.radians(88))
    engine.data.qpos[ball.qpos:ball.qpos + 4] = q
    from legsim.engine.step import SimulationError
    with pytest.raises(SimulationError, match="midtarsal_cardan.*singularity"):
        engine.advance(1e-4)
