"""Ellipsoid-ellipsoid contacts between bodies (MADYMO ellipsoid-ellipsoid; talus and malleoli,
distal tibia and fibula), and the MuJoCo geoms that show every contact ellipsoid.

::

       first (body 1)              second (body 2)
          .-----.                    .-----.
         (  c1   )  P1 <-- delta --> P2  c2  )     n: common normal from first to second,
          '-----'       n ---->      '-----'       outward at P1, inward at P2

Per contact and step:

1. common normal n, surface points P1, P2 and penetration delta (``ellipsoid_geometry``: Newton
   on the support-function gap, warm-started from the committed normal in ``state``; a failed
   warm start is retried from c2 - c1; if that fails too while the bounding spheres overlap,
   the kernel stops and names the contact);
2. penetration rate = n.(v_1(P1) - v_2(P2)) with the bodies' material-point velocities (exact:
   the gap is stationary in n); > 0 while compressing;
3. normal force F_n >= 0 exactly as for plane contacts (``contact_plane.normal_force``);
4. force point p = P1 + s (P2 - P1): s = 0 on the first surface, 0.5 midway, 1 on the second;
5. friction as the plane family's (``contact_plane.friction_force``), v_t the tangential part of
   v_2(p) - v_1(p), its implicit gain with w = w_1 + w_2 of the two bodies;
6. F_n n + F_t on body 2 and -(F_n n + F_t) on body 1, both at p (equal and opposite, the same
   point: linear and angular momentum are conserved).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from legsim.forces.bodies import apply_point_force, point_velocity
from legsim.forces.compile_options import KERNEL
from legsim.forces.contact import (
    CONTACT_EXPORTS,
    F_PAR,
    F_PAR_SIZE,
    FORCE_POINT,
    INV_INERTIA,
    INV_INERTIA2,
    INV_MASS,
    INV_MASS2,
    OUT_DISSIPATED,
    OUT_ENTRIES,
    OUT_STORED,
    SEMI_AXES,
    SHAPE,
    SHAPE_SIZE,
    STATE_ENTRIES,
    amplification_row,
    body_inverse_masses,
    characteristic_row,
    ellipsoid_pose,
    finish_row,
    friction_force,
    normal_force,
    point_inverse_mass,
    shape_row,
)
from legsim.forces.ellipsoid_geometry import ellipsoid_ellipsoid_common_normal
from legsim.forces.registry import Columns, Family
from legsim.model.contacts import PENETRATION_SPAN

I_PAR = Columns("i_par", ("BODY1", 1, "1", "MuJoCo body of the first ellipsoid"),
                ("BODY2", 1, "1", "of the second"), ("LAW", 1, "1", "law row of the loading"),
                ("AMPLIFICATION", 1, "1", "law row of the damping factor (-1: the linear ramp)"))
SHAPES = Columns("shapes", *(("FIRST_" + n, w, u, m) for n, w, u, m in SHAPE.entries_spec()),
                 *(("SECOND_" + n, w, u, m) for n, w, u, m in SHAPE.entries_spec()))
# the contact family's state, then the warm-start normal
STATE = Columns("state", *STATE_ENTRIES,
                ("NORMAL", 3, "1", "committed common normal (warm start; 0: from c2 - c1)"))
# the shared outputs (the force on the second body), then the solver's
OUT = Columns("out", *OUT_ENTRIES, ("SOLUTION", 9, "1, m", "normal, P1, P2 (world)"),
              ("ITERATIONS", 1, "1", "Newton iterations this step"))
BODY1, BODY2, LAW, AMPLIFICATION = I_PAR.BODY1, I_PAR.BODY2, I_PAR.LAW, I_PAR.AMPLIFICATION
NORMAL = STATE.NORMAL
STATE_SIZE = STATE.size
OUT_SOLUTION, OUT_ITERATIONS, OUT_SIZE = OUT.SOLUTION, OUT.ITERATIONS, OUT.size
WORK_ROWS = 11
#: Newton iterations from a warm start, from a cold start, and the step tolerance [rad]
#: (passed as np.int64: a literal int argument would compile the solver once per value)
MAX_ITER, COLD_MAX_ITER, ANGLE_TOL = 20, 60, 1e-12
#: prefix of the MuJoCo geom of each contact ellipsoid
GEOM_PREFIX = "contact_"


@numba.njit(**KERNEL)
def ellipsoid_contact_forces(dt, xpos, xmat, xipos, cvel, subtree_com, rootid, law_x, law_y,
                             law_n, i_par, f_par, shapes, state, next_state, out, xfrc, work,
                             with_energy=True):
    """Add every ellipsoid pair's loads to ``xfrc`` (nbody, 6) [N, N m about the body COM].

    Parameters
    ----------
    dt : float
        Step [s], for the damping and friction work.
    xpos, xmat, xipos, cvel, subtree_com, rootid : ndarray
        MuJoCo's arrays after ``mj_step1`` (see ``forces.bodies``).
    law_x, law_y, law_n : ndarray
        The law pool (``forces.laws``).
    i_par, f_par, shapes, state, next_state, out, work : ndarray
        The arrays of an :class:`EllipsoidContactTable`.
    with_energy : bool
        Write the stored-energy, hysteresis-loss and dissipated columns (recorded steps); the
        damping and friction work are accumulated always.

    Returns
    -------
    int
        0, or 1 + the row whose common normal did not converge with the bodies this close.
    """
    rot1, rot2 = work[0:3], work[3:6]
    c1, c2, point, v1, v2 = work[6], work[7], work[8], work[9], work[10]
    for r in range(i_par.shape[0]):
        b1, b2 = i_par[r, BODY1], i_par[r, BODY2]
        shape1, shape2 = shapes[r, 0:SHAPE_SIZE], shapes[r, SHAPE_SIZE:2 * SHAPE_SIZE]
        ellipsoid_pose(xpos, xmat, b1, shape1, c1, rot1)
        ellipsoid_pose(xpos, xmat, b2, shape2, c2, rot2)
        a1, a2 = shape1[SEMI_AXES:SEMI_AXES + 3], shape2[SEMI_AXES:SEMI_AXES + 3]
        sol = out[r, OUT_SOLUTION:OUT_SOLUTION + 9]
        delta, iters, ok = ellipsoid_ellipsoid_common_normal(
            c1, rot1, a1, c2, rot2, a2, state[r, NORMAL:NORMAL + 3], sol, np.int64(MAX_ITER),
            ANGLE_TOL)
        if not ok:
            # a zero guess means c2 - c1; in next_state's slot (overwritten below), so that
            # both calls have one signature (one compile)
            cold = next_state[r, NORMAL:NORMAL + 3]
            for i in range(3):
                cold[i] = 0.0
            delta, more, ok = ellipsoid_ellipsoid_common_normal(
                c1, rot1, a1, c2, rot2, a2, cold, sol, np.int64(COLD_MAX_ITER), ANGLE_TOL)
            iters += more
            reach = max(a1[0], a1[1], a1[2]) + max(a2[0], a2[1], a2[2])
            apart = math.sqrt((c2[0] - c1[0]) ** 2 + (c2[1] - c1[1]) ** 2 + (c2[2] - c1[2]) ** 2)
            if not ok and apart < reach:  # bounding spheres overlap: delta is needed
                return r + 1
        n = sol[0:3]
        for i in range(3):
            next_state[r, NORMAL + i] = n[i]
        point_velocity(cvel, subtree_com, rootid, b1, sol[3:6], v1)
        point_velocity(cvel, subtree_com, rootid, b2, sol[6:9], v2)
        rate = 0.0
        for i in range(3):
            rate += n[i] * (v1[i] - v2[i])
        f_n = normal_force(law_x, law_y, law_n, i_par[r, LAW], i_par[r, AMPLIFICATION], f_par,
                           r, delta, rate, dt,
                           state, next_state, out, with_energy)
        s = f_par[r, FORCE_POINT]
        for i in range(3):
            point[i] = sol[3 + i] + s * (sol[6 + i] - sol[3 + i])
        point_velocity(cvel, subtree_com, rootid, b1, point, v1)
        point_velocity(cvel, subtree_com, rootid, b2, point, v2)
        for i in range(3):
            v2[i] -= v1[i]
        w = (point_inverse_mass(xipos, b1, point, f_par[r, INV_MASS], f_par[r, INV_INERTIA])
             + point_inverse_mass(xipos, b2, point, f_par[r, INV_MASS2], f_par[r, INV_INERTIA2]))
        friction_force(f_par, r, f_n, v2, n, dt, w, state, next_state, out, with_energy)
        fx, fy, fz = finish_row(r, f_n, n, point, state, out, with_energy)
        out[r, OUT_ITERATIONS] = iters
        if f_n > 0.0:
            apply_point_force(xipos, xfrc, b2, point, fx, fy, fz)
            apply_point_force(xipos, xfrc, b1, point, -fx, -fy, -fz)
    return 0


class EllipsoidContactTable:
    """Parameter, state and output arrays of all ellipsoid pairs of a built model.

    ``work`` (WORK_ROWS, 3): the kernel's scratch rows.
    """

    OUT_STORED_COLUMN = OUT_STORED
    OUT_DISSIPATED_COLUMN = OUT_DISSIPATED

    def __init__(self, built, pool):
        m = built.model
        self._fill(m.ellipsoid_contacts, m.contact_ellipsoids, built.body_ids,
                   built.frame_origin, pool, built.mj)

    @classmethod
    def from_parts(cls, contacts, ellipsoids, body_ids, frame_origin, pool, mj=None):
        """A table from model objects and a body map, without a built leg (test rigs); ``mj``
        (an MjModel) gives the bodies' masses for the friction's implicit gain."""
        table = cls.__new__(cls)
        table._fill(contacts, ellipsoids, body_ids, frame_origin, pool, mj)
        return table

    def _fill(self, contacts, ellipsoids, body_ids, frame_origin, pool, mj=None):
        rows_i, rows_f, rows_s, self.names = [], [], [], []
        for name, c in contacts.items():
            e1, e2 = ellipsoids[c.first], ellipsoids[c.second]
            law = pool.add(*c.characteristic.loading.table(*PENETRATION_SPAN))
            b1, b2 = body_ids[e1.body], body_ids[e2.body]
            rows_i.append((b1, b2, law, amplification_row(c.characteristic, pool)))
            rows_f.append(characteristic_row(c.characteristic, c.force_point,
                                             (*body_inverse_masses(mj, b1),
                                              *body_inverse_masses(mj, b2))))
            rows_s.append(np.concatenate([shape_row(e1, frame_origin[e1.body]),
                                          shape_row(e2, frame_origin[e2.body])]))
            self.names.append(name)
        count = len(self.names)
        self.i_par = np.array(rows_i, dtype=np.int64).reshape(count, I_PAR.size)
        self.f_par = np.array(rows_f, dtype=float).reshape(count, F_PAR_SIZE)
        self.shapes = np.array(rows_s, dtype=float).reshape(count, 2 * SHAPE_SIZE)
        self.state = np.zeros((count, STATE_SIZE))
        self.next_state = np.zeros_like(self.state)
        self.out = np.zeros((count, OUT_SIZE))
        self.work = np.zeros((WORK_ROWS, 3))

    def commit(self):
        """Accept the trial state of the step just taken."""
        self.state[:] = self.next_state


#: this family in the registry (:mod:`legsim.forces.registry`)
FAMILY = Family(
    name="ellipsoid_contact",
    attribute="ellipsoid_contacts",
    table=EllipsoidContactTable,
    kernel=ellipsoid_contact_forces,
    arguments=("dt", "xpos", "xmat", "xipos", "cvel", "subtree_com", "rootid", "law_x", "law_y",
               "law_n", ".i_par", ".f_par", ".shapes", ".state", ".next_state", ".out", "xfrc",
               ".work", "with_energy"),
    columns=(I_PAR, F_PAR, SHAPES, STATE, OUT),
    exports=CONTACT_EXPORTS,
    failure="ellipsoid contact {element}: the common-normal solve did not converge",
)
