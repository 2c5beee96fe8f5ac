"""Belts: ligaments and muscles as tension-only polylines with a Maxwell element in parallel.

::

    body 0         body 1                 body n         T u_j on the segment's proximal end,
    o------>-------o------->-------...----o              -T u_j on its distal end (u_j the unit
    origin  u_0    via     u_1            insertion      vector of segment j, T the tension)

                      +--- belt law F_b(e) [+ damping c de/dt, while taut] ---+
    tension T   =     |                                                      |   (parallel)
                      +--- spring F_s(e+ - e_d) --- damper c_m (state e_d) ---+

* e = L - L0 with L the path length and L0 the slack length; e+ = max(e, 0). Laws written in
  strain are rescaled to elongation [m] once, here (x = strain * L0).
* F_b = 0 for e <= 0; the Maxwell spring is tension-only (F_s = 0 for a negative argument), so a
  slack belt never pushes. Total tension T = max(F_b + F_m, 0) (damping cannot push).
* The damper obeys c_m de_d/dt = F_m, integrated once per step with e+ held: exactly for a
  linear spring, e_d -> e+ + (e_d - e+) exp(-k dt / c_m); implicit Euler (safeguarded Newton)
  otherwise. e_d never decreases (a slack spring moves no damper). The force of a step uses the
  committed e_d, so a held elongation relaxes exactly as k x exp(-t k / c_m).
* Energies: stored = integral of F_b to e + integral of F_s to (e+ - e_d); dissipated (in the
  state) = belt damping work + the spring energy the damper absorbs in each step (with e+ held
  this is exact) + the energy released at rupture.
* Rupture: a ligament whose tension exceeds its failure force, or every member of a tendon group
  (the Achilles) whose resultant force at the common insertion exceeds the group's, is marked
  ruptured in the trial state and carries zero from that step on. ``out`` holds the flag, the
  time (start of the step) and the criterion value (own tension or group resultant).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from legsim.forces.bodies import apply_point_force, point_velocity, point_world
from legsim.forces.laws import law_energy, law_force

#: most points on one path (origin, vias, insertion)
MAX_PATH_POINTS = 8
#: a segment shorter than this [m] has no direction: the kernel stops and names the belt
MIN_SEGMENT = 1e-9
#: analytic laws are tabulated up to this force [N] (linear extrapolation beyond) ...
TABLE_TOP_FORCE = 1.0e4
#: ... or to this strain, whichever comes first
TABLE_TOP_STRAIN = 1.0

# integer parameters (BODY0 + j: body of path point j)
N_POINTS, LAW, SPRING_LAW, SPRING_LINEAR, GROUP, BODY0 = 0, 1, 2, 3, 4, 5
I_SIZE = BODY0 + MAX_PATH_POINTS
# float parameters
SLACK, DAMPING, MAXWELL_DAMPING, MAXWELL_K, FAILURE, GROUP_FAILURE = 0, 1, 2, 3, 4, 5
F_SIZE = 6
# state
E_D, DISSIPATED, RUPTURED, RUPTURE_TIME, RUPTURE_FORCE = 0, 1, 2, 3, 4
STATE_SIZE = 5
# outputs
(OUT_TENSION, OUT_BELT, OUT_MAXWELL, OUT_LENGTH, OUT_ELONGATION, OUT_RATE, OUT_STRAIN,
 OUT_DAMPER, OUT_STORED, OUT_DISSIPATED, OUT_RUPTURED, OUT_RUPTURE_TIME, OUT_RUPTURE_FORCE,
 OUT_FX, OUT_FY, OUT_FZ) = range(16)
OUT_SIZE = 16


@numba.njit(cache=True)
def _spring(law_x, law_y, law_n, k, x):
    """Tension-only spring: (force, slope) of law k at x, zero for x <= 0."""
    if x <= 0.0:
        return 0.0, 0.0
    return law_force(law_x, law_y, law_n, k, x)


@numba.njit(cache=True)
def _spring_energy(law_x, law_y, law_n, k, x):
    return law_energy(law_x, law_y, law_n, k, x) if x > 0.0 else 0.0


@numba.njit(cache=True)
def maxwell_damper_update(law_x, law_y, law_n, k, linear, stiffness, c, dt, e_plus, e_d):
    """Damper elongation after one step of c de_d/dt = F_s(e+ - e_d) with e+ held [m]."""
    if e_plus <= e_d:
        return e_d  # slack spring: no force moves the damper
    if linear:
        return e_plus + (e_d - e_plus) * math.exp(-stiffness * dt / c)
    lo, hi = e_d, e_plus  # g(x) = c (x - e_d) - dt F_s(e+ - x) is increasing, g(lo) < 0 < g(hi)
    x = e_d
    for _ in range(60):
        f, slope = _spring(law_x, law_y, law_n, k, e_plus - x)
        g = c * (x - e_d) - dt * f
        if g > 0.0:
            hi = x
        else:
            lo = x
        step = x - g / (c + dt * slope)
        if not (lo < step < hi):
            step = 0.5 * (lo + hi)
        if abs(step - x) <= 1e-15 * max(abs(x), 1e-3):
            return step
        x = step
    return x


@numba.njit(cache=True)
def _evaluate_row(time, dt, xpos, xmat, cvel, subtree_com, rootid, law_x, law_y, law_n, i_par,
                  f_par, points, state, next_state, out, r, p, v):
    """Length, tension, trial state and outputs of belt r (p, v: scratch). Returns 0 or r + 1."""
    n = i_par[r, N_POINTS]
    for j in range(n):
        b = i_par[r, BODY0 + j]
        point_world(xpos, xmat, b, points[r, j], p[j])
        point_velocity(cvel, subtree_com, rootid, b, p[j], v[j])
    length, rate = 0.0, 0.0
    ux, uy, uz = 0.0, 0.0, 0.0
    for j in range(n - 1):
        dx, dy, dz = p[j + 1, 0] - p[j, 0], p[j + 1, 1] - p[j, 1], p[j + 1, 2] - p[j, 2]
        seg = math.sqrt(dx * dx + dy * dy + dz * dz)
        if seg < MIN_SEGMENT:
            return r + 1
        ux, uy, uz = dx / seg, dy / seg, dz / seg
        length += seg
        rate += (ux * (v[j + 1, 0] - v[j, 0]) + uy * (v[j + 1, 1] - v[j, 1])
                 + uz * (v[j + 1, 2] - v[j, 2]))
    slack = f_par[r, SLACK]
    e = length - slack
    e_plus = max(e, 0.0)
    e_d = state[r, E_D]
    for c in range(STATE_SIZE):
        next_state[r, c] = state[r, c]
    out[r, OUT_LENGTH], out[r, OUT_ELONGATION], out[r, OUT_RATE] = length, e, rate
    out[r, OUT_STRAIN], out[r, OUT_DAMPER] = e / slack, e_d
    out[r, OUT_DISSIPATED] = state[r, DISSIPATED]
    out[r, OUT_RUPTURED] = state[r, RUPTURED]
    out[r, OUT_RUPTURE_TIME] = state[r, RUPTURE_TIME]
    out[r, OUT_RUPTURE_FORCE] = state[r, RUPTURE_FORCE]
    for c in (OUT_TENSION, OUT_BELT, OUT_MAXWELL, OUT_STORED, OUT_FX, OUT_FY, OUT_FZ):
        out[r, c] = 0.0
    if state[r, RUPTURED] != 0.0:
        return 0
    elastic, stored, damping = 0.0, 0.0, 0.0
    if e > 0.0:
        elastic = law_force(law_x, law_y, law_n, i_par[r, LAW], e)[0]
        stored = law_energy(law_x, law_y, law_n, i_par[r, LAW], e)
        damping = f_par[r, DAMPING] * rate
    maxwell, absorbed = 0.0, 0.0
    ks = i_par[r, SPRING_LAW]
    if ks >= 0:
        maxwell = _spring(law_x, law_y, law_n, ks, e_plus - e_d)[0]
        before = _spring_energy(law_x, law_y, law_n, ks, e_plus - e_d)
        e_d_next = maxwell_damper_update(law_x, law_y, law_n, ks, i_par[r, SPRING_LINEAR] != 0,
                                         f_par[r, MAXWELL_K], f_par[r, MAXWELL_DAMPING], dt,
                                         e_plus, e_d)
        next_state[r, E_D] = e_d_next
        absorbed = before - _spring_energy(law_x, law_y, law_n, ks, e_plus - e_d_next)
        stored += before
    damping = max(damping, -(elastic + maxwell))  # the damper may slacken the belt, not push
    tension = elastic + damping + maxwell
    if tension > f_par[r, FAILURE]:
        next_state[r, RUPTURED], next_state[r, RUPTURE_TIME] = 1.0, time
        next_state[r, RUPTURE_FORCE] = tension
        next_state[r, E_D] = e_d
        next_state[r, DISSIPATED] = state[r, DISSIPATED] + stored  # released by the rupture
        out[r, OUT_RUPTURED], out[r, OUT_RUPTURE_TIME] = 1.0, time
        out[r, OUT_RUPTURE_FORCE] = tension
        out[r, OUT_DISSIPATED] = next_state[r, DISSIPATED]
        return 0
    next_state[r, DISSIPATED] = state[r, DISSIPATED] + damping * rate * dt + absorbed
    out[r, OUT_TENSION], out[r, OUT_BELT], out[r, OUT_MAXWELL] = tension, elastic + damping, maxwell
    out[r, OUT_STORED] = stored
    out[r, OUT_FX], out[r, OUT_FY], out[r, OUT_FZ] = -tension * ux, -tension * uy, -tension * uz
    return 0


@numba.njit(cache=True)
def _rupture_groups(time, f_par, i_par, state, next_state, out):
    """Rupture every member of a group whose resultant insertion force exceeds its failure."""
    n = i_par.shape[0]
    for r in range(n):
        g = i_par[r, GROUP]
        if g < 0:
            continue
        first = True
        for q in range(r):
            if i_par[q, GROUP] == g:
                first = False
        if not first:
            continue
        fx, fy, fz = 0.0, 0.0, 0.0
        for q in range(r, n):
            if i_par[q, GROUP] == g:
                fx, fy, fz = fx + out[q, OUT_FX], fy + out[q, OUT_FY], fz + out[q, OUT_FZ]
        resultant = math.sqrt(fx * fx + fy * fy + fz * fz)
        if resultant <= f_par[r, GROUP_FAILURE]:
            continue
        for q in range(r, n):
            if i_par[q, GROUP] != g or next_state[q, RUPTURED] != 0.0:
                continue
            next_state[q, RUPTURED], next_state[q, RUPTURE_TIME] = 1.0, time
            next_state[q, RUPTURE_FORCE] = resultant
            next_state[q, E_D] = state[q, E_D]
            next_state[q, DISSIPATED] = state[q, DISSIPATED] + out[q, OUT_STORED]
            out[q, OUT_RUPTURED], out[q, OUT_RUPTURE_TIME] = 1.0, time
            out[q, OUT_RUPTURE_FORCE] = resultant
            out[q, OUT_DISSIPATED] = next_state[q, DISSIPATED]
            for c in (OUT_TENSION, OUT_BELT, OUT_MAXWELL, OUT_STORED, OUT_FX, OUT_FY, OUT_FZ):
                out[q, c] = 0.0


@numba.njit(cache=True)
def belt_forces(time, dt, xpos, xmat, xipos, cvel, subtree_com, rootid, law_x, law_y, law_n,
                i_par, f_par, points, state, next_state, out, xfrc):
    """Add every belt's loads to ``xfrc`` (world wrenches about the body COMs).

    Parameters
    ----------
    time, dt : float
        Time at the start of the step [s] (stamps ruptures) and the step [s].
    xpos, xmat, xipos, cvel, subtree_com, rootid : ndarray
        MuJoCo's arrays after ``mj_step1`` (see :mod:`legsim.forces.bodies`).
    law_x, law_y, law_n : ndarray
        The law pool (elongation [m] -> force [N]).
    i_par, f_par, points, state, next_state, out : ndarray
        The arrays of a :class:`BeltTable`; ``next_state`` and ``out`` are written.
    xfrc : (nbody, 6) ndarray
        Accumulates [force; torque] [N, N m].

    Returns
    -------
    int
        0, or 1 + the row of a belt with a zero-length segment.
    """
    n = i_par.shape[0]
    p = np.empty((MAX_PATH_POINTS, 3))
    v = np.empty((MAX_PATH_POINTS, 3))
    for r in range(n):
        status = _evaluate_row(time, dt, xpos, xmat, cvel, subtree_com, rootid, law_x, law_y,
                               law_n, i_par, f_par, points, state, next_state, out, r, p, v)
        if status != 0:
            return status
    _rupture_groups(time, f_par, i_par, state, next_state, out)
    for r in range(n):
        tension = out[r, OUT_TENSION]
        if tension == 0.0:
            continue
        m = i_par[r, N_POINTS]
        for j in range(m):
            point_world(xpos, xmat, i_par[r, BODY0 + j], points[r, j], p[j])
        for j in range(m - 1):
            dx, dy, dz = p[j + 1, 0] - p[j, 0], p[j + 1, 1] - p[j, 1], p[j + 1, 2] - p[j, 2]
            scale = tension / math.sqrt(dx * dx + dy * dy + dz * dz)
            fx, fy, fz = scale * dx, scale * dy, scale * dz
            apply_point_force(xipos, xfrc, i_par[r, BODY0 + j], p[j], fx, fy, fz)
            apply_point_force(xipos, xfrc, i_par[r, BODY0 + j + 1], p[j + 1], -fx, -fy, -fz)
    return 0


def _elongation_table(law, slack):
    """(elongation [m], force [N]) of a belt law; a strain law is rescaled by the slack."""
    in_strain = law.dimensions()[0] == "strain"
    top = TABLE_TOP_STRAIN if in_strain else TABLE_TOP_STRAIN * slack
    if law.kind.value not in ("linear", "table"):
        lo = 0.0  # the first x at which the law reaches TABLE_TOP_FORCE, by bisection
        if law.evaluate(top) > TABLE_TOP_FORCE:
            for _ in range(60):
                mid = 0.5 * (lo + top)
                lo, top = (mid, top) if law.evaluate(mid) < TABLE_TOP_FORCE else (lo, mid)
    x, y = law.table(0.0, top)
    return (x * slack if in_strain else x), y


class BeltTable:
    """Parameter, state and output arrays of every ligament and muscle of a built model.

    Rows are ``ligament_<name>`` then ``muscle_<name>`` (``names``). ``out`` columns (SI):

    ==================== =============================================================
    OUT_TENSION          total tension T = belt + Maxwell [N], >= 0
    OUT_BELT             belt part (law + damping while taut) [N]
    OUT_MAXWELL          Maxwell part F_s(e+ - e_d) [N]
    OUT_LENGTH           path length L [m]
    OUT_ELONGATION       e = L - slack [m] (negative when slack)
    OUT_RATE             de/dt [m/s]
    OUT_STRAIN           e / slack
    OUT_DAMPER           Maxwell damper elongation e_d at the step's start [m]
    OUT_STORED           stored elastic energy [J]
    OUT_DISSIPATED       energy dissipated so far [J]
    OUT_RUPTURED         1.0 once ruptured (in this step or before), else 0.0
    OUT_RUPTURE_TIME     time of the rupture [s] (0 before)
    OUT_RUPTURE_FORCE    tension (ligament) or group resultant (Achilles) at rupture [N]
    OUT_FX, _FY, _FZ     force on the insertion body at the insertion, world frame [N]
    ==================== =============================================================
    """

    OUT_STORED_COLUMN = OUT_STORED
    OUT_DISSIPATED_COLUMN = OUT_DISSIPATED

    def __init__(self, built, pool):
        model = built.model
        rows = [(f"ligament_{n}", n, b) for n, b in model.ligaments.items()]
        rows += [(f"muscle_{n}", n, b) for n, b in model.muscles.items()]
        members = model.achilles.members if model.achilles is not None else []
        self.names = [row[0] for row in rows]
        self.i_par = np.full((len(rows), I_SIZE), -1, dtype=np.int64)
        self.f_par = np.zeros((len(rows), F_SIZE))
        self.points = np.zeros((len(rows), MAX_PATH_POINTS, 3))
        for r, (label, name, belt) in enumerate(rows):
            path = belt.path()
            if len(path) > MAX_PATH_POINTS:
                raise ValueError(f"{label}: {len(path)} path points, at most {MAX_PATH_POINTS}")
            slack = float(belt.slack_length.si)
            self.i_par[r, N_POINTS] = len(path)
            self.i_par[r, LAW] = pool.add(*_elongation_table(belt.law, slack))
            for j, a in enumerate(path):
                self.i_par[r, BODY0 + j] = built.body_ids[a.body]
                self.points[r, j] = built.body_point(a.body, a.point.si)
            self.i_par[r, SPRING_LINEAR] = 0
            self.f_par[r, SLACK] = slack
            self.f_par[r, DAMPING] = 0.0 if belt.damping is None else belt.damping.si
            self.f_par[r, FAILURE] = np.inf if belt.failure_force is None else \
                belt.failure_force.si
            self.f_par[r, GROUP_FAILURE] = np.inf
            if belt.maxwell is not None:
                x, y = _elongation_table(belt.maxwell.spring, slack)
                self.i_par[r, SPRING_LAW] = pool.add(x, y)
                if belt.maxwell.spring.kind.value == "linear":
                    self.i_par[r, SPRING_LINEAR] = 1
                    self.f_par[r, MAXWELL_K] = (y[-1] - y[0]) / (x[-1] - x[0])
                self.f_par[r, MAXWELL_DAMPING] = belt.maxwell.damping.si
            if label.startswith("muscle_") and name in members:
                self.i_par[r, GROUP] = 0
                self.f_par[r, GROUP_FAILURE] = model.achilles.failure_force.si
        self.state = np.zeros((len(rows), STATE_SIZE))
        self.next_state = np.zeros_like(self.state)
        self.out = np.zeros((len(rows), OUT_SIZE))

    def row(self, name: str) -> int:
        """Row of ``ligament_<name>`` or ``muscle_<name>``."""
        return self.names.index(name)

    def newly_ruptured(self) -> list[str]:
        """Belts that rupture in the trial step (call before ``commit``: each is named once)."""
        fresh = (self.next_state[:, RUPTURED] != 0.0) & (self.state[:, RUPTURED] == 0.0)
        return [self.names[r] for r in np.flatnonzero(fresh)]

    def commit(self):
        """Accept the trial state of the step just taken."""
        self.state[:] = self.next_state

