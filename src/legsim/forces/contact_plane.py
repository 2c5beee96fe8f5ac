"""Plane contacts: an ellipsoid on a body against the moving footplate (MADYMO plane-ellipsoid).

The footplate is a prescribed plane, not a MuJoCo body: ``plate`` (9,) holds a point on it, its
unit normal n (pointing to the free side, toward the foot) and its velocity (world)::

            .-----.    ellipsoid (centre c, axes R, semi-axes a) on body b
           (   c   )
            '--x--'    x  deepest point, x = c - R diag(a)^2 R^T n / h(n)
    ==========o========  footplate; o = x + delta n, the force point "surface"
              | n       delta = h(n) - n.(c - p0) > 0 when penetrating

Per contact and step:

1. penetration delta and deepest point x (``ellipsoid_geometry``);
2. penetration rate = -n.(v_b(x) - v_plate), v_b(x) the body's velocity at x (exact: the support
   point is stationary, so only the material point's motion counts); > 0 while compressing;
3. elastic force F_el: the loading law under hysteresis model 1 (trial peak in ``next_state``);
4. normal force F_n = max(0, F_el + c ramp(delta) rate), ramp = min(delta / damping_ramp, 1);
5. force point p = x + s delta n, s = 0 (deepest), 0.5 (midway) or 1 (surface, on the plate);
6. friction F_t = -k_t s - mu F_n v_t / max(|v_t|, v_s*), |F_t| <= mu F_n, v_t the tangential
   part of v_b(p) - v_plate, s the stick displacement, v_s* = v_s + mu F_n dt w the slip
   velocity of the law taken implicitly (see ``friction_force``: stable at any normal force);
7. load F_n n + F_t on body b at p (``xfrc``); the plate carries -(F_n n + F_t) (output only).

Bottoming: past the pad's ``tissue_thickness`` t_b the bone meets the plate through it, an elastic
spring ``bone_stiffness`` k_b in parallel, F_el += k_b (delta - t_b) (see ``normal_force``).

Energies: stored = the hysteresis closed form (F^2 / 2s, or the loading integral when elastic);
plus the bone spring k_b (delta - t_b)^2 / 2 and the stick spring k_t |s|^2 / 2; dissipated =
hysteresis closed form + the damping work (F_n - F_el) rate dt + the friction work -F_t.v_t dt less
what the stick spring stored, both accumulated in ``state`` on accepted steps.
The helpers (pose, normal force, friction, parameter rows) are shared with
``contact_ellipsoid`` in :mod:`legsim.forces.contact`.
"""

from __future__ import annotations

import numba
import numpy as np

from legsim.forces.bodies import apply_point_force, point_velocity
from legsim.forces.compile_options import KERNEL
from legsim.forces.contact import (  # noqa: F401 (the shared contact names, re-exported)
    AXES,
    BONE_STIFFNESS,
    CENTRE,
    CONTACT_EXPORTS,
    DAMPED,
    DAMPING,
    DAMPING_RAMP,
    ELASTIC_LIMIT,
    F_PAR,
    F_PAR_SIZE,
    FORCE_POINT,
    FRICTION,
    FRICTION_STIFFNESS,
    FRICTION_VELOCITY,
    INV_INERTIA,
    INV_INERTIA2,
    INV_MASS,
    INV_MASS2,
    OUT_COMMON,
    OUT_DAMPING,
    OUT_DAMPING_LOST,
    OUT_DIRECTION,
    OUT_DISSIPATED,
    OUT_ELASTIC,
    OUT_ENTRIES,
    OUT_FRICTION,
    OUT_FRICTION_LOST,
    OUT_FRICTION_VEC,
    OUT_HYSTERESIS_LOST,
    OUT_NORMAL,
    OUT_PENETRATION,
    OUT_POINT,
    OUT_RATE,
    OUT_RESULTANT,
    OUT_SLIP,
    OUT_STORED,
    PEAK_F,
    PEAK_X,
    RUBBED,
    SEMI_AXES,
    SHAPE,
    SHAPE_SIZE,
    SLOPE,
    STATE_ENTRIES,
    STATE_SIZE,
    STICK,
    TISSUE_THICKNESS,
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
from legsim.forces.ellipsoid_geometry import ellipsoid_plane_penetration
from legsim.forces.registry import Columns, Family
from legsim.model.contacts import PENETRATION_SPAN

I_PAR = Columns("i_par", ("BODY", 1, "1", "MuJoCo body id"),
                ("LAW", 1, "1", "law row of the loading"),
                ("AMPLIFICATION", 1, "1", "law row of the damping factor (-1: the linear ramp)"))
SHAPES = Columns("shapes", *SHAPE.entries_spec())
STATE = Columns("state", *STATE_ENTRIES)
OUT = Columns("out", *OUT_ENTRIES, ("PLATE", 3, "N", "load of the foot on the plate, world"),
              ("DEEPEST", 3, "m", "deepest point, world"))
BODY, LAW, AMPLIFICATION = I_PAR.BODY, I_PAR.LAW, I_PAR.AMPLIFICATION
OUT_PLATE, OUT_DEEPEST = OUT.PLATE, OUT.DEEPEST
OUT_SIZE = OUT.size
WORK_ROWS = 6


@numba.njit(**KERNEL)
def plane_contact_forces(dt, xpos, xmat, xipos, cvel, subtree_com, rootid, law_x, law_y, law_n,
                         plate, i_par, f_par, shapes, state, next_state, out, xfrc, work,
                         with_energy=True):
    """Add every plane contact's load to ``xfrc`` (nbody, 6) [N, N m about the body COM].

    Parameters
    ----------
    dt : float
        Step [s], for the damping and friction work.
    xpos, xmat, xipos, cvel, subtree_com, rootid : ndarray
        MuJoCo's arrays after ``mj_step1`` (see ``forces.bodies``).
    law_x, law_y, law_n : ndarray
        The law pool (``forces.laws``).
    plate : ndarray, shape (9,)
        Point on the plate [m], unit normal toward the foot, plate velocity [m/s] (world).
    i_par, f_par, shapes, state, next_state, out, work : ndarray
        The arrays of a :class:`PlaneContactTable`.
    with_energy : bool
        Write the stored-energy, hysteresis-loss and dissipated columns (recorded steps); the
        damping and friction work are accumulated always.

    Returns
    -------
    int
        0, or 1 + the row of an ellipsoid whose centre has passed through the plate.
    """
    n = plate[3:6]
    rot = work[0:3]
    centre, point, vel = work[3], work[4], work[5]
    for r in range(i_par.shape[0]):
        b = i_par[r, BODY]
        shape = shapes[r]
        ellipsoid_pose(xpos, xmat, b, shape, centre, rot)
        deepest = out[r, OUT_DEEPEST:OUT_DEEPEST + 3]
        delta = ellipsoid_plane_penetration(centre, rot, shape[SEMI_AXES:SEMI_AXES + 3],
                                            plate[0:3], n, deepest)
        height = 0.0
        for i in range(3):
            height += n[i] * (centre[i] - plate[i])
        if height <= 0.0:
            return r + 1
        point_velocity(cvel, subtree_com, rootid, b, deepest, vel)
        rate = 0.0
        for i in range(3):
            rate -= n[i] * (vel[i] - plate[6 + i])
        f_n = normal_force(law_x, law_y, law_n, i_par[r, LAW], i_par[r, AMPLIFICATION], f_par,
                           r, delta, rate, dt,
                           state, next_state, out, with_energy)
        s = f_par[r, FORCE_POINT]
        for i in range(3):
            point[i] = deepest[i] + s * delta * n[i]
        point_velocity(cvel, subtree_com, rootid, b, point, vel)
        for i in range(3):
            vel[i] -= plate[6 + i]
        w = point_inverse_mass(xipos, b, point, f_par[r, INV_MASS], f_par[r, INV_INERTIA])
        friction_force(f_par, r, f_n, vel, n, dt, w, state, next_state, out, with_energy)
        fx, fy, fz = finish_row(r, f_n, n, point, state, out, with_energy)
        out[r, OUT_PLATE], out[r, OUT_PLATE + 1], out[r, OUT_PLATE + 2] = -fx, -fy, -fz
        if f_n > 0.0:
            apply_point_force(xipos, xfrc, b, point, fx, fy, fz)
    return 0


class PlaneContactTable:
    """Parameter, state and output arrays of all plane contacts of a built model.

    ``plate`` (9,): point, unit normal toward the foot, velocity (set with :meth:`set_plate`);
    ``work`` (WORK_ROWS, 3): the kernel's scratch rows.
    """

    OUT_STORED_COLUMN = OUT_STORED
    OUT_DISSIPATED_COLUMN = OUT_DISSIPATED

    def __init__(self, built, pool):
        m = built.model
        self._fill(m.plane_contacts, m.contact_ellipsoids, built.body_ids, built.frame_origin,
                   pool, built.mj)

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
            e = ellipsoids[c.ellipsoid]
            law = pool.add(*c.characteristic.loading.table(*PENETRATION_SPAN))
            b = body_ids[e.body]
            rows_i.append((b, law, amplification_row(c.characteristic, pool)))
            rows_f.append(characteristic_row(c.characteristic, c.force_point,
                                             (*body_inverse_masses(mj, b), 0.0, 0.0)))
            rows_s.append(shape_row(e, frame_origin[e.body]))
            self.names.append(name)
        count = len(self.names)
        self.i_par = np.array(rows_i, dtype=np.int64).reshape(count, I_PAR.size)
        self.f_par = np.array(rows_f, dtype=float).reshape(count, F_PAR_SIZE)
        self.shapes = np.array(rows_s, dtype=float).reshape(count, SHAPE_SIZE)
        self.state = np.zeros((count, STATE_SIZE))
        self.next_state = np.zeros_like(self.state)
        self.out = np.zeros((count, OUT_SIZE))
        self.work = np.zeros((WORK_ROWS, 3))
        self.plate = np.zeros(9)
        self.plate[2], self.plate[5] = -1.0e3, 1.0  # no footplate: a plane far below the leg

    def set_plate(self, point, normal, velocity=(0.0, 0.0, 0.0)):
        """Place the footplate: a point [m], its normal toward the foot (normalised here) and
        its velocity [m/s], all in world."""
        normal = np.asarray(normal, dtype=float)
        self.plate[0:3] = point
        self.plate[3:6] = normal / np.linalg.norm(normal)
        self.plate[6:9] = velocity

    def commit(self):
        """Accept the trial state of the step just taken."""
        self.state[:] = self.next_state


#: this family in the registry (:mod:`legsim.forces.registry`)
#: the footplate ``plate`` (9,) by name (``set_plate`` writes it)
PLATE = Columns("plate", ("POINT", 3, "m", "a point on the plate, world"),
                ("NORMAL", 3, "1", "unit normal toward the foot, world"),
                ("VELOCITY", 3, "m/s", "plate velocity, world"))
#: the rig (world) frame
RIG_FRAME = "rig (world): X forward, Z up"
_AXIS = "+ along world {axis}"
#: the raw channels of each plane contact, then of the footplate (registry: ``Export``)
EXPORTS = CONTACT_EXPORTS + (
    OUT.export("contact_{name}_plate_load_{axis}_N", "PLATE", "N",
               "load of the foot on the footplate, world {axis}", "contact {name}",
               frame=RIG_FRAME, sign=_AXIS),
    PLATE.export("footplate_position_{axis}_m", "POINT", "m",
                 "a point of the footplate, world {axis}", "footplate", frame=RIG_FRAME,
                 sign=_AXIS),
    PLATE.export("footplate_velocity_{axis}_m_s", "VELOCITY", "m/s",
                 "footplate velocity, world {axis}", "footplate", frame=RIG_FRAME, sign=_AXIS),
    PLATE.export("footplate_normal_{axis}_1", "NORMAL", "1",
                 "footplate surface normal toward the foot, world {axis}", "footplate",
                 frame=RIG_FRAME, sign="unit vector toward the foot"),
)

FAMILY = Family(
    name="plane_contact",
    attribute="plane_contacts",
    table=PlaneContactTable,
    kernel=plane_contact_forces,
    arguments=("dt", "xpos", "xmat", "xipos", "cvel", "subtree_com", "rootid", "law_x", "law_y",
               "law_n", ".plate", ".i_par", ".f_par", ".shapes", ".state", ".next_state", ".out",
               "xfrc", ".work", "with_energy"),
    columns=(I_PAR, F_PAR, SHAPES, STATE, OUT, PLATE),
    exports=EXPORTS,
    failure=("plane contact {element}: the ellipsoid's centre passed through the footplate "
             "(penetration beyond its semi-axis)"),
)
