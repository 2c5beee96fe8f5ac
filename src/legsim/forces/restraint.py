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
(docs/frames-and-signs.md, load cells).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from legsim.forces.compile_options import HELPER, KERNEL
from legsim.forces.hysteresis import hysteretic_energies, hysteretic_force
from legsim.forces.laws import law_energy, law_force
from legsim.forces.registry import Columns, Family

#: |p2| at which the Cardan restraint stops the run (E's determinant is cos p2)
CARDAN_GUARD = math.radians(85.0)

SCALAR, CARDAN = 0, 1
I_PAR = Columns("i_par", ("KIND", 1, "1", "SCALAR or CARDAN"), ("QPOS", 1, "1", "qpos address"),
                ("DOF", 1, "1", "dof address"), ("LAW", 1, "1", "law row of the loading law"))
F_PAR = Columns("f_par", ("NEUTRAL", 1, "rad or m", "q0"),
                ("DAMPING", 1, "N m s/rad or N s/m", "c"),
                ("SLOPE", 1, "N m/rad or N/m", "unloading slope (hysteresis model 1)"),
                ("ELASTIC_LIMIT", 1, "N m or N", "elastic limit of the hysteresis"),
                ("ENGAGED", 1, "1", "1.0 once the restraint acts (a rig restraint waits)"))
STATE = Columns("state", ("POS_X", 1, "rad or m", "peak excursion, positive side"),
                ("POS_F", 1, "N m or N", "its force"),
                ("NEG_X", 1, "rad or m", "peak excursion, negative side (as a positive number)"),
                ("NEG_F", 1, "N m or N", "its force"),
                ("DAMPED", 1, "J", "damping work so far"))
OUT = Columns("out", ("Q", 1, "rad or m", "coordinate"), ("RATE", 1, "rad/s or m/s", "its rate"),
              ("ELASTIC", 1, "N m or N", "elastic moment"),
              ("MOMENT", 1, "N m or N", "elastic + damping; + resists positive motion"),
              ("STORED", 1, "J", "stored energy (``with_energy`` steps)"),
              ("DISSIPATED", 1, "J", "dissipated so far"))
KIND, QPOS, DOF, LAW = I_PAR.KIND, I_PAR.QPOS, I_PAR.DOF, I_PAR.LAW
NEUTRAL, DAMPING, SLOPE, ELASTIC_LIMIT, ENGAGED = (F_PAR.NEUTRAL, F_PAR.DAMPING, F_PAR.SLOPE,
                                                   F_PAR.ELASTIC_LIMIT, F_PAR.ENGAGED)
POS_X, POS_F, NEG_X, NEG_F, DAMPED = (STATE.POS_X, STATE.POS_F, STATE.NEG_X, STATE.NEG_F,
                                      STATE.DAMPED)
STATE_SIZE = STATE.size
OUT_Q, OUT_RATE, OUT_ELASTIC, OUT_MOMENT, OUT_STORED, OUT_DISSIPATED = (
    OUT.Q, OUT.RATE, OUT.ELASTIC, OUT.MOMENT, OUT.STORED, OUT.DISSIPATED)
OUT_SIZE = OUT.size


@numba.njit(**HELPER)
def _restraint_moment(law_x, law_y, law_n, i_par, f_par, state, next_state, out, r, q, rate,
                      dt, with_energy):
    """Restraint moment of row r at coordinate q and rate; writes trial state and outputs
    (the energy columns only when ``with_energy``: they are closed forms of the state, needed
    only on recorded steps)."""
    out[r, OUT_Q] = q
    out[r, OUT_RATE] = rate
    if f_par[r, ENGAGED] == 0.0:  # a rig restraint not engaged yet: no load, its state waits
        for c in range(state.shape[1]):  # element by element: no broadcast check to compile
            next_state[r, c] = state[r, c]
        out[r, OUT_ELASTIC] = out[r, OUT_MOMENT] = 0.0
        if with_energy:
            out[r, OUT_STORED], out[r, OUT_DISSIPATED] = 0.0, state[r, DAMPED]
        return 0.0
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
        if not with_energy:
            stored, lost = 0.0, 0.0
        else:
            stored, lost = _side_energies(law_x, law_y, law_n, k, x, f, px, pf, state[r, NEG_X],
                                          -1.0, slope, limit)
    else:  # mirrored: the negative side as a one-sided element in -x
        f, px, pf = hysteretic_force(-x, -f_load, state[r, NEG_X], state[r, NEG_F], slope, limit)
        next_state[r, NEG_X], next_state[r, NEG_F] = px, pf
        next_state[r, POS_X], next_state[r, POS_F] = state[r, POS_X], state[r, POS_F]
        elastic = -f
        if not with_energy:
            stored, lost = 0.0, 0.0
        else:
            stored, lost = _side_energies(law_x, law_y, law_n, k, x, f, px, pf, state[r, POS_X],
                                          1.0, slope, limit)
    damping = f_par[r, DAMPING] * rate
    next_state[r, DAMPED] = state[r, DAMPED] + damping * rate * dt
    out[r, OUT_ELASTIC] = elastic
    out[r, OUT_MOMENT] = elastic + damping
    if with_energy:
        out[r, OUT_STORED] = stored
        out[r, OUT_DISSIPATED] = lost + state[r, DAMPED]
    return elastic + damping


@numba.njit(**HELPER)
def _side_energies(law_x, law_y, law_n, k, x, f, px, pf, other_peak, other_sign, slope, limit):
    """Stored energy of the loaded side and the hysteresis loss of both sides [J].

    ``x`` is the signed excursion, ``f``/``px``/``pf`` the loaded side's force and peak (as
    magnitudes), ``other_peak`` the other side's peak magnitude, ``other_sign`` its direction.
    """
    stored, lost = hysteretic_energies(abs(x), f, px, pf, slope, limit,
                                       law_energy(law_x, law_y, law_n, k, x),
                                       law_energy(law_x, law_y, law_n, k, -other_sign * px))
    f_other = other_sign * law_force(law_x, law_y, law_n, k, other_sign * other_peak)[0]
    lost += hysteretic_energies(0.0, 0.0, other_peak, f_other, slope, limit, 0.0,
                                law_energy(law_x, law_y, law_n, k, other_sign * other_peak))[1]
    return stored, lost


@numba.njit(**KERNEL)
def quat_to_matrix(quat, r):
    """Rotation matrix of a unit quaternion (w, x, y, z) into ``r`` (3, 3)."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    r[0, 0] = 1 - 2 * (y * y + z * z)
    r[0, 1] = 2 * (x * y - w * z)
    r[0, 2] = 2 * (x * z + w * y)
    r[1, 0] = 2 * (x * y + w * z)
    r[1, 1] = 1 - 2 * (x * x + z * z)
    r[1, 2] = 2 * (y * z - w * x)
    r[2, 0] = 2 * (x * z - w * y)
    r[2, 1] = 2 * (y * z + w * x)
    r[2, 2] = 1 - 2 * (x * x + y * y)


@numba.njit(**KERNEL)
def cardan_from_matrix(r):
    """X-Y'-Z'' Cardan angles (rad) of R = Rx(p1) Ry(p2) Rz(p3)."""
    s2 = min(1.0, max(-1.0, r[0, 2]))
    return math.atan2(-r[1, 2], r[2, 2]), math.asin(s2), math.atan2(-r[0, 1], r[0, 0])


@numba.njit(**KERNEL)
def cardan_angles(quat):
    """X-Y'-Z'' Cardan angles (rad) of a unit quaternion (w, x, y, z)."""
    r = np.empty((3, 3))
    quat_to_matrix(quat, r)
    return cardan_from_matrix(r)


@numba.njit(**HELPER)
def _cardan_restraint(dt, qpos, qvel, law_x, law_y, law_n, i_par, f_par, state, next_state, out,
                      qfrc, r, rot, with_energy):
    """The three rows r, r+1, r+2 of one ball joint; returns False past the guard."""
    a0, d0 = i_par[r, QPOS], i_par[r, DOF]
    quat_to_matrix(qpos[a0:a0 + 4], rot)
    p1, p2, p3 = cardan_from_matrix(rot)
    if abs(p2) > CARDAN_GUARD:
        return False
    c1, s1, c2 = math.cos(p1), math.sin(p1), math.cos(p2)
    r02, r12, r22 = rot[0, 2], rot[1, 2], rot[2, 2]
    wc0, wc1, wc2 = qvel[d0], qvel[d0 + 1], qvel[d0 + 2]
    # angular velocity in the parent frame, then the Cardan rates: E dp = omega, E = [e1 e2 e3]
    w0 = rot[0, 0] * wc0 + rot[0, 1] * wc1 + r02 * wc2
    w1 = rot[1, 0] * wc0 + rot[1, 1] * wc1 + r12 * wc2
    w2 = rot[2, 0] * wc0 + rot[2, 1] * wc1 + r22 * wc2
    rate3 = (c1 * w2 - s1 * w1) / c2
    rate2 = (r22 * w1 - r12 * w2) / c2
    rate1 = w0 - r02 * rate3
    m1 = _restraint_moment(law_x, law_y, law_n, i_par, f_par, state, next_state, out, r, p1,
                           rate1, dt, with_energy)
    m2 = _restraint_moment(law_x, law_y, law_n, i_par, f_par, state, next_state, out, r + 1, p2,
                           rate2, dt, with_energy)
    m3 = _restraint_moment(law_x, law_y, law_n, i_par, f_par, state, next_state, out, r + 2, p3,
                           rate3, dt, with_energy)
    # the conjugate torque: E^T tau = -M (parent frame), then to the child frame
    t0 = -m1
    b3 = -m3 - r02 * t0
    t1 = (-m2 * r22 - s1 * b3) / c2
    t2 = (c1 * b3 + m2 * r12) / c2
    for c in range(3):
        qfrc[d0 + c] += rot[0, c] * t0 + rot[1, c] * t1 + rot[2, c] * t2
    return True


@numba.njit(**KERNEL)
def restraint_forces(dt, qpos, qvel, law_x, law_y, law_n, i_par, f_par, state, next_state,
                     out, qfrc, work, with_energy=True):
    """Add every restraint's generalised force to ``qfrc``; energy outputs if ``with_energy``;
    ``work`` (3, 3) is scratch (a ball joint's rotation).

    Returns 0, or 1 + the row of a Cardan restraint past its singularity guard.
    """
    rot = work
    for r in range(i_par.shape[0]):
        if i_par[r, KIND] == SCALAR:
            q, rate = qpos[i_par[r, QPOS]], qvel[i_par[r, DOF]]
            qfrc[i_par[r, DOF]] -= _restraint_moment(law_x, law_y, law_n, i_par, f_par, state,
                                                     next_state, out, r, q, rate, dt,
                                                     with_energy)
        elif r == 0 or i_par[r - 1, KIND] != CARDAN or i_par[r - 1, QPOS] != i_par[r, QPOS]:
            # the first of the three rows of a ball joint handles all three
            if not _cardan_restraint(dt, qpos, qvel, law_x, law_y, law_n, i_par, f_par, state,
                                     next_state, out, qfrc, r, rot, with_energy):
                return r + 1
    return 0


def loading_table(joint, dof_name: str, restraint):
    """The (q - q0, elastic moment or force) table of a restraint's loading law: over +-90 deg
    for a rotation, +-0.1 m for a slide (SI), extrapolated beyond."""
    linear = joint.kind.is_linear(dof_name)
    span = (-0.1, 0.1) if linear else (-math.pi / 2, math.pi / 2)
    return restraint.loading.table(*span)


def restraint_name(joint: str, dof_name: str) -> str:
    """The table row name of joint ``joint``'s restraint of ``dof_name`` (``"ankle_rotation"``)."""
    return f"{joint}_{dof_name}"


class RestraintTable:
    """Parameter, state and output arrays of all restraints of a built model."""

    OUT_STORED_COLUMN = OUT_STORED
    OUT_DISSIPATED_COLUMN = OUT_DISSIPATED

    def __init__(self, built, pool):
        rows_i, rows_f, self.names, engage = [], [], [], []
        for name, joint in built.model.joints.items():
            for dof_name, r in joint.restraints.items():
                law = pool.add(*loading_table(joint, dof_name, r))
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
                               0.0 if r.elastic_limit is None else r.elastic_limit.si,
                               1.0 if r.engaged_from.value == "start" else 0.0))
                self.names.append(restraint_name(name, dof_name))
                engage.append(r.engaged_from.value)
        # a ball joint's rows must be consecutive and in component order
        order = sorted(range(len(rows_i)), key=lambda k: (rows_i[k][0], rows_i[k][1],
                                                          rows_i[k][4]))
        self.names = [self.names[k] for k in order]
        self.engaged_from = [engage[k] for k in order]
        self.i_par = np.array([rows_i[k][:4] for k in order],
                              dtype=np.int64).reshape(-1, I_PAR.size)
        self.f_par = np.array([rows_f[k] for k in order], dtype=float).reshape(-1, F_PAR.size)
        self._check_balls(rows_i, order)
        self.state = np.zeros((len(order), STATE_SIZE))
        self.next_state = np.zeros_like(self.state)
        self.out = np.zeros((len(order), OUT_SIZE))
        self.work = np.zeros((3, 3))  # the kernel's scratch: a ball joint's rotation

    @staticmethod
    def _check_balls(rows_i, order):
        counts: dict[int, list[int]] = {}
        for k in order:
            if rows_i[k][0] == CARDAN:
                counts.setdefault(rows_i[k][1], []).append(rows_i[k][4])
        for comps in counts.values():
            if comps != [0, 1, 2]:
                raise ValueError("a Cardan restraint needs cardan_1, cardan_2 and cardan_3")

    def engage(self, event: str, values: dict[str, float]) -> list[str]:
        """Engage the restraints waiting for ``event`` ("unlock", "harness_lock", or "all" for
        every waiting one) about the coordinate values given by name; returns their names."""
        done = []
        for row, name in enumerate(self.names):
            waiting = self.f_par[row, ENGAGED] == 0.0
            if waiting and name in values and event in (self.engaged_from[row], "all"):
                self.f_par[row, NEUTRAL] = values[name]
                self.f_par[row, ENGAGED] = 1.0
                done.append(name)
        return done

    def commit(self):
        """Accept the trial state of the step just taken."""
        self.state[:] = self.next_state


#: this family in the registry (:mod:`legsim.forces.registry`)
def is_slide(name: str) -> bool:
    """A restraint on a joint's translation (its load is a force), by its name."""
    return name.endswith("_slide")


def is_rotation(name: str) -> bool:
    """A restraint on a joint's rotation (its load is a moment), by its name."""
    return not is_slide(name)


def is_cardan(name: str) -> bool:
    """A restraint on one Cardan angle of a ball joint, by its name."""
    return "cardan" in name


_RESTRAINT = "restraint {name}"
_FORCE = "restraint force (elastic + damping), positive when it resists positive motion"
#: the raw channels of each restraint (registry: ``Export``)
EXPORTS = (
    OUT.export("restraint_{name}_N", "MOMENT", "N", _FORCE, _RESTRAINT,
               sign="+ resists positive motion", rows=is_slide),
    OUT.export("restraint_{name}_Nm", "MOMENT", "N m", _FORCE, _RESTRAINT,
               sign="+ resists positive motion", rows=is_rotation),
    OUT.export("{name}_rad", "Q", "rad", "Cardan angle X-Y'-Z''", _RESTRAINT,
               frame="Cardan X-Y'-Z'' of the joint", rows=is_cardan),
)

FAMILY = Family(
    name="restraint",
    attribute="restraints",
    table=RestraintTable,
    kernel=restraint_forces,
    arguments=("dt", "qpos", "qvel", "law_x", "law_y", "law_n", ".i_par", ".f_par", ".state",
               ".next_state", ".out", "qfrc", ".work", "with_energy"),
    columns=(I_PAR, F_PAR, STATE, OUT),
    exports=EXPORTS,
    failure=("Cardan restraint {element} passed its singularity guard "
             "(second Cardan angle beyond +-85 deg)"),
)
