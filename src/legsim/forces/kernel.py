"""The per-step force kernel: every force family in one compiled call.

``ForceSystem`` owns the parameter, state and output arrays of each family (built once from a
:class:`~legsim.engine.build.BuiltModel`) and the one compiled function that evaluates them all
between ``mj_step1`` and ``mj_step2``.

The compiled step loop (:mod:`legsim.engine.loop`) calls ``evaluate_forces`` with the tuple of
``ForceSystem.arguments`` (its layout is ``KERNEL_ARGUMENTS``) and picks arrays out of it by the
``ARG_*`` positions.

The force-element contract, shared by every family (joint restraints, belts, plane contacts,
ellipsoid contacts, rig loads):

1. Parameters are plain arrays built once; no Python runs per element per step.
2. A family reads the engine's arrays and its committed ``state``, and writes its loads into
   ``qfrc`` (joint-space, for torques internal to a joint) or ``xfrc`` (world-frame body wrenches
   about the body's centre of mass, for everything that acts on a body, so that the bracket load
   cells read right).
3. Internal states (hysteresis peaks, Maxwell elongations, warm starts, dissipated energy) are
   written to ``next_state`` as a trial; once the step is accepted (after ``mj_step2``) the
   engine copies ``next_state`` into ``state``: ``commit()`` in the plain loop,
   ``commit_states`` in the compiled one, so a table's commit must be nothing but that copy.
4. Each element writes its channels into its row of ``out`` (force, stored and dissipated energy
   included), so results never need a second evaluation; energies may be skipped on steps that are
   not recorded (``with_energy``).
5. The kernel returns 0, or a code naming the element that cannot go on (``describe_status``).
"""

from __future__ import annotations

import copy

import numba
import numpy as np

from legsim.forces import belt as blt
from legsim.forces.belt import BeltTable, belt_forces
from legsim.forces.contact_ellipsoid import EllipsoidContactTable, ellipsoid_contact_forces
from legsim.forces.contact_plane import PlaneContactTable, plane_contact_forces
from legsim.forces.laws import LawPool
from legsim.forces.restraint import RestraintTable, restraint_forces
from legsim.forces.rig_loads import RigLoadTable, rig_forces

#: status codes are family * STATUS_STRIDE + 1 + row
STATUS_STRIDE = 1_000_000
FAMILIES = ("restraint", "belt", "plane_contact", "ellipsoid_contact", "rig")
FAMILY_RESTRAINT, FAMILY_BELT, FAMILY_PLANE, FAMILY_PAIR, FAMILY_RIG = 1, 2, 3, 4, 5

#: the kernel's array arguments after (time, dt, with_energy), as ``ForceSystem.arguments``
#: returns them; compiled callers pick arrays out of that tuple by these positions
KERNEL_ARGUMENTS = (
    "qpos", "qvel", "xpos", "xmat", "xipos", "cvel", "subtree_com", "rootid",
    "law_x", "law_y", "law_n",
    "r_i", "r_f", "r_state", "r_next", "r_out",
    "b_i", "b_f", "b_points", "b_state", "b_next", "b_out",
    "plate", "p_i", "p_f", "p_shapes", "p_state", "p_next", "p_out", "p_work",
    "e_i", "e_f", "e_shapes", "e_state", "e_next", "e_out", "e_work",
    "g_i", "g_f", "g_state", "g_next", "g_out",
    "qfrc", "xfrc")
_POSITION = {name: i for i, name in enumerate(KERNEL_ARGUMENTS)}
ARG_QPOS, ARG_QVEL, ARG_XPOS = _POSITION["qpos"], _POSITION["qvel"], _POSITION["xpos"]
ARG_PLATE, ARG_RIG_F = _POSITION["plate"], _POSITION["g_f"]
# each family's state, trial state and outputs, in FAMILIES order
ARG_R_STATE, ARG_R_NEXT, ARG_R_OUT = _POSITION["r_state"], _POSITION["r_next"], _POSITION["r_out"]
ARG_B_STATE, ARG_B_NEXT, ARG_B_OUT = _POSITION["b_state"], _POSITION["b_next"], _POSITION["b_out"]
ARG_P_STATE, ARG_P_NEXT, ARG_P_OUT = _POSITION["p_state"], _POSITION["p_next"], _POSITION["p_out"]
ARG_E_STATE, ARG_E_NEXT, ARG_E_OUT = _POSITION["e_state"], _POSITION["e_next"], _POSITION["e_out"]
ARG_G_STATE, ARG_G_NEXT, ARG_G_OUT = _POSITION["g_state"], _POSITION["g_next"], _POSITION["g_out"]


@numba.njit(cache=True)
def evaluate_forces(time, dt, with_energy, qpos, qvel, xpos, xmat, xipos, cvel, subtree_com,
                    rootid, law_x, law_y, law_n,
                    r_i, r_f, r_state, r_next, r_out,
                    b_i, b_f, b_points, b_state, b_next, b_out,
                    plate, p_i, p_f, p_shapes, p_state, p_next, p_out, p_work,
                    e_i, e_f, e_shapes, e_state, e_next, e_out, e_work,
                    g_i, g_f, g_state, g_next, g_out,
                    qfrc, xfrc):
    """Zero the applied loads and add every family's; returns a status code (0 = fine)."""
    qfrc[:] = 0.0
    xfrc[:, :] = 0.0
    status = restraint_forces(dt, qpos, qvel, law_x, law_y, law_n, r_i, r_f, r_state, r_next,
                              r_out, qfrc, with_energy)
    if status != 0:
        return FAMILY_RESTRAINT * STATUS_STRIDE + status
    status = belt_forces(time, dt, xpos, xmat, xipos, cvel, subtree_com, rootid, law_x, law_y,
                         law_n, b_i, b_f, b_points, b_state, b_next, b_out, xfrc, with_energy)
    if status != 0:
        return FAMILY_BELT * STATUS_STRIDE + status
    status = plane_contact_forces(dt, xpos, xmat, xipos, cvel, subtree_com, rootid, law_x, law_y,
                                  law_n, plate, p_i, p_f, p_shapes, p_state, p_next, p_out, xfrc,
                                  p_work)
    if status != 0:
        return FAMILY_PLANE * STATUS_STRIDE + status
    status = ellipsoid_contact_forces(dt, xpos, xmat, xipos, cvel, subtree_com, rootid, law_x,
                                      law_y, law_n, e_i, e_f, e_shapes, e_state, e_next, e_out,
                                      xfrc, e_work)
    if status != 0:
        return FAMILY_PAIR * STATUS_STRIDE + status
    rig_forces(dt, xpos, xmat, xipos, cvel, subtree_com, rootid, g_i, g_f, g_state, g_next, g_out,
               xfrc)
    return 0


@numba.njit(cache=True, inline="always")
def _accept(state, next_state):
    for r in range(state.shape[0]):
        for c in range(state.shape[1]):
            state[r, c] = next_state[r, c]


@numba.njit(cache=True)
def commit_states(args):
    """Accept the trial states of every family (compiled ``ForceSystem.commit``); ``args`` is
    the tuple of :meth:`ForceSystem.arguments`."""
    _accept(args[ARG_R_STATE], args[ARG_R_NEXT])
    _accept(args[ARG_B_STATE], args[ARG_B_NEXT])
    _accept(args[ARG_P_STATE], args[ARG_P_NEXT])
    _accept(args[ARG_E_STATE], args[ARG_E_NEXT])
    _accept(args[ARG_G_STATE], args[ARG_G_NEXT])


class ForceSystem:
    """All force elements of a built model, ready for the step loop."""

    def __init__(self, built, rig_loads=()):
        self.pool = LawPool()
        self.restraints = RestraintTable(built, self.pool)
        self.belts = BeltTable(built, self.pool)
        self.plane_contacts = PlaneContactTable(built, self.pool)
        self.ellipsoid_contacts = EllipsoidContactTable(built, self.pool)
        self.rig = RigLoadTable(rig_loads)
        self.law_x, self.law_y, self.law_n = self.pool.arrays()
        self._rootid = np.ascontiguousarray(built.mj.body_rootid, dtype=np.int64)
        self._args = None

    def __deepcopy__(self, memo):
        # the bound argument list views one MjData's buffers: a copy binds to its own data
        new = self.__class__.__new__(self.__class__)
        memo[id(self)] = new
        for key, value in self.__dict__.items():
            setattr(new, key, None if key in ("_args", "_data") else copy.deepcopy(value, memo))
        return new

    def families(self):
        """(name, table) of each family, in kernel order."""
        return list(zip(FAMILIES, (self.restraints, self.belts, self.plane_contacts,
                                   self.ellipsoid_contacts, self.rig)))

    def arguments(self, data) -> tuple:
        """The kernel's array arguments (``KERNEL_ARGUMENTS``) for one MjData."""
        if self._args is None or self._data is not data:
            self.bind(data)
        return self._args

    def bind(self, data):
        """Fix the argument list for one MjData (its arrays keep their addresses)."""
        r, b, p, e, g = (t for _, t in self.families())
        self._args = (data.qpos, data.qvel, data.xpos, data.xmat, data.xipos, data.cvel,
                      data.subtree_com, self._rootid, self.law_x, self.law_y, self.law_n,
                      r.i_par, r.f_par, r.state, r.next_state, r.out,
                      b.i_par, b.f_par, b.points, b.state, b.next_state, b.out,
                      p.plate, p.i_par, p.f_par, p.shapes, p.state, p.next_state, p.out, p.work,
                      e.i_par, e.f_par, e.shapes, e.state, e.next_state, e.out, e.work,
                      g.i_par, g.f_par, g.state, g.next_state, g.out,
                      data.qfrc_applied, data.xfrc_applied)
        assert len(self._args) == len(KERNEL_ARGUMENTS)
        self._data = data

    def evaluate(self, data, dt: float, with_energy: bool = True) -> int:
        """Write all loads into ``data.qfrc_applied`` and ``data.xfrc_applied``."""
        if self._args is None or self._data is not data:
            self.bind(data)
        return evaluate_forces(data.time, dt, with_energy, *self._args)

    def relax_maxwell(self, data, dt: float) -> None:
        """Start every Maxwell element relaxed at the current pose (a leg long at rest): its
        damper takes up the present elongation beyond the branch's slack."""
        self.evaluate(data, dt, with_energy=False)
        elongation = np.maximum(self.belts.out[:, blt.OUT_LENGTH]
                                - self.belts.f_par[:, blt.MAXWELL_SLACK], 0.0)
        self.belts.state[:, blt.E_D] = elongation
        self.belts.next_state[:, blt.E_D] = elongation

    def commit(self):
        """Accept the trial states of every family."""
        for _, table in self.families():
            table.commit()

    def describe_status(self, status: int) -> str:
        """The element a non-zero status code names."""
        family, row = divmod(status, STATUS_STRIDE)
        name, table = self.families()[family - 1]
        element = table.names[row - 1]
        if family == FAMILY_RESTRAINT:
            return (f"Cardan restraint {element} passed its singularity guard "
                    "(second Cardan angle beyond +-85 deg)")
        if family == FAMILY_PAIR:
            return f"ellipsoid contact {element}: the common-normal solve did not converge"
        if family == FAMILY_BELT:
            return f"belt {element}: a path segment has zero length"
        if family == FAMILY_PLANE:
            return (f"plane contact {element}: the ellipsoid's centre passed through the "
                    "footplate (penetration beyond its semi-axis)")
        return f"{name} {element} cannot go on"
