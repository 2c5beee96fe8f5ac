"""Joint restraints: MADYMO "dynamic joint restraints" and the Cardan restraint of a ball joint.

A restraint acts on one joint coordinate q (hinge angle, slide, or one Cardan angle)::

    restraint moment   M = F_el(q - q0) + c dq/dt         (resists q; positive for q > q0)
    generalised force  Q = -M                              (written to qfrc_applied)

``F_el`` is the loading law under hysteresis model 1, applied on each side of the neutral q0
separately (a restraint stretched positive and negative keeps one peak per side).

Cardan restraint (ball joints): the child's orientation in the parent is R = Rx(p1) Ry(p2) Rz(p3)
(successive X, Y', Z'' axes e1 fixed in the parent, e2 intermediate, e3 fixed in the child).
Each angle has its own restraint moment M_i; the torque on the child is the one conjugate to the
angles, tau = -E^-T M with E = [e1 e2 e3], so that tau . omega = -sum M_i dp_i/dt and the energy
balance closes. E is singular at p2 = +-90 deg; beyond ``CARDAN_GUARD`` the kernel stops and
reports the element.

Joint torques are internal to every load-cell subtree, so they may go into qfrc_applied
(engine.md (f)).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from legsim.forces.hysteresis import hysteretic_energies, hysteretic_force
from legsim.forces.laws import law_energy, law_force

#: |p2| at which the Cardan restraint stops the run (E's determinant is cos p2)
CARDAN_GUARD = math.radians(85.0)

# integer parameters
KIND, QPOS, DOF, LAW = 0, 1, 2, 3
SCALAR, CARDAN = 0, 1
# float parameters
NEUTRAL, DAMPING, SLOPE, ELASTIC_LIMIT = 0, 1, 2, 3
# state: peak on each side (excursion, force), dissipated damping energy
POS_X, POS_F, NEG_X, NEG_F, DAMPED = 0, 1, 2, 3, 4
STATE_SIZE = 5
# outputs
OUT_Q, OUT_RATE, OUT_ELASTIC, OUT_MOMENT, OUT_STORED, OUT_DISSIPATED = 0, 1, 2, 3, 4, 5
OUT_SIZE = 6


@numba.njit(cache=True)
def _restraint_moment(law_x, law_y, law_n, i_par, f_par, state, next_state, out, r, q, rate,
                      dt):
    """Restraint moment of row r at coordinate q and rate; writes trial state and outputs."""
    k = i_par[r, LAW]
    x = q - f_par[r, NEUTRAL]
    slope = f_par[r, SLOPE]
    limit = f_par[r, ELASTIC_LIMIT]
    f_load, _ = law_force(law_x, law_y, law_n, k, x)
    if x >= 0.0:
        f, px, pf = hysteretic_force(x, f_load, state[r, POS_X], state[r, POS_F], slope, limit)
        next_state[r, POS_X], next_state[r, POS_F] = px, pf
        next_state[r, NEG_X], next_state[r, NEG_F] = state[r, NEG_X], state[r, NEG_F]
        elastic = f
        stored, lost = hysteretic_energies(x, f, px, pf, slope, limit,
                                           law_energy(law_x, law_y, law_n, k, x),
                                           law_energy(law_x, law_y, law_n, k, px))
        other = state[r, NEG_X]
        f_other = -law_force(law_x, law_y, law_n, k, -other)[0]
        lost += hysteretic_energies(0.0, 0.0, other, f_other, slope, limit, 0.0,
                                    law_energy(law_x, law_y, law_n, k, -other))[1]
    else:  # mirrored: the negative side as a one-sided element in -x
        f, px, pf = hysteretic_force(-x, -f_load, state[r, NEG_X], state[r, NEG_F], slope, limit)
        next_state[r, NEG_X], next_state[r, NEG_F] = px, pf
        next_state[r, POS_X], next_state[r, POS_F] = state[r, POS_X], state[r, POS_F]
        elastic = -f
        stored, lost = hysteretic_energies(-x, f, px, pf, slope, limit,
                                           law_energy(law_x, law_y, law_n, k, x),
                                           law_energy(law_x, law_y, law_n, k, -px))
        other = state[r, POS_X]
        f_other = law_force(law_x, law_y, law_n, k, other)[0]
        lost += hysteretic_energies(0.0, 0.0, other, f_other, slope, limit, 0.0,
                                    law_energy(law_x, law_y, law_n, k, other))[1]
    damping = f_par[r, DAMPING] * rate
    next_state[r, DAMPED] = state[r, DAMPED] + damping * rate * dt
    out[r, OUT_Q] = q
    out[r, OUT_RATE] = rate
    out[r, OUT_ELASTIC] = elastic
    out[r, OUT_MOMENT] = elastic + damping
    out[r, OUT_STORED] = stored
    out[r, OUT_DISSIPATED] = lost + state[r, DAMPED]
    return elastic + damping


@numba.njit(cache=True)
def cardan_angles(quat):
    """X-Y'-Z'' Cardan angles (rad) and the rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    r = np.empty((3, 3))
    r[0, 0] = 1 - 2 * (y * y + z * z)
    r[0, 1] = 2 * (x * y - w * z)
    r[0, 2] = 2 * (x * z + w * y)
    r[1, 0] = 2 * (x * y + w * z)
    r[1, 1] = 1 - 2 * (x * x + z * z)
    r[1, 2] = 2 * (y * z - w * x)
    r[2, 0] = 2 * (x * z - w * y)
    r[2, 1] = 2 * (y * z + w * x)
    r[2, 2] = 1 - 2 * (x * x + y * y)
    s2 = min(1.0, max(-1.0, r[0, 2]))
    return math.atan2(-r[1, 2], r[2, 2]), math.asin(s2), math.atan2(-r[0, 1], r[0, 0]), r


@numba.njit(cache=True)
def _solve3(a, b):
    """x with a x = b for a 3x3 matrix (Cramer's rule; a is well conditioned by the guard)."""
    det = (a[0, 0] * (a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1])
           - a[0, 1] * (a[1, 0] * a[2, 2] - a[1, 2] * a[2, 0])
           + a[0, 2] * (a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]))
    x = np.empty(3)
    for c in range(3):
        m = a.copy()
        for row in range(3):
            m[row, c] = b[row]
        x[c] = (m[0, 0] * (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1])
                - m[0, 1] * (m[1, 0] * m[2, 2] - m[1, 2] * m[2, 0])
                + m[0, 2] * (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0])) / det
    return x


@numba.njit(cache=True)
def restraint_forces(dt, qpos, qvel, law_x, law_y, law_n, i_par, f_par, state, next_state,
                     out, qfrc):
    """Add every restraint's generalised force to ``qfrc``.

    Returns 0, or 1 + the row of a Cardan restraint past its singularity guard.
    """
    n = i_par.shape[0]
    e = np.empty((3, 3))
    rhs = np.empty(3)
    for r in range(n):
        if i_par[r, KIND] == SCALAR:
            q, rate = qpos[i_par[r, QPOS]], qvel[i_par[r, DOF]]
            qfrc[i_par[r, DOF]] -= _restraint_moment(law_x, law_y, law_n, i_par, f_par, state,
                                                     next_state, out, r, q, rate, dt)
            continue
        if i_par[r, KIND] != CARDAN or (r > 0 and i_par[r - 1, KIND] == CARDAN
                                        and i_par[r - 1, QPOS] == i_par[r, QPOS]):
            continue  # the three rows of one ball joint are handled at its first row
        a0 = i_par[r, QPOS]
        d0 = i_par[r, DOF]
        p1, p2, p3, rot = cardan_angles(qpos[a0:a0 + 4])
        if abs(p2) > CARDAN_GUARD:
            return r + 1
        c1, s1 = math.cos(p1), math.sin(p1)
        # columns e1, e2, e3 in the parent frame
        e[0, 0], e[1, 0], e[2, 0] = 1.0, 0.0, 0.0
        e[0, 1], e[1, 1], e[2, 1] = 0.0, c1, s1
        e[0, 2], e[1, 2], e[2, 2] = rot[0, 2], rot[1, 2], rot[2, 2]
        omega = rot @ qvel[d0:d0 + 3]  # child-local angular velocity to the parent frame
        rates = _solve3(e, omega)
        angles = (p1, p2, p3)
        for c in range(3):
            rhs[c] = -_restraint_moment(law_x, law_y, law_n, i_par, f_par, state, next_state,
                                        out, r + c, angles[c], rates[c], dt)
        tau_parent = _solve3(e.T.copy(), rhs)  # E^T tau = -M
        tau_child = rot.T @ tau_parent
        for c in range(3):
            qfrc[d0 + c] += tau_child[c]
    return 0


class RestraintTable:
    """Parameter, state and output arrays of all restraints of a built model.

    ``out`` columns: coordinate [rad or m], rate, elastic moment, total restraint moment
    (elastic + damping, positive when resisting positive motion) [N m or N], stored energy [J],
    dissipated energy [J].
    """

    OUT_STORED_COLUMN = OUT_STORED
    OUT_DISSIPATED_COLUMN = OUT_DISSIPATED

    def __init__(self, built, pool):
        rows_i, rows_f, self.names = [], [], []
        for name, joint in built.model.joints.items():
            for dof_name, r in joint.restraints.items():
                linear = joint.kind.is_linear(dof_name)
                span = (-0.1, 0.1) if linear else (-math.pi / 2, math.pi / 2)
                law = pool.add(*r.loading.table(*span))
                if joint.kind.value == "ball":
                    dof = built.ball_joints[name]
                    kind, comp = CARDAN, int(dof_name[-1]) - 1
                else:
                    dof = built.dof(name, dof_name)
                    kind, comp = SCALAR, 0
                rows_i.append((kind, dof.qpos, dof.dof, law, comp))
                rows_f.append((0.0 if r.neutral is None else r.neutral.si,
                               0.0 if r.damping is None else r.damping.si,
                               0.0 if r.unloading_slope is None else r.unloading_slope.si,
                               0.0 if r.elastic_limit is None else r.elastic_limit.si))
                self.names.append(f"{name}_{dof_name}")
        # a ball joint's rows must be consecutive and in component order
        order = sorted(range(len(rows_i)), key=lambda k: (rows_i[k][0], rows_i[k][1],
                                                          rows_i[k][4]))
        self.names = [self.names[k] for k in order]
        self.i_par = np.array([rows_i[k][:4] for k in order], dtype=np.int64).reshape(-1, 4)
        self.f_par = np.array([rows_f[k] for k in order], dtype=float).reshape(-1, 4)
        self._check_balls(rows_i, order)
        self.state = np.zeros((len(order), STATE_SIZE))
        self.next_state = np.zeros_like(self.state)
        self.out = np.zeros((len(order), OUT_SIZE))

    @staticmethod
    def _check_balls(rows_i, order):
        counts: dict[int, list[int]] = {}
        for k in order:
            if rows_i[k][0] == CARDAN:
                counts.setdefault(rows_i[k][1], []).append(rows_i[k][4])
        for comps in counts.values():
            if comps != [0, 1, 2]:
                raise ValueError("a Cardan restraint needs cardan_1, cardan_2 and cardan_3")

    def commit(self):
        """Accept the trial state of the step just taken."""
        self.state[:] = self.next_state
