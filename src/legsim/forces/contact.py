"""What plane and ellipsoid contacts share: the characteristic's columns, the ellipsoid pose, the
normal force under hysteresis, the friction, the force-point bookkeeping, the parameter rows.

Both contact families (``contact_plane``, ``contact_ellipsoid``) evaluate the same normal law
and friction at a penetration, a rate and a force point that their own geometry finds; the
steps are listed in their module docstrings, the laws here.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from legsim.forces.compile_options import KERNEL
from legsim.forces.hysteresis import hysteretic_energies, hysteretic_force
from legsim.forces.laws import law_energy, law_force
from legsim.forces.registry import Columns

#: the float parameters of a contact characteristic (both families), from ``characteristic_row``
F_PAR = Columns("f_par", ("SLOPE", 1, "N/m", "unloading slope"),
                ("ELASTIC_LIMIT", 1, "m", "elastic limit of the hysteresis"),
                ("DAMPING", 1, "N s/m", "c"),
                ("DAMPING_RAMP", 1, "m", "penetration of full damping"),
                ("FRICTION", 1, "1", "mu"),
                ("FRICTION_VELOCITY", 1, "m/s", "v_s of the smoothing"),
                ("FORCE_POINT", 1, "1", "force-point fraction s (0 deepest, 1 surface)"),
                ("FRICTION_STIFFNESS", 1, "N/m", "stick stiffness k_t"),
                ("TISSUE_THICKNESS", 1, "m", "bottoming: tissue thickness t_b"),
                ("BONE_STIFFNESS", 1, "N/m", "bottoming: bone stiffness k_b (0: none)"),
                ("INV_MASS", 1, "1/kg", "1/m of the (first) body (0: infinitely heavy)"),
                ("INV_INERTIA", 1, "1/(kg m^2)", "1/I_min of the (first) body"),
                ("INV_MASS2", 1, "1/kg", "1/m of a pair's second body"),
                ("INV_INERTIA2", 1, "1/(kg m^2)", "1/I_min of a pair's second body"))
#: one ellipsoid in ``shapes``
SHAPE = Columns("shape", ("CENTRE", 3, "m", "centre in the body frame"),
                ("AXES", 9, "1", "axes R row-major (columns = axes in the body frame)"),
                ("SEMI_AXES", 3, "m", "semi-axes"))
#: the state columns both families start with
STATE_ENTRIES = (("PEAK_X", 1, "m", "committed peak penetration"),
                 ("PEAK_F", 1, "N", "its force"),
                 ("DAMPED", 1, "J", "damping work so far"),
                 ("RUBBED", 1, "J", "friction work so far"),
                 ("STICK", 3, "m", "friction stick displacement, world"))
#: the output columns both families start with (the force on the body, or a pair's second body)
OUT_ENTRIES = (
    ("NORMAL", 1, "N", "normal force F_n >= 0"), ("ELASTIC", 1, "N", "elastic part"),
    ("DAMPING", 1, "N", "damping part F_n - F_el"), ("FRICTION", 1, "N", "|friction|"),
    ("FRICTION_VEC", 3, "N", "friction force, world"), ("RESULTANT", 1, "N", "|resultant|"),
    ("PENETRATION", 1, "m", "penetration (< 0: gap)"),
    ("RATE", 1, "m/s", "penetration rate (> 0 compressing)"),
    ("POINT", 3, "m", "force point, world"), ("DIRECTION", 3, "1", "unit normal, world"),
    ("SLIP", 1, "m/s", "slip speed"), ("STORED", 1, "J", "stored energy"),
    ("DISSIPATED", 1, "J", "dissipated = hysteresis + damping + friction"),
    ("HYSTERESIS_LOST", 1, "J", "hysteresis loss"), ("DAMPING_LOST", 1, "J", "damping work"),
    ("FRICTION_LOST", 1, "J", "friction work"))
_STATE, _OUT = Columns("state", *STATE_ENTRIES), Columns("out", *OUT_ENTRIES)

(SLOPE, ELASTIC_LIMIT, DAMPING, DAMPING_RAMP, FRICTION, FRICTION_VELOCITY, FORCE_POINT,
 FRICTION_STIFFNESS, TISSUE_THICKNESS, BONE_STIFFNESS, INV_MASS, INV_INERTIA, INV_MASS2,
 INV_INERTIA2) = (getattr(F_PAR, name) for name, *_ in F_PAR.entries)
F_PAR_SIZE = F_PAR.size
CENTRE, AXES, SEMI_AXES, SHAPE_SIZE = SHAPE.CENTRE, SHAPE.AXES, SHAPE.SEMI_AXES, SHAPE.size
PEAK_X, PEAK_F, DAMPED, RUBBED, STICK = (getattr(_STATE, name) for name, *_ in STATE_ENTRIES)
STATE_SIZE = _STATE.size
(OUT_NORMAL, OUT_ELASTIC, OUT_DAMPING, OUT_FRICTION, OUT_FRICTION_VEC, OUT_RESULTANT,
 OUT_PENETRATION, OUT_RATE, OUT_POINT, OUT_DIRECTION, OUT_SLIP, OUT_STORED, OUT_DISSIPATED,
 OUT_HYSTERESIS_LOST, OUT_DAMPING_LOST, OUT_FRICTION_LOST) = (getattr(_OUT, name)
                                                             for name, *_ in OUT_ENTRIES)
OUT_COMMON = _OUT.size

@numba.njit(**KERNEL)
def ellipsoid_pose(xpos, xmat, b, shape, centre, rot):
    """World centre (3,) and axes ``rot`` (3, 3) of an ellipsoid ``shape`` (15,) on body b."""
    for i in range(3):
        centre[i] = xpos[b, i]
        for j in range(3):
            centre[i] += xmat[b, 3 * i + j] * shape[CENTRE + j]
            rot[i, j] = 0.0
            for k in range(3):
                rot[i, j] += xmat[b, 3 * i + k] * shape[AXES + 3 * k + j]


@numba.njit(**KERNEL)
def normal_force(law_x, law_y, law_n, k, amp, f_par, r, delta, rate, dt, state, next_state,
                 out, with_energy=True):
    """Normal force F_n >= 0 [N] of row r at penetration ``delta`` [m] and ``rate`` [m/s].

    Writes the trial peak and damping work to ``next_state`` and the force columns to ``out``,
    and its stored energy and hysteresis loss [J] when ``with_energy`` (closed forms of the
    state, needed on recorded steps only; the damping work is accumulated always). Zero at and
    below zero penetration, where the peak is kept. Past the tissue thickness t_b (when
    ``bone_stiffness`` k_b > 0) an elastic bone spring k_b (delta - t_b) acts in parallel with
    the pad, outside its hysteresis (the pad's laws stay as published).
    """
    px, pf = state[r, PEAK_X], state[r, PEAK_F]
    slope, limit = f_par[r, SLOPE], f_par[r, ELASTIC_LIMIT]
    if delta > 0.0:
        f_load = law_force(law_x, law_y, law_n, k, delta)[0]
        f_el, px, pf = hysteretic_force(delta, f_load, px, pf, slope, limit)
        stored, lost = 0.0, 0.0
        if with_energy:
            stored, lost = hysteretic_energies(delta, f_el, px, pf, slope, limit,
                                               law_energy(law_x, law_y, law_n, k, delta),
                                               law_energy(law_x, law_y, law_n, k, px))
        if amp >= 0:  # MADYMO DAMP_AMP_FUNC as a table of the penetration
            ramp = law_force(law_x, law_y, law_n, amp, delta)[0]
        else:
            ramp_length = f_par[r, DAMPING_RAMP]
            ramp = 1.0 if delta >= ramp_length else delta / ramp_length
        bone = delta - f_par[r, TISSUE_THICKNESS]
        if f_par[r, BONE_STIFFNESS] > 0.0 and bone > 0.0:  # pad crushed: bone on the plate
            f_el += f_par[r, BONE_STIFFNESS] * bone
            stored += 0.5 * f_par[r, BONE_STIFFNESS] * bone * bone
        f_n = max(0.0, f_el + f_par[r, DAMPING] * ramp * rate)
    else:
        f_el, f_n, stored, lost = 0.0, 0.0, 0.0, 0.0
        if with_energy:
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
    if with_energy:
        out[r, OUT_STORED] = stored
        out[r, OUT_HYSTERESIS_LOST] = lost
    return f_n


@numba.njit(**KERNEL)
def friction_force(f_par, r, f_n, vel, n, dt, inv_mass, state, next_state, out,
                   with_energy=True):
    """Coulomb friction on the body whose relative velocity at the force point is ``vel``
    [m/s], into ``out[r, OUT_FRICTION_VEC:+3]``.

    F_t = -k_t s - mu F_n v_t / max(|v_t|, v_s*), held to |F_t| <= mu F_n: an elastic stick
    displacement s (state STICK, in the tangent plane, advanced by v_t dt and shortened to k_t |s| =
    mu F_n while the contact slides) plus the regularised Coulomb term. The regularised term alone
    (k_t = 0) cannot hold a static tangential load: the contact creeps at v_s times the load's share
    of mu F_n. s is dropped when the contact opens. Also writes |F_t|, the slip speed |v_t|, the
    stick energy (added to OUT_STORED when ``with_energy``) and the friction work, what the
    contact did not store, to ``next_state``.

    Stability. Below v_s the regularised term is a damper of gain g = mu F_n / v_s on the
    point's tangential velocity; taken explicitly, one step multiplies that velocity by
    1 - g dt w, w the point's inverse effective mass, so it is stable only while g dt w < 2:

        mu F_n dt w / v_s < 2     (explicit; a 0.33 kg calcaneus at dt = 1e-5 s, v_s = 0.1 m/s:
                                   about 11 kN of heel force, less with the lever to its COM)

    Here the law is taken by backward Euler on the point's own velocity, v' = v - dt w F(v'),
    whose solution is the same law with the slip velocity v_s* = v_s + mu F_n dt w:
    F = mu F_n v_t / max(|v_t|, v_s*). Sliding faster than v_s* it is Coulomb's mu F_n exactly;
    below, a step multiplies v_t by 1 - mu F_n dt w / v_s* = v_s / v_s*, in (0, 1] at any F_n and
    dt: no growth, no sign change (no chatter), and v_s* -> v_s as dt -> 0 (the same law,
    converged). ``inv_mass`` is w = 1/m + |r|^2 / I_min of the free body (r from its centre of
    mass to the force point, I_min its smallest principal inertia), an upper bound of the true w
    (the joints to the rest of the leg only make the point heavier); with w above the true value
    the factor stays in (0, 1). 0 means an infinitely heavy body (the explicit law). The stick
    spring is explicit and stable while dt sqrt(k_t w) < 2 (0.03 for the heel's 100 N/mm).
    """
    vn = vel[0] * n[0] + vel[1] * n[1] + vel[2] * n[2]
    t0, t1, t2 = vel[0] - vn * n[0], vel[1] - vn * n[1], vel[2] - vn * n[2]
    speed = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    mu, k = f_par[r, FRICTION], f_par[r, FRICTION_STIFFNESS]
    s0, s1, s2 = state[r, STICK], state[r, STICK + 1], state[r, STICK + 2]
    stored_before = 0.5 * k * (s0 * s0 + s1 * s1 + s2 * s2)
    sn = s0 * n[0] + s1 * n[1] + s2 * n[2]  # into this step's tangent plane, then slipped
    s0, s1, s2 = s0 - sn * n[0] + t0 * dt, s1 - sn * n[1] + t1 * dt, s2 - sn * n[2] + t2 * dt
    f0 = f1 = f2 = 0.0
    if mu > 0.0 and f_n > 0.0:
        cap = mu * f_n
        # backward Euler: the slip velocity grows by mu F_n dt w, stable at any normal force
        gain = cap / max(speed, f_par[r, FRICTION_VELOCITY] + cap * dt * inv_mass)
        f0, f1, f2 = -k * s0 - gain * t0, -k * s1 - gain * t1, -k * s2 - gain * t2
        size = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        if size > cap:  # sliding: Coulomb, the stick spring no longer than the cap allows
            f0, f1, f2 = f0 * cap / size, f1 * cap / size, f2 * cap / size
            stick = k * math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
            if stick > cap:
                s0, s1, s2 = s0 * cap / stick, s1 * cap / stick, s2 * cap / stick
    if k == 0.0 or f0 == 0.0 and f1 == 0.0 and f2 == 0.0:
        s0 = s1 = s2 = 0.0
    stored = 0.5 * k * (s0 * s0 + s1 * s1 + s2 * s2)
    next_state[r, STICK], next_state[r, STICK + 1], next_state[r, STICK + 2] = s0, s1, s2
    out[r, OUT_FRICTION_VEC], out[r, OUT_FRICTION_VEC + 1], out[r, OUT_FRICTION_VEC + 2] = \
        f0, f1, f2
    out[r, OUT_FRICTION] = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    out[r, OUT_SLIP] = speed
    if with_energy:
        out[r, OUT_STORED] += stored
    next_state[r, RUBBED] = (state[r, RUBBED] - (f0 * t0 + f1 * t1 + f2 * t2) * dt
                             - (stored - stored_before))


@numba.njit(**KERNEL)
def point_inverse_mass(xipos, b, point, inv_m, inv_i):
    """Upper bound w = 1/m + |r|^2 / I_min [1/kg] of the inverse effective mass of body b's
    material point ``point`` (world), r from the body's centre of mass (free-body bound)."""
    r2 = 0.0
    for i in range(3):
        r2 += (point[i] - xipos[b, i]) ** 2
    return inv_m + r2 * inv_i


@numba.njit(**KERNEL)
def finish_row(r, f_n, n, point, state, out, with_energy=True):
    """Resultant, normal, force point and (when ``with_energy``) energy totals of row r (after
    the two above)."""
    fx = f_n * n[0] + out[r, OUT_FRICTION_VEC]
    fy = f_n * n[1] + out[r, OUT_FRICTION_VEC + 1]
    fz = f_n * n[2] + out[r, OUT_FRICTION_VEC + 2]
    out[r, OUT_RESULTANT] = math.sqrt(fx * fx + fy * fy + fz * fz)
    for i in range(3):
        out[r, OUT_POINT + i] = point[i]
        out[r, OUT_DIRECTION + i] = n[i]
    out[r, OUT_DAMPING_LOST] = state[r, DAMPED]
    out[r, OUT_FRICTION_LOST] = state[r, RUBBED]
    if with_energy:
        out[r, OUT_DISSIPATED] = (out[r, OUT_HYSTERESIS_LOST] + state[r, DAMPED]
                                  + state[r, RUBBED])
    return fx, fy, fz



def characteristic_row(c, force_point, inverse_masses=(0.0, 0.0, 0.0, 0.0)) -> tuple:
    """The float parameters (F_PAR_SIZE,) of a contact characteristic, in SI; ``inverse_masses``
    the (1/m, 1/I_min) of the body, then of the second body of a pair (0: infinitely heavy)."""
    def si(q, default=0.0):
        return default if q is None else float(q.si)
    bottoming = c.bottoming
    return (si(c.unloading_slope), si(c.elastic_limit), si(c.damping), si(c.damping_ramp),
            si(c.friction), si(c.friction_velocity), force_point.fraction,
            si(c.friction_stiffness),
            si(None if bottoming is None else bottoming.tissue_thickness),
            si(None if bottoming is None else bottoming.bone_stiffness), *inverse_masses)


def body_inverse_masses(mj, body_id: int) -> tuple[float, float]:
    """(1/m [1/kg], 1/I_min [1/(kg m^2)]) of a MuJoCo body, for the friction's implicit gain;
    (0, 0) where there is no model (test tables: explicit friction)."""
    if mj is None or mj.body_mass[body_id] <= 0.0:
        return 0.0, 0.0
    return 1.0 / float(mj.body_mass[body_id]), 1.0 / float(np.min(mj.body_inertia[body_id]))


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


_CONTACT = "contact {name}"
#: the raw channels of every contact, plane or ellipsoid (registry: ``Export``)
CONTACT_EXPORTS = (
    _OUT.export("contact_{name}_normal_N", "NORMAL", "N", "normal contact force, >= 0", _CONTACT,
                sign="+ compression"),
    _OUT.export("contact_{name}_friction_N", "FRICTION", "N", "friction force magnitude",
                _CONTACT, sign="magnitude, >= 0"),
    _OUT.export("contact_{name}_penetration_m", "PENETRATION", "m", "penetration (< 0: gap)",
                _CONTACT, sign="+ penetration, - gap"),
)
