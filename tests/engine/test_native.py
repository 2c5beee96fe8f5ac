"""The compiled loop's links to libmujoco and numba: MuJoCo's step functions called from compiled
code, borrowed arrays, the option flags located in the mjModel struct, the mjData clock."""

from __future__ import annotations

import ctypes

import mujoco
import numba
import numpy as np

from legsim.engine.native import (as_pointer, borrowed, data_time_offset, int32_at, mj_step1,
                                  mj_step2, option_flags)

PENDULUM = """
<mujoco>
  <option timestep="1e-3"/>
  <worldbody>
    <body pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1"/>
    </body>
  </worldbody>
  <sensor><jointpos joint="hinge"/></sensor>
</mujoco>
"""


@numba.njit(cache=True)
def _steps(model, data, n):
    m, d = as_pointer(model), as_pointer(data)
    for _ in range(n):
        mj_step1(m, d)
        mj_step2(m, d)


@numba.njit(cache=True)
def _scale_all(arrays, factor):
    a, b = borrowed(arrays)
    c = borrowed(a)
    for i in range(a.shape[0]):
        c[i] *= factor
    for i in range(b.shape[0]):
        for j in range(b.shape[1]):
            b[i, j] *= factor
    return a.shape[0] + b.size


@numba.njit(cache=True)
def _read_int32(address):
    return numba.carray(int32_at(address), (1,))[0]


def _pendulum():
    m = mujoco.MjModel.from_xml_string(PENDULUM)
    d = mujoco.MjData(m)
    d.qpos[0] = 0.7
    return m, d


def test_compiled_steps_are_mujocos_own():
    """200 steps of a pendulum from compiled code land where the bindings' steps land, bit for
    bit, and the pendulum has swung (the angle changed by more than 0.1 rad)."""
    m, d_bindings = _pendulum()
    _, d_compiled = _pendulum()
    for _ in range(200):
        mujoco.mj_step1(m, d_bindings)
        mujoco.mj_step2(m, d_bindings)
    _steps(m._address, d_compiled._address, 200)
    assert d_compiled.time == d_bindings.time
    np.testing.assert_array_equal(d_compiled.qpos, d_bindings.qpos)
    np.testing.assert_array_equal(d_compiled.qvel, d_bindings.qvel)
    assert abs(d_compiled.qpos[0] - 0.7) > 0.1


def test_borrowed_arrays_write_through_to_the_originals():
    a, b = np.arange(4.0), np.ones((2, 3))
    assert _scale_all((a, b), 2.0) == 10
    np.testing.assert_array_equal(a, [0.0, 2.0, 4.0, 6.0])
    np.testing.assert_array_equal(b, np.full((2, 3), 2.0))


def test_option_flags_point_at_the_model_options():
    m, _ = _pendulum()
    disable, enable = option_flags(m)
    assert disable >= 0 and enable >= 0 and disable != enable
    m.opt.disableflags = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    m.opt.enableflags = int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    assert _read_int32(m._address + disable) == m.opt.disableflags
    assert _read_int32(m._address + enable) == m.opt.enableflags


def test_kernel_argument_positions_and_compiled_commit(skeleton):
    """``ARG_*`` and ``argument(name)`` name the arrays ``ForceSystem.arguments`` holds there, and
    ``commit_states``, reading the arrays from the packed block (``ForceSystem.packed``),
    leaves every family's state equal to its trial state, as ``ForceSystem.commit`` does."""
    from legsim.engine.build import build
    from legsim.engine.step import Engine
    from legsim.forces import kernel

    engine = Engine(build(skeleton))
    forces, d = engine.forces, engine.data
    args = forces.arguments(d)
    assert len(args) == len(kernel.KERNEL_ARGUMENTS)
    for position, array in ((kernel.ARG_QPOS, d.qpos), (kernel.ARG_QVEL, d.qvel),
                            (kernel.ARG_XPOS, d.xpos)):
        assert args[position].ctypes.data == array.ctypes.data
    assert args[kernel.ARG_PLATE] is forces.plane_contacts.plate
    assert args[kernel.ARG_RIG_F] is forces.rig.f_par
    trios = [tuple(kernel.argument(f"{name}.{a}") for a in ("state", "next_state", "out"))
             for name in kernel.FAMILIES]
    assert len(trios) == 5
    rng = np.random.default_rng(5)
    for (state, trial, out), (_, table) in zip(trios, forces.families()):
        assert args[state] is table.state and args[trial] is table.next_state
        assert args[out] is table.out
        table.next_state[:] = rng.normal(size=table.next_state.shape)
    assert forces.restraints.state.size > 0  # the skeleton has restraints to commit
    block, arguments, _ = forces.packed(d)
    kernel.commit_states(block, arguments)
    for _, table in forces.families():
        np.testing.assert_array_equal(table.state, table.next_state)


def test_data_time_offset_is_the_clock():
    """The offset found reads what the bindings write as d.time, and follows a step."""
    m = mujoco.MjModel.from_xml_string(PENDULUM)
    d = mujoco.MjData(m)
    offset = data_time_offset(d)
    assert offset >= 0

    def clock():
        return np.frombuffer(ctypes.string_at(d._address + offset, 8), dtype=np.float64)[0]

    d.time = 0.125
    assert clock() == 0.125
    mujoco.mj_step(m, d)
    assert clock() == d.time == 0.125 + m.opt.timestep
