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
6. friction F_t = -k_t s - mu F_n v_t / max(|v_t|, v_s), |F_t| <= mu F_n, v_t the tangential
   part of v_b(p) - v_plate, s the stick displacement (see ``friction_force``);
7. load F_n n + F_t on body b at p (``xfrc``); the plate carries -(F_n n + F_t) (output only).

Energies: stored = the hysteresis closed form (F^2 / 2s, or the loading integral when elastic);
plus the stick spring k_t |s|^2 / 2; dissipated = hysteresis closed form + the damping work
(F_n - F_el) rate dt + the friction work -F_t.v_t dt less what the stick spring stored, both
accumulated in ``state`` on accepted steps.
The helpers here (pose, normal force, friction, parameter rows) are shared with
``contact_ellipsoid``.
"""

from __future__ import annotations

import numba
import numpy as np

from legsim.forces.bodies import apply_point_force, point_velocity
from legsim.forces.ellipsoid_geometry import ellipsoid_plane_penetration
from legsim.forces.hysteresis import hysteretic_energies, hysteretic_force
from legsim.forces.laws import law_energy, law_force
from legsim.model.contacts import PENETRATION_SPAN

# integer parameters
BODY, LAW, AMPLIFICATION = 0, 1, 2  # AMPLIFICATION: law row of the damping factor, -1: ramp
# float parameters (both families)
(SLOPE, ELASTIC_LIMIT, DAMPING, DAMPING_RAMP, FRICTION, FRICTION_VELOCITY, FORCE_POINT,
 FRICTION_STIFFNESS) = range(8)
F_PAR_SIZE = 8
# one ellipsoid in ``shapes``: centre in the body frame, axes R row-major (columns = axes in the
# body frame), semi-axes
CENTRE, AXES, SEMI_AXES, SHAPE_SIZE = 0, 3, 12, 15
# state: committed peak (penetration, force), damping and friction work so far, and the
# friction's stick displacement (3, world)
PEAK_X, PEAK_F, DAMPED, RUBBED, STICK = 0, 1, 2, 3, 4
STATE_SIZE = 7
# outputs (both families; the pair family adds columns after OUT_COMMON)
(OUT_NORMAL, OUT_ELASTIC, OUT_DAMPING, OUT_FRICTION, OUT_FRICTION_VEC, OUT_RESULTANT,
 OUT_PENETRATION, OUT_RATE, OUT_POINT, OUT_DIRECTION, OUT_SLIP, OUT_STORED, OUT_DISSIPATED,
 OUT_HYSTERESIS_LOST, OUT_DAMPING_LOST, OUT_FRICTION_LOST) = (0, 1, 2, 3, 4, 7, 8, 9, 10, 13,
                                                             16, 17, 18, 19, 20, 21)
OUT_COMMON = 22
OUT_PLATE, OUT_DEEPEST = 22, 25
OUT_SIZE = 28
WORK_ROWS = 6


@numba.njit(cache=True)
def ellipsoid_pose(xpos, xmat, b, shape, centre, rot):
    """World centre (3,) and axes ``rot`` (3, 3) of an ellipsoid ``shape`` (15,) on body b."""
    for i in range(3):
        centre[i] = xpos[b, i]
        for j in range(3):
            centre[i] += xmat[b, 3 * i + j] * shape[CENTRE + j]
            rot[i, j] = 0.0
            for k in range(3):
                rot[i, j] += xmat[b, 3 * i + k] * shape[AXES + 3 * k + j]


@numba.njit(cache=True)
def normal_force(law_x, law_y, law_n, k, amp, f_par, r, delta, rate, dt, state, next_state,
                 out):
    """Normal force F_n >= 0 [N] of row r at penetration ``delta`` [m] and ``rate`` [m/s].

    Writes the trial peak and damping work to ``next_state`` and the force and energy columns
    to ``out``. Zero at and below zero penetration, where the peak is kept.
    """
    px, pf = state[r, PEAK_X], state[r, PEAK_F]
    slope, limit = f_par[r, SLOPE], f_par[r, ELASTIC_LIMIT]
    if delta > 0.0:
        f_load = law_force(law_x, law_y, law_n, k, delta)[0]
        f_el, px, pf = hysteretic_force(delta, f_load, px, pf, slope, limit)
        stored, lost = hysteretic_energies(delta, f_el, px, pf, slope, limit,
                                           law_energy(law_x, law_y, law_n, k, delta),
                                           law_energy(law_x, law_y, law_n, k, px))
        if amp >= 0:  # MADYMO DAMP_AMP_FUNC as a table of the penetration
            ramp = law_force(law_x, law_y, law_n, amp, delta)[0]
        else:
            ramp_length = f_par[r, DAMPING_RAMP]
            ramp = 1.0 if delta >= ramp_length else delta / ramp_length
        f_n = max(0.0, f_el + f_par[r, DAMPING] * ramp * rate)
    else:
        f_el, f_n, stored = 0.0, 0.0, 0.0
        lost = hysteretic_energies(0.0, 0.0, px, pf, slope, limit, 0.0,
                                   law_energy(law_x, law_y, law_n, k, px))[1]
    next_state[r, PEAK_X], next_state[r, PEAK_F] = px, pf
    # (F_n - F_el) is the damping force after the clamp: its work is never negative
    next_state[r, DAMPED] = state[r, DAMPED] + (f_n - f_el) * rate * dt
    out[r, OUT_NORMAL] = f_n
    out[r, OUT_ELASTIC] = f_el
    out[r, OUT_DAMPING] = f_n - f_el
    out[r, OUT_PENETRATION] = delta
    out[r, OUT_RATE] = rate
    out[r, OUT_STORED] = stored
    out[r, OUT_HYSTERESIS_LOST] = lost
    return f_n


@numba.njit(cache=True)
def friction_force(f_par, r, f_n, vel, n, dt, state, next_state, out):
    """Coulomb friction on the body whose relative velocity at the force point is ``vel``
    [m/s], into ``out[r, OUT_FRICTION_VEC:+3]``.

    F_t = -k_t s - mu F_n v_t / max(|v_t|, v_s), held to |F_t| <= mu F_n: the regularised
    Coulomb term plus, with a stick stiffness k_t > 0, an elastic stick displacement s (state
    STICK, in the tangent plane) advanced by v_t dt and shortened to k_t |s| = mu F_n while the
    contact slides. The regularised term alone (k_t = 0) cannot hold a static tangential load:
    the contact creeps at v_s times the load's share of mu F_n. s is dropped when the contact
    opens. Also writes |F_t|, the slip speed |v_t|, the stick energy (added to OUT_STORED) and
    the friction work, what the contact did not store, to ``next_state``.
    """
    vn = vel[0] * n[0] + vel[1] * n[1] + vel[2] * n[2]
    t0, t1, t2 = vel[0] - vn * n[0], vel[1] - vn * n[1], vel[2] - vn * n[2]
    speed = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    mu, k = f_par[r, FRICTION], f_par[r, FRICTION_STIFFNESS]
    s0, s1, s2 = state[r, STICK], state[r, STICK + 1], state[r, STICK + 2]
    stored_before = 0.5 * k * (s0 * s0 + s1 * s1 + s2 * s2)
    sn = s0 * n[0] + s1 * n[1] + s2 * n[2]  # into this step's tangent plane, then slipped
    s0, s1, s2 = s0 - sn * n[0] + t0 * dt, s1 - sn * n[1] + t1 * dt, s2 - sn * n[2] + t2 * dt
    f0 = f1 = f2 = 0.0
    if mu > 0.0 and f_n > 0.0:
        cap, gain = mu * f_n, mu * f_n / max(speed, f_par[r, FRICTION_VELOCITY])
        f0, f1, f2 = -k * s0 - gain * t0, -k * s1 - gain * t1, -k * s2 - gain * t2
        size = np.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        if size > cap:  # sliding: Coulomb, the stick spring no longer than the cap allows
            f0, f1, f2 = f0 * cap / size, f1 * cap / size, f2 * cap / size
            stick = k * np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
            if stick > cap:
                s0, s1, s2 = s0 * cap / stick, s1 * cap / stick, s2 * cap / stick
    if k == 0.0 or f0 == 0.0 and f1 == 0.0 and f2 == 0.0:
        s0 = s1 = s2 = 0.0
    stored = 0.5 * k * (s0 * s0 + s1 * s1 + s2 * s2)
    next_state[r, STICK], next_state[r, STICK + 1], next_state[r, STICK + 2] = s0, s1, s2
    out[r, OUT_FRICTION_VEC], out[r, OUT_FRICTION_VEC + 1], out[r, OUT_FRICTION_VEC + 2] = \
        f0, f1, f2
    out[r, OUT_FRICTION] = np.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    out[r, OUT_SLIP] = speed
    out[r, OUT_STORED] += stored
    next_state[r, RUBBED] = (state[r, RUBBED] - (f0 * t0 + f1 * t1 + f2 * t2) * dt
                             - (stored - stored_before))


@numba.njit(cache=True)
def finish_row(r, f_n, n, point, state, out):
    """Resultant, normal, force point and energy totals of row r (after the two above)."""
    fx = f_n * n[0] + out[r, OUT_FRICTION_VEC]
    fy = f_n * n[1] + out[r, OUT_FRICTION_VEC + 1]
    fz = f_n * n[2] + out[r, OUT_FRICTION_VEC + 2]
    out[r, OUT_RESULTANT] = np.sqrt(fx * fx + fy * fy + fz * fz)
    for i in range(3):
        out[r, OUT_POINT + i] = point[i]
        out[r, OUT_DIRECTION + i] = n[i]
    out[r, OUT_DAMPING_LOST] = state[r, DAMPED]
    out[r, OUT_FRICTION_LOST] = state[r, RUBBED]
    out[r, OUT_DISSIPATED] = out[r, OUT_HYSTERESIS_LOST] + state[r, DAMPED] + state[r, RUBBED]
    return fx, fy, fz


@numba.njit(cache=True)
def plane_contact_forces(dt, xpos, xmat, xipos, cvel, subtree_com, rootid, law_x, law_y, law_n,
                         plate, i_par, f_par, shapes, state, next_state, out, xfrc, work):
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
                           state, next_state, out)
        s = f_par[r, FORCE_POINT]
        for i in range(3):
            point[i] = deepest[i] + s * delta * n[i]
        point_velocity(cvel, subtree_com, rootid, b, point, vel)
        for i in range(3):
            vel[i] -= plate[6 + i]
        friction_force(f_par, r, f_n, vel, n, dt, state, next_state, out)
        fx, fy, fz = finish_row(r, f_n, n, point, state, out)
        out[r, OUT_PLATE], out[r, OUT_PLATE + 1], out[r, OUT_PLATE + 2] = -fx, -fy, -fz
        if f_n > 0.0:
            apply_point_force(xipos, xfrc, b, point, fx, fy, fz)
    return 0


def characteristic_row(c, force_point) -> tuple:
    """The float parameters (F_PAR_SIZE,) of a contact characteristic, in SI."""
    def si(q, default=0.0):
        return default if q is None else float(q.si)
    return (si(c.unloading_slope), si(c.elastic_limit), si(c.damping), si(c.damping_ramp),
            si(c.friction), si(c.friction_velocity), force_point.fraction,
            si(c.friction_stiffness))


def amplification_row(c, pool) -> int:
    """Law row of a characteristic's damping amplification table, or -1 for the linear ramp."""
    if c.damping_amplification is None:
        return -1
    return pool.add(*c.damping_amplification.table())


def shape_row(ellipsoid, origin) -> np.ndarray:
    """The ``shapes`` row (SHAPE_SIZE,) of an ellipsoid on a body whose frame sits at ``origin``
    (M, neutral pose) parallel to M."""
    centre = np.asarray(ellipsoid.centre.si, dtype=float) - np.asarray(origin, dtype=float)
    return np.concatenate([centre, ellipsoid.axes().ravel(), ellipsoid.semi_axes.si])


class PlaneContactTable:
    """Parameter, state and output arrays of all plane contacts of a built model.

    ``i_par`` (n, 2): MuJoCo body id, law row. ``f_par`` (n, 7): unloading slope [N/m], elastic
    limit [m], damping [N s/m], damping ramp [m], mu, smoothing velocity [m/s], force-point
    fraction. ``shapes`` (n, 15): centre in the body frame [m], axes (row-major), semi-axes [m].
    ``state`` (n, 4): peak penetration [m] and force [N], damping and friction work [J].
    ``plate`` (9,): point, unit normal toward the foot, velocity (set with :meth:`set_plate`).

    ``out`` columns: 0 normal force F_n >= 0 [N]; 1 elastic part; 2 damping part (F_n - F_el);
    3 friction magnitude [N]; 4-6 friction force on the body (world) [N]; 7 |resultant| [N];
    8 penetration [m] (< 0: gap); 9 penetration rate [m/s] (> 0 compressing); 10-12 force point
    (world) [m]; 13-15 unit normal (the plate's, toward the foot); 16 slip speed [m/s];
    17 stored energy [J]; 18 dissipated energy [J] = 19 hysteresis + 20 damping + 21 friction;
    22-24 load of the foot on the plate (world) [N]; 25-27 deepest point (world) [m].
    """

    OUT_STORED_COLUMN = OUT_STORED
    OUT_DISSIPATED_COLUMN = OUT_DISSIPATED

    def __init__(self, built, pool):
        m = built.model
        self._fill(m.plane_contacts, m.contact_ellipsoids, built.body_ids, built.frame_origin,
                   pool)

    @classmethod
    def from_parts(cls, contacts, ellipsoids, body_ids, frame_origin, pool):
        """A table from model objects and a body map, without a built leg (test rigs)."""
        table = cls.__new__(cls)
        table._fill(contacts, ellipsoids, body_ids, frame_origin, pool)
        return table

    def _fill(self, contacts, ellipsoids, body_ids, frame_origin, pool):
        rows_i, rows_f, rows_s, self.names = [], [], [], []
        for name, c in contacts.items():
            e = ellipsoids[c.ellipsoid]
            law = pool.add(*c.characteristic.loading.table(*PENETRATION_SPAN))
            rows_i.append((body_ids[e.body], law, amplification_row(c.characteristic, pool)))
            rows_f.append(characteristic_row(c.characteristic, c.force_point))
            rows_s.append(shape_row(e, frame_origin[e.body]))
            self.names.append(name)
        count = len(self.names)
        self.i_par = np.array(rows_i, dtype=np.int64).reshape(count, 3)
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
