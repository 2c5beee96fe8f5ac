"""Belts: ligaments and muscles as tension-only polylines with a Maxwell element in parallel.

::

    origin o---->----o via ---->---- ... o insertion     segment j pulls its proximal end with
      (body 0)  u_0   (body 1)  u_1        (body n)       +T u_j and its distal end with -T u_j

    T = max(F_b + F_m, 0),  F_b = law(e) + c de/dt  (e > 0; exactly 0 otherwise)
                            F_m = F_s(e+ - e_d)     spring F_s in series with damper c_m

e = L - L0 (L the path length, L0 the slack); the Maxwell branch acts on e+ = max(L - L0m, 0)
beyond its own slack L0m (the belt's unless the model gives one: a muscle-tendon path is taut, and
its Maxwell branch loads, before the passive fibres stiffen). Laws in strain are rescaled to
elongation once, here. The Maxwell spring is tension-only (F_s = 0 for a negative argument): a
slack belt never pushes; damping may slacken a belt, never push it. The damper c_m de_d/dt = F_m is
integrated once per step with e+ held: exactly for a linear spring (e_d -> e+ + (e_d - e+)
exp(-k dt / c_m)), by implicit Euler (safeguarded Newton) otherwise. While the spring is slack
(e+ < e_d) the damper recovers toward e+ force-free at the spring's initial rate, as tissue does
after unloading (a damper that never shortened would leave the branch slack after any earlier
stretch, e.g. of the positioning phase). A step's force uses the committed e_d, so a held
elongation relaxes exactly as k x exp(-t k / c_m).

Energies: stored = belt law integral to e + spring integral to e+ - e_d (> 0); dissipated (in the
state) = damping work + the spring energy the damper absorbs each step + what a rupture releases.
Rupture: a belt whose tension exceeds its failure force, or all members of a tendon group (the
Achilles) when their resultant at the insertion exceeds the group's, carry zero from that step on.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from legsim.forces.bodies import apply_point_force, point_velocity, point_world
from legsim.forces.compile_options import HELPER, KERNEL
from legsim.forces.laws import law_energy, law_force
from legsim.forces.registry import Columns, Family

MAX_PATH_POINTS = 8  # origin, vias and insertion of one belt
MIN_SEGMENT = 1e-9  # [m] a shorter segment has no direction: the kernel stops and names it
#: analytic laws are tabulated up to this force [N] or strain, whichever comes first
TABLE_TOP_FORCE, TABLE_TOP_STRAIN = 1.0e4, 1.0

I_PAR = Columns("i_par", ("N_POINTS", 1, "1", "path points (origin, vias, insertion)"),
                ("LAW", 1, "1", "law row of the belt law (in elongation)"),
                ("SPRING_LAW", 1, "1", "law row of the Maxwell spring (-1: none)"),
                ("SPRING_LINEAR", 1, "1", "1: the Maxwell spring is linear"),
                ("GROUP", 1, "1", "tendon group (-1: none)"),
                ("BODY0", MAX_PATH_POINTS, "1", "MuJoCo body of each path point"))
F_PAR = Columns("f_par", ("SLACK", 1, "m", "slack length L0"), ("DAMPING", 1, "N s/m", "c"),
                ("MAXWELL_DAMPING", 1, "N s/m", "c_m"),
                ("MAXWELL_K", 1, "N/m", "Maxwell spring stiffness (linear spring)"),
                ("FAILURE", 1, "N", "failure tension (0: none)"),
                ("GROUP_FAILURE", 1, "N", "the group's failure resultant"),
                ("MAXWELL_SLACK", 1, "m", "slack of the Maxwell branch L0m"))
STATE = Columns("state", ("E_D", 1, "m", "damper elongation e_d"),
                ("DISSIPATED", 1, "J", "dissipated so far"),
                ("RUPTURED", 1, "1", "1.0 once ruptured"), ("RUPTURE_TIME", 1, "s", "when"),
                ("RUPTURE_FORCE", 1, "N", "own tension, or the group's resultant, then"),
                ("LONGEST", 1, "m", "longest L of any step and of the relaxed pose"),
                ("HIGHEST", 1, "N", "highest tension of any step (against its failure force)"),
                ("GROUP_HIGHEST", 1, "N", "highest resultant of its tendon group (0: none)"))
OUT = Columns("out", ("TENSION", 1, "N", "total tension, >= 0"),
              ("BELT", 1, "N", "belt part (law + damping)"), ("MAXWELL", 1, "N", "Maxwell part"),
              ("LENGTH", 1, "m", "path length L"),
              ("ELONGATION", 1, "m", "e = L - L0 (< 0 when slack)"),
              ("RATE", 1, "m/s", "de/dt"), ("STRAIN", 1, "1", "e / L0"),
              ("DAMPER", 1, "m", "damper elongation e_d"),
              ("STORED", 1, "J", "stored energy (``with_energy`` steps)"),
              ("DISSIPATED", 1, "J", "dissipated so far"),
              ("RUPTURED", 1, "1", "1.0 once ruptured"), ("RUPTURE_TIME", 1, "s", "0 before"),
              ("RUPTURE_FORCE", 1, "N", "own tension, or the group's resultant; 0 before"),
              ("FX", 1, "N", "force on the insertion body, world x"),
              ("FY", 1, "N", "world y"), ("FZ", 1, "N", "world z"))
N_POINTS, LAW, SPRING_LAW, SPRING_LINEAR, GROUP, BODY0 = (
    I_PAR.N_POINTS, I_PAR.LAW, I_PAR.SPRING_LAW, I_PAR.SPRING_LINEAR, I_PAR.GROUP, I_PAR.BODY0)
I_SIZE = I_PAR.size
SLACK, DAMPING, MAXWELL_DAMPING, MAXWELL_K, FAILURE, GROUP_FAILURE, MAXWELL_SLACK = (
    F_PAR.SLACK, F_PAR.DAMPING, F_PAR.MAXWELL_DAMPING, F_PAR.MAXWELL_K, F_PAR.FAILURE,
    F_PAR.GROUP_FAILURE, F_PAR.MAXWELL_SLACK)
F_SIZE = F_PAR.size
E_D, DISSIPATED, RUPTURED, RUPTURE_TIME, RUPTURE_FORCE, LONGEST, HIGHEST, GROUP_HIGHEST = (
    STATE.E_D, STATE.DISSIPATED, STATE.RUPTURED, STATE.RUPTURE_TIME, STATE.RUPTURE_FORCE,
    STATE.LONGEST, STATE.HIGHEST, STATE.GROUP_HIGHEST)
STATE_SIZE = STATE.size
(OUT_TENSION, OUT_BELT, OUT_MAXWELL, OUT_LENGTH, OUT_ELONGATION, OUT_RATE, OUT_STRAIN,
 OUT_DAMPER, OUT_STORED, OUT_DISSIPATED, OUT_RUPTURED, OUT_RUPTURE_TIME, OUT_RUPTURE_FORCE,
 OUT_FX, OUT_FY, OUT_FZ) = (getattr(OUT, name) for name, *_ in OUT.entries)
OUT_SIZE = OUT.size


@numba.njit(**HELPER)
def _damper_step(law_x, law_y, law_n, k, linear, stiffness, c, dt, e_plus, e_d):
    """Damper elongation [m] after one step of c de_d/dt = F_s(e+ - e_d), e+ held."""
    if linear or e_plus <= e_d:  # a slack spring pulls nothing: the damper recovers at its rate
        return e_plus + (e_d - e_plus) * math.exp(-stiffness * dt / c)
    lo, hi, x = e_d, e_plus, e_d  # g(x) = c (x - e_d) - dt F_s(e+ - x): g(lo) < 0 < g(hi)
    for _ in range(60):
        f, slope = law_force(law_x, law_y, law_n, k, e_plus - x)
        g = c * (x - e_d) - dt * f
        if g == 0.0:
            return x
        if g > 0.0:
            hi = x
        else:
            lo = x
        step = x - g / (c + dt * slope)
        if not lo <= step <= hi:
            step = 0.5 * (lo + hi)
        if abs(step - x) <= 1e-15 * max(abs(x), 1e-3):
            return step
        x = step
    return x


@numba.njit(**HELPER)
def _stored_energy(law_x, law_y, law_n, i_par, r, e, stretch):
    """Belt law integral to e plus Maxwell spring integral to ``stretch`` [J]."""
    stored = law_energy(law_x, law_y, law_n, i_par[r, LAW], e) if e > 0.0 else 0.0
    if i_par[r, SPRING_LAW] >= 0 and stretch > 0.0:
        stored += law_energy(law_x, law_y, law_n, i_par[r, SPRING_LAW], stretch)
    return stored


@numba.njit(**HELPER)
def _rupture(time, criterion, released, r, state, next_state, out):
    """Mark row r ruptured in the trial state; its stored energy counts as dissipated."""
    next_state[r, RUPTURED], next_state[r, RUPTURE_TIME] = 1.0, time
    next_state[r, RUPTURE_FORCE], next_state[r, E_D] = criterion, state[r, E_D]
    next_state[r, DISSIPATED] = state[r, DISSIPATED] + released
    out[r, OUT_RUPTURED], out[r, OUT_RUPTURE_TIME] = 1.0, time
    out[r, OUT_RUPTURE_FORCE], out[r, OUT_DISSIPATED] = criterion, next_state[r, DISSIPATED]
    for c in (OUT_TENSION, OUT_BELT, OUT_MAXWELL, OUT_STORED, OUT_FX, OUT_FY, OUT_FZ):
        out[r, c] = 0.0


@numba.njit(**HELPER)
def _evaluate_row(time, dt, with_energy, xpos, xmat, cvel, subtree_com, rootid, law_x, law_y,
                  law_n, i_par, f_par, points, state, next_state, out, r, p, v):
    """Tension, trial state and outputs of belt r (p, v: scratch). Returns 0 or r + 1."""
    n = i_par[r, N_POINTS]
    for j in range(n):
        point_world(xpos, xmat, i_par[r, BODY0 + j], points[r, j], p[j])
        point_velocity(cvel, subtree_com, rootid, i_par[r, BODY0 + j], p[j], v[j])
    length, rate, ux, uy, uz = 0.0, 0.0, 0.0, 0.0, 0.0
    for j in range(n - 1):
        dx, dy, dz = p[j + 1, 0] - p[j, 0], p[j + 1, 1] - p[j, 1], p[j + 1, 2] - p[j, 2]
        seg = math.sqrt(dx * dx + dy * dy + dz * dz)
        if seg < MIN_SEGMENT:
            return r + 1
        ux, uy, uz = dx / seg, dy / seg, dz / seg
        length += seg
        rate += (ux * (v[j + 1, 0] - v[j, 0]) + uy * (v[j + 1, 1] - v[j, 1])
                 + uz * (v[j + 1, 2] - v[j, 2]))
    e = length - f_par[r, SLACK]
    e_plus, e_d = max(length - f_par[r, MAXWELL_SLACK], 0.0), state[r, E_D]  # Maxwell's own e+
    for c in range(state.shape[1]):  # element by element: no broadcast check to compile
        next_state[r, c] = state[r, c]
    next_state[r, LONGEST] = max(state[r, LONGEST], length)  # proves which laws a run never read
    out[r, OUT_LENGTH], out[r, OUT_ELONGATION], out[r, OUT_RATE] = length, e, rate
    out[r, OUT_STRAIN], out[r, OUT_DAMPER] = e / f_par[r, SLACK], e_d
    for c_out, c_state in ((OUT_RUPTURED, RUPTURED), (OUT_RUPTURE_TIME, RUPTURE_TIME),
                           (OUT_RUPTURE_FORCE, RUPTURE_FORCE), (OUT_DISSIPATED, DISSIPATED)):
        out[r, c_out] = state[r, c_state]
    for c in (OUT_TENSION, OUT_BELT, OUT_MAXWELL, OUT_FX, OUT_FY, OUT_FZ):
        out[r, c] = 0.0
    if state[r, RUPTURED] != 0.0:
        out[r, OUT_STORED] = 0.0
        return 0
    elastic, damping, maxwell, absorbed = 0.0, 0.0, 0.0, 0.0
    if e > 0.0:
        elastic = law_force(law_x, law_y, law_n, i_par[r, LAW], e)[0]
        damping = f_par[r, DAMPING] * rate
    ks = i_par[r, SPRING_LAW]
    if ks >= 0:  # a slack spring pulls nothing while its damper recovers
        linear, k = i_par[r, SPRING_LINEAR] != 0, f_par[r, MAXWELL_K]
        next_state[r, E_D] = _damper_step(law_x, law_y, law_n, ks, linear, k,
                                          f_par[r, MAXWELL_DAMPING], dt, e_plus, e_d)
        if e_plus > e_d:
            stretch = e_plus - e_d
            maxwell = k * stretch if linear else law_force(law_x, law_y, law_n, ks, stretch)[0]
            rest = e_plus - next_state[r, E_D]  # the damper's work, e+ held: spring energy lost
            absorbed = (0.5 * k * (stretch - rest) * (stretch + rest) if linear else
                        law_energy(law_x, law_y, law_n, ks, stretch)
                        - law_energy(law_x, law_y, law_n, ks, rest))
    tension = elastic + damping + maxwell
    if tension < 0.0:  # damping may slacken the belt, never push
        damping, tension = -(elastic + maxwell), 0.0
    next_state[r, HIGHEST] = max(state[r, HIGHEST], tension)  # the tension failure is read with
    if tension > f_par[r, FAILURE]:
        released = _stored_energy(law_x, law_y, law_n, i_par, r, e, e_plus - e_d)
        _rupture(time, tension, released, r, state, next_state, out)
        return 0
    next_state[r, DISSIPATED] = state[r, DISSIPATED] + damping * rate * dt + absorbed
    out[r, OUT_TENSION], out[r, OUT_BELT], out[r, OUT_MAXWELL] = tension, elastic + damping, maxwell
    out[r, OUT_FX], out[r, OUT_FY], out[r, OUT_FZ] = -tension * ux, -tension * uy, -tension * uz
    if with_energy:
        out[r, OUT_STORED] = _stored_energy(law_x, law_y, law_n, i_par, r, e, e_plus - e_d)
    return 0


@numba.njit(**HELPER)
def _rupture_groups(time, law_x, law_y, law_n, i_par, f_par, state, next_state, out):
    """Rupture every member of a group whose resultant insertion force exceeds its failure."""
    n = i_par.shape[0]
    groups = 0
    for q in range(n):  # a loop, not i_par[:, GROUP].max(): less code to compile
        groups = max(groups, i_par[q, GROUP] + 1)
    for g in range(groups):
        fx, fy, fz, failure = 0.0, 0.0, 0.0, math.inf
        for q in range(n):
            if i_par[q, GROUP] == g:
                fx, fy, fz = fx + out[q, OUT_FX], fy + out[q, OUT_FY], fz + out[q, OUT_FZ]
                failure = f_par[q, GROUP_FAILURE]
        resultant = math.sqrt(fx * fx + fy * fy + fz * fz)
        for q in range(n):
            if i_par[q, GROUP] == g:
                next_state[q, GROUP_HIGHEST] = max(state[q, GROUP_HIGHEST], resultant)
            if resultant > failure and i_par[q, GROUP] == g and next_state[q, RUPTURED] == 0.0:
                e, length = out[q, OUT_ELONGATION], out[q, OUT_LENGTH]
                stretch = max(length - f_par[q, MAXWELL_SLACK], 0.0) - state[q, E_D]
                released = _stored_energy(law_x, law_y, law_n, i_par, q, e, stretch)
                _rupture(time, resultant, released, q, state, next_state, out)


@numba.njit(**KERNEL)
def belt_forces(time, dt, xpos, xmat, xipos, cvel, subtree_com, rootid, law_x, law_y, law_n,
                i_par, f_par, points, state, next_state, out, xfrc, work, with_energy=True):
    """Add every belt's loads to ``xfrc``; write the trial state and the outputs.

    Parameters
    ----------
    time, dt : float
        Time at the start of the step [s] (stamps a rupture) and the step [s].
    xpos, xmat, xipos, cvel, subtree_com, rootid : ndarray
        MuJoCo's arrays after ``mj_step1`` (see :mod:`legsim.forces.bodies`).
    law_x, law_y, law_n : ndarray
        The law pool (elongation [m] -> force [N]).
    i_par, f_par, points, state, next_state, out : ndarray
        The arrays of a :class:`BeltTable`.
    xfrc : (nbody, 6) ndarray
        World wrenches [force; torque] about each body's COM [N, N m]; added to.
    work : (2 MAX_PATH_POINTS, 3) ndarray
        Scratch: the path points and their velocities (world).
    with_energy : bool
        Write the stored-energy column (recorded steps); dissipation is accumulated always.

    Returns
    -------
    int
        0, or 1 + the row of a belt with a zero-length segment.
    """
    p, v = work[0:MAX_PATH_POINTS], work[MAX_PATH_POINTS:2 * MAX_PATH_POINTS]
    for r in range(i_par.shape[0]):
        status = _evaluate_row(time, dt, with_energy, xpos, xmat, cvel, subtree_com, rootid,
                               law_x, law_y, law_n, i_par, f_par, points, state, next_state, out,
                               r, p, v)
        if status != 0:
            return status
    _rupture_groups(time, law_x, law_y, law_n, i_par, f_par, state, next_state, out)
    for r in range(i_par.shape[0]):
        tension = out[r, OUT_TENSION]
        if tension == 0.0:
            continue
        for j in range(i_par[r, N_POINTS]):
            point_world(xpos, xmat, i_par[r, BODY0 + j], points[r, j], p[j])
        for j in range(i_par[r, N_POINTS] - 1):
            dx, dy, dz = p[j + 1, 0] - p[j, 0], p[j + 1, 1] - p[j, 1], p[j + 1, 2] - p[j, 2]
            scale = tension / math.sqrt(dx * dx + dy * dy + dz * dz)
            apply_point_force(xipos, xfrc, i_par[r, BODY0 + j], p[j],
                              scale * dx, scale * dy, scale * dz)
            apply_point_force(xipos, xfrc, i_par[r, BODY0 + j + 1], p[j + 1],
                              -scale * dx, -scale * dy, -scale * dz)
    return 0


def _elongation_table(law, slack):
    """(elongation [m], force [N]) table of a belt law; a strain law is rescaled by ``slack``."""
    in_strain = law.dimensions()[0] == "strain"
    top = TABLE_TOP_STRAIN * (1.0 if in_strain else slack)
    grid = np.linspace(0.0, top, 2001)
    over = law.evaluate(grid) > TABLE_TOP_FORCE
    x, y = law.table(0.0, grid[np.argmax(over)] if over.any() else top)
    return (x * slack if in_strain else x), y


def belt_parameters(belt):
    """``(law, spring, values)`` of one ligament or muscle of the model file: the (elongation
    [m], force [N]) tables of its law and of its Maxwell spring (None without one), and its
    ``f_par`` values by column (all but ``GROUP_FAILURE``)."""
    slack = float(belt.slack_length.si)
    values = {SLACK: slack, DAMPING: 0.0 if belt.damping is None else belt.damping.si,
              FAILURE: getattr(belt.failure_force, "si", np.inf),  # None: never
              MAXWELL_SLACK: slack, MAXWELL_K: 0.0, MAXWELL_DAMPING: 0.0}
    spring = None
    if belt.maxwell is not None:
        if belt.maxwell.slack_length is not None:
            values[MAXWELL_SLACK] = belt.maxwell.slack_length.si
        # a spring law in strain is a strain of the branch's own slack length
        x, y = spring = _elongation_table(belt.maxwell.spring, values[MAXWELL_SLACK])
        linear = belt.maxwell.spring.kind.value == "linear"
        # the whole slope of a linear spring; a nonlinear one recovers at its initial slope
        values[MAXWELL_K] = ((y[-1] - y[0]) / (x[-1] - x[0]) if linear else
                             (y[1] - y[0]) / (x[1] - x[0]))
        values[MAXWELL_DAMPING] = belt.maxwell.damping.si
    return _elongation_table(belt.law, slack), spring, values


#: the model file's belt sections and the prefix of their rows' names
BELT_SECTIONS = {"ligaments": "ligament", "muscles": "muscle"}


def belt_name(section: str, name: str) -> str:
    """The table row name of belt ``name`` of model section ``section`` (``"ligaments"``)."""
    return f"{BELT_SECTIONS[section]}_{name}"


class BeltTable:
    """Parameter, state and output arrays of every ligament and muscle of a built model.

    Rows ``names`` are ``ligament_<name>``, then ``muscle_<name>`` (:func:`belt_name`);
    ``points`` (n, MAX_PATH_POINTS, 3): each path point in its body's frame [m]; ``work``
    (2 MAX_PATH_POINTS, 3): the kernel's scratch rows.
    """

    OUT_STORED_COLUMN = OUT_STORED
    OUT_DISSIPATED_COLUMN = OUT_DISSIPATED

    def __init__(self, built, pool):
        model = built.model
        rows = [(belt_name(section, n), b) for section in BELT_SECTIONS
                for n, b in getattr(model, section).items()]
        members = {belt_name("muscles", n)
                   for n in (model.achilles.members if model.achilles else [])}
        self.names = [label for label, _ in rows]
        self.i_par = np.full((len(rows), I_SIZE), -1, dtype=np.int64)
        self.f_par = np.zeros((len(rows), F_SIZE))
        self.points = np.zeros((len(rows), MAX_PATH_POINTS, 3))
        for r, (label, belt) in enumerate(rows):
            path = belt.path()
            if len(path) > MAX_PATH_POINTS:
                raise ValueError(f"{label}: {len(path)} path points, at most {MAX_PATH_POINTS}")
            law, spring, values = belt_parameters(belt)
            self.i_par[r, N_POINTS] = len(path)
            self.i_par[r, LAW] = pool.add(*law)
            for j, a in enumerate(path):
                self.i_par[r, BODY0 + j] = built.body_ids[a.body]
                self.points[r, j] = built.body_point(a.body, a.point.si)
            for column, value in values.items():
                self.f_par[r, column] = value
            self.f_par[r, GROUP_FAILURE] = np.inf
            self.i_par[r, SPRING_LINEAR] = int(belt.maxwell is not None
                                               and belt.maxwell.spring.kind.value == "linear")
            if spring is not None:
                self.i_par[r, SPRING_LAW] = pool.add(*spring)
            if label in members:
                self.i_par[r, GROUP] = 0
                self.f_par[r, GROUP_FAILURE] = model.achilles.failure_force.si
        self.state = np.zeros((len(rows), STATE_SIZE))
        self.next_state = np.zeros_like(self.state)
        self.out = np.zeros((len(rows), OUT_SIZE))
        self.work = np.zeros((2 * MAX_PATH_POINTS, 3))

    def newly_ruptured(self) -> list[str]:
        """Belts that rupture in the trial step (ask before ``commit``: each is named once)."""
        fresh = (self.next_state[:, RUPTURED] != 0.0) & (self.state[:, RUPTURED] == 0.0)
        return [self.names[r] for r in np.flatnonzero(fresh)]

    def commit(self):
        """Accept the trial state of the step just taken."""
        self.state[:] = self.next_state


#: this family in the registry (:mod:`legsim.forces.registry`)
_BELT = "belt {name}"
#: the raw channels of each belt (registry: ``Export``)
EXPORTS = (
    OUT.export("{name}_tension_N", "TENSION", "N", "belt + Maxwell tension, >= 0", _BELT,
               sign="+ tension"),
    OUT.export("{name}_belt_N", "BELT", "N", "belt (law) part", _BELT, sign="+ tension"),
    OUT.export("{name}_maxwell_N", "MAXWELL", "N", "Maxwell part", _BELT, sign="+ tension"),
    OUT.export("{name}_elongation_m", "ELONGATION", "m", "length minus slack length (< 0: slack)",
               _BELT, sign="+ longer than slack"),
)

FAMILY = Family(
    name="belt",
    attribute="belts",
    table=BeltTable,
    kernel=belt_forces,
    arguments=("time", "dt", "xpos", "xmat", "xipos", "cvel", "subtree_com", "rootid", "law_x",
               "law_y", "law_n", ".i_par", ".f_par", ".points", ".state", ".next_state", ".out",
               "xfrc", ".work", "with_energy"),
    columns=(I_PAR, F_PAR, STATE, OUT),
    exports=EXPORTS,
    failure="belt {element}: a path segment has zero length",
)
