"""The per-step force kernel: every force family in one compiled call.

``ForceSystem`` owns the parameter, state and output arrays of each family (built once from a
:class:`~legsim.engine.build.BuiltModel`) and the one compiled function that evaluates them all
between ``mj_step1`` and ``mj_step2``.

The force-element contract, shared by every family (restraints now; belts, plane contacts and
ellipsoid contacts implement the same):

1. Parameters are plain arrays built once; no Python runs per element per step.
2. A family reads the engine's arrays and its committed ``state``, and writes its loads into
   ``qfrc`` (joint-space, for torques internal to a joint) or ``xfrc`` (world-frame body wrenches
   about the body's centre of mass, for everything that acts on a body).
3. Internal states (hysteresis peaks, Maxwell elongations, dissipated energy) are written to
   ``next_state`` as a trial; the engine calls ``commit()`` once the step is accepted.
4. Each element writes its channels into its row of ``out`` (force, stored and dissipated energy
   included), so results never need a second evaluation.
5. The kernel returns 0, or a code naming the element that cannot go on (``describe_status``).
"""

from __future__ import annotations

import numba
import numpy as np

from legsim.forces.laws import LawPool
from legsim.forces.restraint import RestraintTable, restraint_forces

#: status codes are family * STATUS_STRIDE + 1 + row
STATUS_STRIDE = 1_000_000
FAMILY_RESTRAINT = 1


@numba.njit(cache=True)
def evaluate_forces(dt, with_energy, qpos, qvel, law_x, law_y, law_n,
                    r_i, r_f, r_state, r_next, r_out, qfrc, xfrc):
    """Zero the applied loads and add every family's; returns a status code (0 = fine).

    Energy outputs are computed only when ``with_energy`` (on recorded steps).
    """
    qfrc[:] = 0.0
    xfrc[:, :] = 0.0
    status = restraint_forces(dt, qpos, qvel, law_x, law_y, law_n, r_i, r_f, r_state, r_next,
                              r_out, qfrc, with_energy)
    if status != 0:
        return FAMILY_RESTRAINT * STATUS_STRIDE + status
    return 0


class ForceSystem:
    """All force elements of a built model, ready for the step loop."""

    def __init__(self, built):
        self.pool = LawPool()
        self.restraints = RestraintTable(built, self.pool)
        self.law_x, self.law_y, self.law_n = self.pool.arrays()

    def families(self):
        """(name, table) of each family, in kernel order."""
        return [("restraint", self.restraints)]

    def evaluate(self, data, dt: float, with_energy: bool = True) -> int:
        """Write all loads into ``data.qfrc_applied`` and ``data.xfrc_applied``."""
        r = self.restraints
        return evaluate_forces(dt, with_energy, data.qpos, data.qvel, self.law_x, self.law_y,
                               self.law_n, r.i_par, r.f_par, r.state, r.next_state, r.out,
                               data.qfrc_applied, data.xfrc_applied)

    def commit(self):
        """Accept the trial states of every family."""
        for _, table in self.families():
            table.commit()

    def describe_status(self, status: int) -> str:
        """The element a non-zero status code names."""
        family, row = divmod(status, STATUS_STRIDE)
        table = dict(self.families())[{FAMILY_RESTRAINT: "restraint"}[family]]
        name = table.names[row - 1]
        if family == FAMILY_RESTRAINT:
            return (f"Cardan restraint {name} passed its singularity guard "
                    "(second Cardan angle beyond +-85 deg)")
        return name

    def stored_energy(self) -> float:
        """Elastic energy stored in every element [J]."""
        return float(sum(np.sum(t.out[:, t.OUT_STORED_COLUMN]) for _, t in self.families()))

    def dissipated_energy(self) -> float:
        """Energy dissipated so far by every element [J]."""
        return float(sum(np.sum(t.out[:, t.OUT_DISSIPATED_COLUMN]) for _, t in self.families()))
