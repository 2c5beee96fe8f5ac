"""Belts (ligaments, muscles) with Maxwell elements: closed forms, sign rules, rupture, oracle.

Every test builds the shipped model, poses it with MuJoCo (``mj_forward`` fills xpos, xmat,
xipos, cvel, subtree_com) and calls the compiled kernel directly.

Oracles
-------
* Maxwell element under a held elongation x: F(t) = k x exp(-t k / c) (linear spring, exact
  update), and (1 + k dt / c)^-n for implicit Euler.
* Wrenches: the tension along each segment at its end points, summed by hand.
* ``belt_reference.py``: the same family in plain numpy with MuJoCo's point Jacobian for the
  velocities.
"""

import copy
import math

import mujoco
import numpy as np
import pytest
from belt_reference import reference_belt_forces

from legsim.engine.build import build
from legsim.forces import belt as B
from legsim.forces.laws import LawPool
from legsim.model.loader import ModelError, builtin_model_path, model_from_dict, read_toml

DT = 1e-5
#: kernel vs reference: both evaluate the same closed forms in a different order (roundoff)
REFERENCE_RTOL = 1e-12


class Rig:
    """A built model, its MuJoCo data and belt table, posed and evaluated by the tests."""

    def __init__(self, model):
        self.built = build(model)
        self.mj, self.data = self.built.mj, mujoco.MjData(self.built.mj)
        self.pool = LawPool()
        self.table = B.BeltTable(self.built, self.pool)
        self.law = self.pool.arrays()

    def pose(self, degrees=None, qvel=None, qpos=None):
        """Set joint angles {mj joint name: deg} (others 0) or a full qpos; run mj_forward."""
        d = self.data
        d.qpos[:] = self.mj.qpos0 if qpos is None else qpos
        for name, angle in (degrees or {}).items():
            d.qpos[self.built.dofs[name].qpos] = math.radians(angle)
        d.qvel[:] = 0.0 if qvel is None else qvel
        mujoco.mj_forward(self.mj, d)

    def evaluate(self, rows=slice(None), time=0.0, dt=DT, with_energy=True):
        """Run the kernel on ``rows`` of the table; returns (status, xfrc)."""
        d, t = self.data, self.table
        xfrc = np.zeros((self.mj.nbody, 6))
        status = B.belt_forces(time, dt, d.xpos, d.xmat, d.xipos, d.cvel, d.subtree_com,
                               self.mj.body_rootid, *self.law, t.i_par[rows], t.f_par[rows],
                               t.points[rows], t.state[rows], t.next_state[rows], t.out[rows],
                               xfrc, t.work, with_energy)
        return status, xfrc

    def row(self, name):
        return self.table.names.index(name)


def raw_model():
    return read_toml(builtin_model_path())


def variant_model():
    """The shipped model with nonlinear Maxwell springs and belt damping (exercises every path)."""
    data = copy.deepcopy(raw_model())
    ligaments, muscles = data["ligaments"], data["muscles"]
    ligaments["atfl"]["maxwell"]["spring"] = {
        "kind": "table", "x": [0.0, 1.0, 2.0, 4.0], "y": [0.0, 20.0, 70.0, 250.0],
        "x_unit": "mm", "y_unit": "N", "source": "test: convex spring"}
    muscles["soleus"]["maxwell"]["spring"] = {
        "kind": "exponential", "A": 400.0, "B": 8.0, "x_unit": "1", "y_unit": "N",
        "source": "test: exponential spring in strain"}
    for belt in ("cfl", "tcl", "pttl"):
        ligaments[belt]["damping"] = {"value": 300.0, "unit": "N s/m", "source": "test: damping"}
    muscles["gastrocnemius"]["damping"] = {"value": 2.0, "unit": "N s/mm", "source": "test"}
    return model_from_dict(data, "variant")


@pytest.fixture(scope="module")
def rig():
    return Rig(model_from_dict(raw_model(), "shipped"))


@pytest.fixture(scope="module")
def variant():
    return Rig(variant_model())


@pytest.fixture(autouse=True)
def fresh_states(request):
    for name in ("rig", "variant"):
        if name in request.fixturenames:
            table = request.getfixturevalue(name).table
            table.state[:] = 0.0
            table.next_state[:] = 0.0


def hold(rig, rows, steps, dt=DT):
    """Step the kernel ``steps`` times at a fixed pose; (times, out rows) before each commit."""
    times, outs = [], []
    for n in range(steps):
        assert rig.evaluate(rows, time=n * dt, dt=dt)[0] == 0
        times.append(n * dt)
        outs.append(rig.table.out[rows].copy())
        rig.table.commit()
    return np.array(times), np.array(outs)


def test_maxwell_relaxes_exactly_under_held_elongation(rig):
    """Soleus (linear spring 200 N/mm, c = 1 N s/mm): F_m = k x exp(-t k / c), asked 0.1 %."""
    r = rig.row("muscle_soleus")
    rig.pose({"ankle_rotation": 0.0})  # about 3.2 kN: below the Achilles failure
    times, outs = hold(rig, slice(r, r + 1), 1500)  # three time constants
    k, c = 200e3, 1e3
    x = outs[0, 0, B.OUT_LENGTH] - rig.table.f_par[r, B.MAXWELL_SLACK]  # beyond its own slack
    expected = k * x * np.exp(-times * k / c)
    assert x > 0.01
    np.testing.assert_allclose(outs[:, 0, B.OUT_MAXWELL], expected, rtol=1e-9)
    # a held element keeps its energy: what the spring loses, the damper has dissipated
    total = outs[:, 0, B.OUT_STORED] + outs[:, 0, B.OUT_DISSIPATED]
    np.testing.assert_allclose(total, outs[0, 0, B.OUT_STORED], rtol=1e-12)


def test_nonlinear_spring_step_is_implicit_euler():
    """A table spring takes the Newton path: (1 + k dt / c)^-n exactly, exp(-t k / c) to 0.1 %."""
    data = copy.deepcopy(raw_model())
    data["ligaments"]["atfl"]["maxwell"]["spring"] = {
        "kind": "table", "x": [0.0, 1.0], "y": [0.0, 45.0], "x_unit": "mm", "y_unit": "N",
        "source": "test: the linear spring as a table"}
    rig = Rig(model_from_dict(data, "table spring"))
    r = rig.row("ligament_atfl")
    rig.pose({"ankle_rotation": 30.0})
    times, outs = hold(rig, slice(r, r + 1), 20000)  # two time constants of 0.1 s
    k, c = 45e3, 4.5e3
    x = outs[0, 0, B.OUT_ELONGATION]
    n = np.arange(times.size)
    np.testing.assert_allclose(outs[:, 0, B.OUT_MAXWELL], k * x * (1 + k * DT / c) ** -n,
                               rtol=1e-10)
    np.testing.assert_allclose(outs[:, 0, B.OUT_MAXWELL], k * x * np.exp(-times * k / c),
                               rtol=1e-3)


def test_slack_belt_carries_exactly_zero(rig):
    """Knee flexed 60 deg: the gastrocnemius is slack; with any damper state it carries 0.0."""
    r = rig.row("muscle_gastrocnemius")
    rig.pose({"knee_rotation": 60.0, "ankle_rotation": -20.0}, qvel=np.full(rig.mj.nv, 3.0))
    rig.table.state[r, B.E_D] = 0.004
    status, xfrc = rig.evaluate(slice(r, r + 1))
    assert status == 0
    assert rig.table.out[r, B.OUT_ELONGATION] < 0.0
    for col in (B.OUT_TENSION, B.OUT_BELT, B.OUT_MAXWELL, B.OUT_STORED):
        assert rig.table.out[r, col] == 0.0
    assert np.all(xfrc == 0.0)
    k, c = rig.table.f_par[r, B.MAXWELL_K], rig.table.f_par[r, B.MAXWELL_DAMPING]
    # force-free, the damper recovers toward e+ = 0 at the spring's rate
    assert rig.table.next_state[r, B.E_D] == pytest.approx(0.004 * math.exp(-k * DT / c),
                                                            rel=1e-12)


def test_maxwell_branch_recovers_after_unloading(rig):
    """Stretched, shortened below its damper (slack spring) and held 5 time constants, then
    stretched back: the branch pulls k x again, as a recovered tissue does (a damper that never
    shortened would leave it slack)."""
    r = rig.row("muscle_soleus")
    rows = slice(r, r + 1)
    slack = rig.table.f_par[r, B.MAXWELL_SLACK]
    k, c = rig.table.f_par[r, B.MAXWELL_K], rig.table.f_par[r, B.MAXWELL_DAMPING]
    rig.pose({"ankle_rotation": 0.0})
    rig.evaluate(rows)
    stretched = rig.table.out[r, B.OUT_LENGTH] - slack
    rig.table.state[r, B.E_D] = stretched  # relaxed at the stretched length
    rig.pose({"ankle_rotation": 10.0})  # plantarflexed: shorter, the spring slack
    rig.evaluate(rows)
    shortened = rig.table.out[r, B.OUT_LENGTH] - slack
    assert 0.0 < shortened < stretched and rig.table.out[r, B.OUT_MAXWELL] == 0.0
    hold(rig, rows, int(5 * c / k / DT))
    np.testing.assert_allclose(rig.table.state[r, B.E_D], shortened,
                               atol=(stretched - shortened) * math.exp(-4.9))
    rig.pose({"ankle_rotation": 0.0})
    rig.evaluate(rows)
    np.testing.assert_allclose(rig.table.out[r, B.OUT_MAXWELL], k * (stretched - shortened),
                               rtol=0.01)


def test_maxwell_branch_acts_beyond_its_own_slack():
    """A Maxwell slack shorter than the belt's: between the two the belt law carries nothing
    and the tension is the Maxwell spring's alone, k (L - L0m - e_d)."""
    data = copy.deepcopy(raw_model())
    soleus = data["muscles"]["soleus"]
    probe = Rig(model_from_dict(data, "probe"))
    r = probe.row("muscle_soleus")
    probe.pose({"ankle_rotation": 0.0})
    probe.evaluate(slice(r, r + 1))
    length = probe.table.out[r, B.OUT_LENGTH]
    soleus["slack_length"] = {"value": length + 0.002, "unit": "m", "source": "test"}
    soleus["maxwell"]["slack_length"] = {"value": length - 0.003, "unit": "m", "source": "test"}
    split = Rig(model_from_dict(data, "split slack"))
    split.pose({"ankle_rotation": 0.0})
    split.table.state[r, B.E_D] = 0.001
    split.evaluate(slice(r, r + 1))
    out, k = split.table.out[r], split.table.f_par[r, B.MAXWELL_K]
    assert out[B.OUT_ELONGATION] == pytest.approx(-0.002, abs=1e-12)
    assert out[B.OUT_BELT] == 0.0
    assert out[B.OUT_TENSION] == pytest.approx(k * 0.002, rel=1e-9)
    assert out[B.OUT_MAXWELL] == out[B.OUT_TENSION]


def test_tension_is_never_negative_over_a_random_history(variant):
    """Random poses and fast velocities, damping on, no rupture: tension >= 0, 0 when slack."""
    rng = np.random.default_rng(7)
    table = variant.table
    failures = table.f_par[:, [B.FAILURE, B.GROUP_FAILURE]].copy()
    table.f_par[:, [B.FAILURE, B.GROUP_FAILURE]] = np.inf
    taut = cut = 0
    try:
        for step in range(400):
            degrees = {"ankle_rotation": rng.uniform(-30, 40),
                       "subtalar_rotation": rng.uniform(-20, 20),
                       "knee_rotation": rng.uniform(0, 90)}
            variant.pose(degrees, qvel=rng.normal(0.0, 20.0, variant.mj.nv))
            assert variant.evaluate(time=step * DT)[0] == 0
            out = table.out
            assert np.all(out[:, B.OUT_TENSION] >= 0.0) and np.all(out[:, B.OUT_MAXWELL] >= 0.0)
            slack = ((out[:, B.OUT_ELONGATION] <= 0.0)  # the belt and its Maxwell branch
                     & (out[:, B.OUT_LENGTH] <= table.f_par[:, B.MAXWELL_SLACK]))
            assert np.all(out[slack, B.OUT_TENSION] == 0.0)
            taut += np.sum(~slack)
            cut += np.sum(~slack & (out[:, B.OUT_TENSION] == 0.0))  # damping slackened it
            table.commit()
    finally:
        table.f_par[:, [B.FAILURE, B.GROUP_FAILURE]] = failures
    assert taut > 500 and cut > 10
    assert np.all(np.isfinite(table.state)) and np.all(table.state[:, B.DISSIPATED] >= 0.0)


def world_point(rig, body, point_m):
    b = rig.built.body_ids[body]
    return rig.data.xpos[b] + rig.data.xmat[b].reshape(3, 3) @ rig.built.body_point(body, point_m)


def test_wrench_is_the_tension_along_the_segment_at_its_ends(rig):
    """ATFL at 30 deg plantarflexion, by hand: +T u at the fibula end, -T u at the talus end."""
    r = rig.row("ligament_atfl")
    rig.pose({"ankle_rotation": 30.0, "subtalar_rotation": 5.0})
    status, xfrc = rig.evaluate(slice(r, r + 1))
    atfl = rig.built.model.ligaments["atfl"]
    p0 = world_point(rig, "fibula_lower", atfl.origin.point.si)
    p1 = world_point(rig, "talus", atfl.insertion.point.si)
    tension = rig.table.out[r, B.OUT_TENSION]
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    assert status == 0 and tension > 50.0
    expected = np.zeros_like(xfrc)
    for body, point, force in (("fibula_lower", p0, tension * u), ("talus", p1, -tension * u)):
        b = rig.built.body_ids[body]
        expected[b, :3] = force
        expected[b, 3:] = np.cross(point - rig.data.xipos[b], force)
    np.testing.assert_allclose(xfrc, expected, rtol=0, atol=1e-12 * tension)
    assert rig.table.out[r, B.OUT_LENGTH] == pytest.approx(np.linalg.norm(p1 - p0), rel=1e-14)


def test_belt_through_a_via_point_exerts_no_net_wrench(rig):
    """Gastrocnemius femur -> tibia via -> calcaneus: forces and moments about O sum to 0."""
    r = rig.row("muscle_gastrocnemius")
    rig.pose({"ankle_rotation": -25.0, "subtalar_rotation": 8.0})
    status, xfrc = rig.evaluate(slice(r, r + 1))
    tension = rig.table.out[r, B.OUT_TENSION]
    assert status == 0 and tension > 100.0
    loaded = np.flatnonzero(np.any(xfrc != 0.0, axis=1))
    ids = rig.built.body_ids
    assert set(loaded) == {ids["femur"], ids["tibia_lower"], ids["calcaneus"]}
    moment_about_origin = xfrc[:, 3:] + np.cross(rig.data.xipos, xfrc[:, :3])
    assert np.abs(xfrc[:, :3].sum(axis=0)).max() < 1e-12 * tension
    assert np.abs(moment_about_origin.sum(axis=0)).max() < 1e-12 * tension
    # the insertion force column is the force on the calcaneus
    np.testing.assert_allclose(rig.table.out[r, B.OUT_FX:B.OUT_FZ + 1], xfrc[ids["calcaneus"], :3],
                               rtol=0, atol=1e-12 * tension)


@pytest.mark.parametrize("angle, taut", [(20.0, False), (0.0, False), (-6.0, False),
                                         (-11.9, False), (-12.2, True), (-15.0, True)])
def test_gastrocnemius_slack_until_12_deg_dorsiflexion_with_the_knee_straight(rig, angle, taut):
    r = rig.row("muscle_gastrocnemius")
    rig.pose({"knee_rotation": 0.0, "ankle_rotation": angle})
    assert rig.evaluate(slice(r, r + 1))[0] == 0
    tension = rig.table.out[r, B.OUT_TENSION]
    assert (tension > 0.0) if taut else (tension == 0.0)


def test_ligament_ruptures_once_and_carries_nothing_after(rig):
    """ATFL driven into plantarflexion: rupture above 231 N, flagged once, zero from then on."""
    r = rig.row("ligament_atfl")
    rows = slice(r, r + 1)
    failure = rig.table.f_par[r, B.FAILURE]
    named, tensions = [], []
    angles = list(np.arange(25.0, 60.0, 0.25)) + [30.0, 28.0]
    for step, angle in enumerate(angles):
        rig.pose({"ankle_rotation": angle})
        assert rig.evaluate(rows, time=0.1 + step * DT)[0] == 0
        fresh = rig.table.newly_ruptured()
        if fresh:
            step_ruptured, dissipated_before = step, rig.table.state[r, B.DISSIPATED]
        named += fresh
        tensions.append(rig.table.out[r, B.OUT_TENSION])
        rig.table.commit()
    assert named == ["ligament_atfl"]
    out, state = rig.table.out[r], rig.table.state[r]
    assert out[B.OUT_RUPTURED] == 1.0 and state[B.RUPTURED] == 1.0
    assert out[B.OUT_RUPTURE_TIME] == pytest.approx(0.1 + step_ruptured * DT, abs=1e-15)
    assert out[B.OUT_RUPTURE_FORCE] > failure
    assert max(tensions[:step_ruptured]) <= failure
    assert all(t == 0.0 for t in tensions[step_ruptured:])
    assert state[B.DISSIPATED] > dissipated_before  # the stored energy was released


def test_achilles_ruptures_on_the_resultant_of_its_members(rig):
    """Soleus just under 4600 N alone, the gastrocnemius adds the rest: both rupture together."""
    rows = slice(rig.row("muscle_gastrocnemius"), rig.row("muscle_soleus") + 1)
    g, s = rig.row("muscle_gastrocnemius"), rig.row("muscle_soleus")
    table, failure = rig.table, rig.built.model.achilles.failure_force.si
    rig.pose({"knee_rotation": 0.0, "ankle_rotation": -15.0})
    rig.evaluate(rows)
    # each Maxwell branch's elongation beyond its own slack
    e_g, e_s = table.out[[g, s], B.OUT_LENGTH] - table.f_par[[g, s], B.MAXWELL_SLACK]
    table.state[[g, s], B.E_D] = e_g, e_s  # both Maxwell branches relaxed: the belts alone
    rig.evaluate(rows)
    soleus_belt = table.out[s, B.OUT_BELT]
    table.state[s, B.E_D] = e_s - (failure - 100.0 - soleus_belt) / 200e3  # soleus: 4500 N
    table.state[g, B.E_D] = e_g  # gastrocnemius Maxwell relaxed: resultant below failure
    rig.evaluate(rows)
    assert table.out[s, B.OUT_TENSION] == pytest.approx(failure - 100.0, rel=1e-9)
    assert table.out[g, B.OUT_TENSION] < 100.0
    assert table.newly_ruptured() == []
    table.state[g, B.E_D] = 0.0  # now the gastrocnemius adds about 200 N
    rig.evaluate(rows, time=0.25)
    assert sorted(table.newly_ruptured()) == ["muscle_gastrocnemius", "muscle_soleus"]
    resultant = table.out[s, B.OUT_RUPTURE_FORCE]
    assert failure < resultant < failure + 250.0
    assert table.out[g, B.OUT_RUPTURE_FORCE] == resultant
    assert np.all(table.out[rows, B.OUT_TENSION] == 0.0)
    table.commit()
    status, xfrc = rig.evaluate(rows, time=0.25 + DT)
    assert status == 0 and np.all(xfrc == 0.0) and table.newly_ruptured() == []
    assert np.all(table.out[rows, B.OUT_RUPTURE_TIME] == 0.25)


def random_qpos(rig, rng):
    qpos = rig.mj.qpos0.copy()
    for name, dof in rig.built.dofs.items():
        span = {"ankle_rotation": 0.6, "subtalar_rotation": 0.4, "knee_rotation": 1.2}.get(
            name, 0.003 if dof.linear else 0.08)
        qpos[dof.qpos] = rng.uniform(-span, span) + (span if name == "knee_rotation" else 0.0)
    for ball in rig.built.ball_joints.values():
        axis = rng.normal(size=3)
        half = 0.5 * rng.uniform(0.0, 0.15)
        axis /= np.linalg.norm(axis)
        qpos[ball.qpos:ball.qpos + 4] = np.r_[np.cos(half), np.sin(half) * axis]
    return qpos


def test_kernel_matches_the_numpy_reference_on_random_states(variant):
    """60 random poses, velocities and states; lowered failure forces make belts rupture."""
    rng = np.random.default_rng(2024)
    table, rows = variant.table, len(variant.table.names)
    base_failures = table.f_par[:, [B.FAILURE, B.GROUP_FAILURE]].copy()
    in_group = table.i_par[:, B.GROUP] >= 0
    seen = {"rupture": 0, "group rupture": 0, "newton step": 0, "damping cut": 0}
    try:
        for _ in range(60):
            variant.pose(qpos=random_qpos(variant, rng), qvel=rng.normal(0.0, 5.0, variant.mj.nv))
            table.state[:, B.E_D] = rng.uniform(0.0, 0.004, rows)
            table.state[:, B.DISSIPATED] = rng.uniform(0.0, 1.0, rows)
            table.state[:, B.RUPTURED] = rng.random(rows) < 0.1
            table.state[:, B.LONGEST] = rng.uniform(0.0, 0.5, rows)  # [m]: below or above L
            table.state[:, B.HIGHEST] = rng.uniform(0.0, 300.0, rows)  # [N]: ... or tension
            table.state[:, B.GROUP_HIGHEST] = rng.uniform(0.0, 3000.0) * in_group
            table.f_par[:, B.FAILURE] = base_failures[:, 0] * rng.uniform(0.05, 2.0, rows)
            table.f_par[:, B.GROUP_FAILURE] = base_failures[:, 1] * rng.uniform(0.05, 1.2)
            time = rng.uniform(-0.7, 0.1)
            status, xfrc = variant.evaluate(time=time)
            assert status == 0
            ref_xfrc, ref_out, ref_next = reference_belt_forces(
                time, DT, variant.mj, variant.data, *variant.law, table.i_par, table.f_par,
                table.points, table.state)
            for got, want in ((xfrc[:, :3], ref_xfrc[:, :3]), (xfrc[:, 3:], ref_xfrc[:, 3:])):
                np.testing.assert_allclose(got, want, rtol=0,
                                           atol=REFERENCE_RTOL * np.abs(want).max())
            for got, want, what in ((table.out, ref_out, "out"), (table.next_state, ref_next,
                                                                   "state")):
                for col in range(want.shape[1]):
                    np.testing.assert_allclose(
                        got[:, col], want[:, col], rtol=0, err_msg=f"{what} column {col}",
                        atol=REFERENCE_RTOL * max(np.abs(want[:, col]).max(), 1e-300))
            fresh = (ref_next[:, B.RUPTURED] != 0) & (table.state[:, B.RUPTURED] == 0)
            intact = table.state[:, B.RUPTURED] == 0
            seen["rupture"] += np.sum(fresh & ~in_group)
            seen["group rupture"] += np.sum(fresh & in_group)
            seen["newton step"] += np.sum(intact & (table.i_par[:, B.SPRING_LINEAR] == 0)
                                          & (table.i_par[:, B.SPRING_LAW] >= 0)
                                          & (ref_out[:, B.OUT_ELONGATION] > table.state[:, B.E_D]))
            seen["damping cut"] += np.sum(intact & ~fresh & (ref_out[:, B.OUT_TENSION] == 0.0)
                                          & (ref_out[:, B.OUT_ELONGATION] > 0.0))
    finally:
        table.f_par[:, [B.FAILURE, B.GROUP_FAILURE]] = base_failures
    assert all(count > 0 for count in seen.values()), seen  # every branch was compared


def _bad(path, value):
    def edit(data):
        *keys, last = path
        node = data
        for key in keys:
            node = node[key]
        if value is KeyError:
            del node[last]
        else:
            node[last] = value(node[last]) if callable(value) else value
    return edit


BAD_DATA = [
    (("ligaments", "atfl", "origin", "body"), "talsu",
     "ligaments.atfl.origin.body: no body 'talsu' in [bodies]"),
    (("muscles", "soleus", "via", 0, "body"), "tibia",
     "muscles.soleus.via.0.body: no body 'tibia'"),
    (("ligaments", "cfl", "maxwell", "spring", "k"), -35.0,
     "ligaments.cfl.maxwell.spring: stiffness k must be >= 0"),
    (("ligaments", "atfl", "law"), {"kind": "table", "x": [0.0, 0.1, 0.2], "y": [0.0, 50.0, 40.0],
                                    "x_unit": "1", "y_unit": "N", "source": "test: bad table"},
     "ligaments.atfl.law: loading table must be monotone"),
    (("ligaments", "tcl", "insertion", "point"), lambda p: {**p, "value": [0.008, 0.034, 0.016]},
     "ligaments.tcl.insertion: the insertion coincides with the origin"),
    (("muscles", "gastrocnemius", "via", 0, "point"),
     lambda p: {**p, "value": [-0.047, -0.003, -0.030]},
     "muscles.gastrocnemius.insertion: the insertion coincides with via point 0"),
    (("ligaments", "pttl", "law", "x_unit"), "deg", "ligaments.pttl.law: a belt law maps"),
    (("ligaments", "attl", "slack_length", "value"), -20.0,
     "ligaments.attl.slack_length: value must be > 0"),
    (("ligaments", "ptfl", "failure_force"), KeyError, "ligaments.ptfl.failure_force: required"),
    (("achilles", "members"), ["soleus", "plantaris"],
     "achilles.members: no muscle 'plantaris' in [muscles]"),
]


@pytest.mark.parametrize("path, value, message", BAD_DATA, ids=[".".join(map(str, b[0]))
                                                                 for b in BAD_DATA])
def test_bad_tissue_data_names_the_element_and_key(path, value, message):
    data = copy.deepcopy(raw_model())
    _bad(path, value)(data)
    with pytest.raises(ModelError) as err:
        model_from_dict(data, "lower_extremity_50m.toml")
    assert str(err.value).startswith("lower_extremity_50m.toml: ")
    assert message in str(err.value)


def test_energy_flag_changes_only_the_stored_energy_column(variant):
    """with_energy=False (unrecorded steps) gives the same loads, states and other outputs."""
    rng = np.random.default_rng(11)
    table = variant.table
    variant.pose(qpos=random_qpos(variant, rng), qvel=rng.normal(0.0, 5.0, variant.mj.nv))
    table.state[:, B.E_D] = rng.uniform(0.0, 0.002, len(table.names))
    _, with_energy = variant.evaluate(with_energy=True)
    out, next_state = table.out.copy(), table.next_state.copy()
    table.out[:, B.OUT_STORED] = -1.0
    _, without = variant.evaluate(with_energy=False)
    assert np.array_equal(with_energy, without) and np.array_equal(next_state, table.next_state)
    others = [c for c in range(B.OUT_SIZE) if c != B.OUT_STORED]
    assert np.array_equal(out[:, others], table.out[:, others])
    intact = table.next_state[:, B.RUPTURED] == 0.0  # a rupture zeroes the column anyway
    assert np.all(table.out[intact, B.OUT_STORED] == -1.0)
    assert np.any(out[intact, B.OUT_STORED] > 0.0)


def test_a_zero_length_segment_stops_the_kernel_and_names_the_row(rig):
    r = rig.row("ligament_cfl")
    t = rig.table
    i_par, points = t.i_par.copy(), t.points.copy()
    i_par[r, B.BODY0 + 1], points[r, 1] = i_par[r, B.BODY0], points[r, 0]  # insertion = origin
    d = rig.data
    rig.pose()
    status = B.belt_forces(0.0, DT, d.xpos, d.xmat, d.xipos, d.cvel, d.subtree_com,
                           rig.mj.body_rootid, *rig.law, i_par, t.f_par, points, t.state,
                           t.next_state, t.out, np.zeros((rig.mj.nbody, 6)), t.work)
    assert status == r + 1


def test_energy_balance_of_a_released_foot(rig):
    """MuJoCo steps the leg (hip and knee locked, no other element) with only the belts acting:
    kinetic + potential + stored + dissipated stays constant. The force of a step is the one at
    its start (semi-implicit Euler), so the balance closes to O(dt): within 0.3 % of the initial
    stored energy at dt = 1e-5 s (measured 0.19 %) while the dampers dissipate 84 % of it."""
    built, mj, table = rig.built, rig.mj, rig.table
    mj.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    data = mujoco.MjData(mj)
    failures = table.f_par[:, [B.FAILURE, B.GROUP_FAILURE]].copy()
    table.f_par[:, [B.FAILURE, B.GROUP_FAILURE]] = np.inf  # no rupture: energy stays in play
    data.qpos[built.dofs["ankle_rotation"].qpos] = math.radians(-15.0)
    data.qpos[built.dofs["subtalar_rotation"].qpos] = math.radians(-8.0)
    for name in ("hip_rotation", "hip_slide", "knee_rotation", "knee_slide"):
        data.eq_active[built.dofs[name].lock] = 1  # locked at 0, their current value
    totals = []
    try:
        for step in range(10000):
            mujoco.mj_step1(mj, data)
            data.xfrc_applied[:] = 0.0
            assert B.belt_forces(data.time, DT, data.xpos, data.xmat, data.xipos, data.cvel,
                                 data.subtree_com, mj.body_rootid, *rig.law, table.i_par,
                                 table.f_par, table.points, table.state, table.next_state,
                                 table.out, data.xfrc_applied, table.work,
                                 step % 500 == 0) == 0
            if step % 500 == 0:
                totals.append((data.energy.sum(), table.out[:, B.OUT_STORED].sum(),
                               table.out[:, B.OUT_DISSIPATED].sum()))
            mujoco.mj_step2(mj, data)
            table.commit()
    finally:
        table.f_par[:, [B.FAILURE, B.GROUP_FAILURE]] = failures
        mj.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    totals = np.array(totals)
    stored0 = totals[0, 1]
    assert stored0 > 50.0 and totals[-1, 2] > 0.5 * stored0
    drift = np.abs(totals.sum(axis=1) - totals[0].sum()).max()
    assert drift < 3e-3 * stored0


def test_the_longest_length_and_highest_tension_states_are_those_of_every_step(model):
    """The states ``LONGEST``, ``HIGHEST`` and ``GROUP_HIGHEST`` after a run are the largest
    path length of every step taken and of the pose the Maxwell elements were relaxed at, the
    highest tension and the highest resultant of the Achilles' members (a foot swinging free,
    hip and knee locked): the compiled loop's against what a plain loop's steps evaluated, one
    by one."""
    from legsim.engine.step import Engine

    engine = Engine(build(model))
    engine.set_coordinate("ankle", "rotation", math.radians(-15.0), rate=12.0)
    engine.set_coordinate("subtalar", "rotation", math.radians(-8.0), rate=-6.0)
    engine.lock("hip_rotation", "hip_slide", "knee_rotation", "knee_slide")
    engine.forward()
    engine.relax_maxwell()
    belts = engine.forces.belts
    longest = belts.out[:, B.OUT_LENGTH].copy()  # the relaxed pose
    np.testing.assert_array_equal(belts.state[:, B.LONGEST], longest)
    plain, compiled = copy.deepcopy(engine), copy.deepcopy(engine)
    plain.compiled = False
    members = plain.forces.belts.i_par[:, B.GROUP] == 0
    highest, resultant = np.zeros(len(longest)), 0.0
    steps = 3000
    for _ in range(steps):
        plain.advance(plain.dt)
        out = plain.forces.belts.out
        longest = np.maximum(longest, out[:, B.OUT_LENGTH])
        highest = np.maximum(highest, out[:, B.OUT_TENSION])
        resultant = max(resultant, float(np.linalg.norm(out[members, B.OUT_FX:B.OUT_FZ + 1]
                                                        .sum(axis=0))))
        np.testing.assert_array_equal(plain.forces.belts.state[:, B.LONGEST], longest)
        np.testing.assert_array_equal(plain.forces.belts.state[:, B.HIGHEST], highest)
    compiled.advance(steps * compiled.dt)
    state = compiled.forces.belts.state
    np.testing.assert_array_equal(state[:, B.LONGEST], longest)
    np.testing.assert_array_equal(state[:, B.HIGHEST], highest)
    assert np.count_nonzero(highest) >= 5 and np.all(highest[members] > 0.0)
    assert np.all(state[~members, B.GROUP_HIGHEST] == 0.0)
    np.testing.assert_allclose(state[members, B.GROUP_HIGHEST], resultant, rtol=1e-14)
    start, end = engine.forces.belts.out[:, B.OUT_LENGTH], plain.forces.belts.out[:, B.OUT_LENGTH]
    assert np.any((longest > start) & (longest > end))  # a longest length between start and end
