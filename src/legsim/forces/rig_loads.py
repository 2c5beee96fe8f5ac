"""Rig loads on the leg: the preload harness and the bracing pull (external forces).

Each row acts at a body-fixed point along a fixed world direction d::

    CONSTANT   F = F0 d                            (bracing; the harness while its mass hangs)
    TETHER     F = max(0, F0 + k (p_lock - p) . d) d  (the harness once its mass is locked: a
                                                    tension-only strap of stiffness k that holds
                                                    the preload and pulls harder when the point
                                                    is pushed back against d)

F0 is changed by the scenario between steps (the harness ramps in). These are external loads: their
work on the leg, integral of F . v dt, is accumulated on accepted steps for the energy balance.
"""

from __future__ import annotations

import numba
import numpy as np

from legsim.forces.bodies import apply_point_force, point_velocity, point_world
from legsim.forces.compile_options import KERNEL
from legsim.forces.registry import Columns, Family

CONSTANT, TETHER = 0, 1
I_PAR = Columns("i_par", ("BODY", 1, "1", "MuJoCo body id"), ("MODE", 1, "1", "CONSTANT or TETHER"))
F_PAR = Columns("f_par", ("POINT", 3, "m", "point of application, body frame"),
                ("DIRECTION", 3, "1", "unit direction d, world"),
                ("MAGNITUDE", 1, "N", "F0, set by the scenario between steps"),
                ("STIFFNESS", 1, "N/m", "k of the tether"),
                ("LOCK", 3, "m", "lock point of the tether, world"))
STATE = Columns("state", ("WORK", 1, "J", "work done on the leg so far"))
OUT = Columns("out", ("FORCE", 1, "N", "magnitude, >= 0"), ("POWER", 1, "W", "F . v"),
              ("WORK", 1, "J", "work done on the leg so far (committed)"),
              ("STORED", 1, "J", "0: an external load"), ("DISSIPATED", 1, "J", "0"))
BODY, MODE = I_PAR.BODY, I_PAR.MODE
POINT, DIRECTION, MAGNITUDE, STIFFNESS, LOCK = (F_PAR.POINT, F_PAR.DIRECTION, F_PAR.MAGNITUDE,
                                                F_PAR.STIFFNESS, F_PAR.LOCK)
F_PAR_SIZE = F_PAR.size
WORK = STATE.WORK
STATE_SIZE = STATE.size
OUT_FORCE, OUT_POWER, OUT_WORK, OUT_STORED, OUT_DISSIPATED = (OUT.FORCE, OUT.POWER, OUT.WORK,
                                                              OUT.STORED, OUT.DISSIPATED)
OUT_SIZE = OUT.size


@numba.njit(**KERNEL)
def rig_forces(dt, xpos, xmat, xipos, cvel, subtree_com, rootid, i_par, f_par, state, next_state,
               out, xfrc, work):
    """Add every rig load to ``xfrc``; returns 0. ``work`` (2, 3): scratch (the load's point
    and its velocity, world)."""
    p, v = work[0], work[1]
    for r in range(i_par.shape[0]):
        b = i_par[r, BODY]
        point_world(xpos, xmat, b, f_par[r, POINT:POINT + 3], p)
        d0, d1, d2 = f_par[r, DIRECTION], f_par[r, DIRECTION + 1], f_par[r, DIRECTION + 2]
        force = f_par[r, MAGNITUDE]
        if i_par[r, MODE] == TETHER:
            pull_back = ((f_par[r, LOCK] - p[0]) * d0 + (f_par[r, LOCK + 1] - p[1]) * d1
                         + (f_par[r, LOCK + 2] - p[2]) * d2)
            force = max(0.0, force + f_par[r, STIFFNESS] * pull_back)
        apply_point_force(xipos, xfrc, b, p, force * d0, force * d1, force * d2)
        point_velocity(cvel, subtree_com, rootid, b, p, v)
        power = force * (v[0] * d0 + v[1] * d1 + v[2] * d2)
        next_state[r, WORK] = state[r, WORK] + power * dt
        out[r, OUT_FORCE] = force
        out[r, OUT_POWER] = power
        out[r, OUT_WORK] = state[r, WORK]
    return 0


class RigLoadTable:
    """The harness and bracing rows; the scenario sets their magnitudes and modes."""

    OUT_STORED_COLUMN = OUT_STORED      # external loads store and dissipate nothing
    OUT_DISSIPATED_COLUMN = OUT_DISSIPATED

    def __init__(self, loads=()):
        """``loads``: (name, body id, point in the body frame, world direction) per row."""
        self.names = [name for name, *_ in loads]
        self.i_par = np.zeros((len(loads), I_PAR.size), dtype=np.int64)
        self.f_par = np.zeros((len(loads), F_PAR_SIZE))
        for r, (_, body, point, direction) in enumerate(loads):
            d = np.asarray(direction, dtype=float)
            self.i_par[r] = (body, CONSTANT)
            self.f_par[r, POINT:POINT + 3] = point
            self.f_par[r, DIRECTION:DIRECTION + 3] = d / np.linalg.norm(d)
        self.state = np.zeros((len(loads), STATE_SIZE))
        self.next_state = np.zeros_like(self.state)
        self.out = np.zeros((len(loads), OUT_SIZE))
        self.work = np.zeros((2, 3))  # the kernel's scratch

    def row(self, name: str) -> int:
        return self.names.index(name)

    def set_direction(self, name: str, direction) -> None:
        """World direction of a row's pull (normalised here)."""
        d = np.asarray(direction, dtype=float)
        self.f_par[self.row(name), DIRECTION:DIRECTION + 3] = d / np.linalg.norm(d)

    def point_world(self, name: str, xpos, xmat) -> np.ndarray:
        """World position [m] of a row's point, from MuJoCo's body poses."""
        r = self.row(name)
        b = self.i_par[r, BODY]
        return xpos[b] + xmat[b].reshape(3, 3) @ self.f_par[r, POINT:POINT + 3]

    def set_force(self, name: str, force: float) -> None:
        """Constant magnitude F0 [N] of a row."""
        self.f_par[self.row(name), MAGNITUDE] = force

    def lock(self, name: str, point_world_now, stiffness: float) -> None:
        """Turn a row into a tether holding its current force at ``point_world_now``."""
        r = self.row(name)
        self.i_par[r, MODE] = TETHER
        self.f_par[r, STIFFNESS] = stiffness
        self.f_par[r, LOCK:LOCK + 3] = point_world_now

    def work(self) -> float:
        """Work done on the leg by all rig loads so far [J]."""
        return float(np.sum(self.state[:, WORK]))

    def commit(self):
        self.state[:] = self.next_state


#: this family in the registry (:mod:`legsim.forces.registry`)
_RIG = "rig load {name}"
#: the raw channels of each rig load (registry: ``Export``)
EXPORTS = (
    OUT.export("rig_{name}_N", "FORCE", "N", "rig load magnitude", _RIG, sign="magnitude, >= 0"),
    OUT.export("rig_{name}_work_J", "WORK", "J", "work done on the leg by this rig load so far",
               _RIG, sign="+ work done on the leg"),
)

FAMILY = Family(
    name="rig",
    attribute="rig",
    table=RigLoadTable,
    kernel=rig_forces,
    arguments=("dt", "xpos", "xmat", "xipos", "cvel", "subtree_com", "rootid", ".i_par", ".f_par",
               ".state", ".next_state", ".out", "xfrc", ".work"),
    columns=(I_PAR, F_PAR, STATE, OUT),
    exports=EXPORTS,
    failure="rig load {element} cannot go on",
    build=lambda built, pool, options: RigLoadTable(options.get("rig_loads", ())),
)
