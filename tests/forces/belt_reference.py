"""A plain numpy reference of the belt family (legsim.forces.belt), written independently.

Independent of the kernel in what can go wrong: point positions from ``xpos``/``xmat`` as
matrices, point velocities from MuJoCo's own point Jacobian (``mj_jac``) instead of ``cvel``,
tables evaluated with ``np.searchsorted`` and integrated by cumulative trapezoids, the nonlinear
Maxwell step solved with Brent's method, and loads assembled with ``np.add.at``. The semantics are
those of the belt module's docstring.
"""

import mujoco
import numpy as np
from scipy.optimize import brentq

from legsim.forces import belt as B


def table_value(law_x, law_y, law_n, k, x):
    """Piecewise-linear value of table k at x (end segments extrapolated)."""
    n = law_n[k]
    xt, yt = law_x[k, :n], law_y[k, :n]
    i = np.clip(np.searchsorted(xt, x, side="right") - 1, 0, n - 2)
    slope = (yt[i + 1] - yt[i]) / (xt[i + 1] - xt[i])
    return yt[i] + slope * (x - xt[i])


def table_integral(law_x, law_y, law_n, k, x):
    """Exact integral of table k from 0 to x."""
    n = law_n[k]
    xt, yt = law_x[k, :n], law_y[k, :n]
    nodes = np.concatenate([[0.0], np.cumsum(0.5 * (yt[1:] + yt[:-1]) * np.diff(xt))])

    def antiderivative(s):
        i = int(np.clip(np.searchsorted(xt, s, side="right") - 1, 0, n - 2))
        slope = (yt[i + 1] - yt[i]) / (xt[i + 1] - xt[i])
        return nodes[i] + yt[i] * (s - xt[i]) + 0.5 * slope * (s - xt[i]) ** 2

    return antiderivative(x) - antiderivative(0.0)


def path_points(data, i_par, points):
    """World positions (rows, MAX_PATH_POINTS, 3) and the mask of used points."""
    bodies = i_par[:, B.BODY0:B.BODY0 + B.MAX_PATH_POINTS]
    used = np.arange(B.MAX_PATH_POINTS)[None, :] < i_par[:, B.N_POINTS][:, None]
    safe = np.where(used, bodies, 0)
    rot = data.xmat[safe].reshape(*safe.shape, 3, 3)
    world = data.xpos[safe] + np.einsum("rpij,rpj->rpi", rot, points)
    return world, used


def point_velocities(mj, data, i_par, world, used):
    """World velocities of the path points from MuJoCo's point Jacobian."""
    jacp = np.zeros((3, mj.nv))
    vel = np.zeros_like(world)
    for r, j in zip(*np.nonzero(used)):
        mujoco.mj_jac(mj, data, jacp, None, world[r, j], int(i_par[r, B.BODY0 + j]))
        vel[r, j] = jacp @ data.qvel
    return vel


def reference_belt_forces(time, dt, mj, data, law_x, law_y, law_n, i_par, f_par, points, state):
    """(xfrc, out, next_state) of every belt; the kernel's semantics, evaluated in numpy."""
    rows = i_par.shape[0]
    world, used = path_points(data, i_par, points)
    vel = point_velocities(mj, data, i_par, world, used)
    seg_used = used[:, 1:] & used[:, :-1]
    seg = np.where(seg_used[..., None], world[:, 1:] - world[:, :-1], 0.0)
    seg_len = np.linalg.norm(seg, axis=2)
    unit = np.where(seg_used[..., None], seg / np.where(seg_used, seg_len, 1.0)[..., None], 0.0)
    length = seg_len.sum(axis=1)
    rate = np.einsum("rsi,rsi->r", unit, vel[:, 1:] - vel[:, :-1])
    last = unit[np.arange(rows), i_par[:, B.N_POINTS] - 2]
    e = length - f_par[:, B.SLACK]
    e_plus = np.maximum(length - f_par[:, B.MAXWELL_SLACK], 0.0)  # the Maxwell branch's own
    e_d = state[:, B.E_D]
    nxt = state.copy()
    nxt[:, B.LONGEST] = np.maximum(state[:, B.LONGEST], length)  # every row, ruptured or not
    out = np.zeros((rows, B.OUT_SIZE))
    out[:, B.OUT_LENGTH], out[:, B.OUT_ELONGATION], out[:, B.OUT_RATE] = length, e, rate
    out[:, B.OUT_STRAIN], out[:, B.OUT_DAMPER] = e / f_par[:, B.SLACK], e_d
    for col, st in ((B.OUT_DISSIPATED, B.DISSIPATED), (B.OUT_RUPTURED, B.RUPTURED),
                    (B.OUT_RUPTURE_TIME, B.RUPTURE_TIME), (B.OUT_RUPTURE_FORCE, B.RUPTURE_FORCE)):
        out[:, col] = state[:, st]
    stored_all = np.zeros(rows)
    for r in range(rows):
        if state[r, B.RUPTURED]:
            continue
        elastic = table_value(law_x, law_y, law_n, i_par[r, B.LAW], e[r]) if e[r] > 0 else 0.0
        damping = f_par[r, B.DAMPING] * rate[r] if e[r] > 0 else 0.0
        stored = table_integral(law_x, law_y, law_n, i_par[r, B.LAW], e[r]) if e[r] > 0 else 0.0
        maxwell, absorbed, ks = 0.0, 0.0, i_par[r, B.SPRING_LAW]
        stretch = e_plus[r] - e_d[r]
        if ks >= 0 and stretch > 0:
            k, c = f_par[r, B.MAXWELL_K], f_par[r, B.MAXWELL_DAMPING]
            maxwell = table_value(law_x, law_y, law_n, ks, stretch)
            if i_par[r, B.SPRING_LINEAR]:
                rest = stretch * np.exp(-k * dt / c)
            else:
                def g(ed, c=c, ks=ks, ed0=e_d[r], ep=e_plus[r]):  # implicit Euler residual
                    return c * (ed - ed0) - dt * table_value(law_x, law_y, law_n, ks, ep - ed)
                rest = e_plus[r] - brentq(g, e_d[r], e_plus[r], xtol=1e-18, rtol=1e-15)
            absorbed = (table_integral(law_x, law_y, law_n, ks, stretch)
                        - table_integral(law_x, law_y, law_n, ks, rest))
            nxt[r, B.E_D] = e_plus[r] - rest
            stored += table_integral(law_x, law_y, law_n, ks, stretch)
        elif ks >= 0:  # slack spring: force-free recovery at the spring's (initial) rate
            k, c = f_par[r, B.MAXWELL_K], f_par[r, B.MAXWELL_DAMPING]
            nxt[r, B.E_D] = e_plus[r] + (e_d[r] - e_plus[r]) * np.exp(-k * dt / c)
        tension = elastic + damping + maxwell
        if tension < 0.0:
            damping, tension = -(elastic + maxwell), 0.0
        stored_all[r] = stored
        nxt[r, B.HIGHEST] = max(state[r, B.HIGHEST], tension)
        if tension > f_par[r, B.FAILURE]:
            _rupture(time, tension, stored, r, state, nxt, out)
            continue
        nxt[r, B.DISSIPATED] = state[r, B.DISSIPATED] + damping * rate[r] * dt + absorbed
        out[r, B.OUT_TENSION], out[r, B.OUT_BELT] = tension, elastic + damping
        out[r, B.OUT_MAXWELL], out[r, B.OUT_STORED] = maxwell, stored
        out[r, B.OUT_FX:B.OUT_FZ + 1] = -tension * last[r]
    for g in np.unique(i_par[:, B.GROUP][i_par[:, B.GROUP] >= 0]):
        members = np.flatnonzero(i_par[:, B.GROUP] == g)
        resultant = np.linalg.norm(out[members, B.OUT_FX:B.OUT_FZ + 1].sum(axis=0))
        nxt[members, B.GROUP_HIGHEST] = np.maximum(state[members, B.GROUP_HIGHEST], resultant)
        if resultant > f_par[members[0], B.GROUP_FAILURE]:
            for r in members:
                if not nxt[r, B.RUPTURED]:
                    _rupture(time, resultant, stored_all[r], r, state, nxt, out)
    xfrc = np.zeros((mj.nbody, 6))
    force = out[:, B.OUT_TENSION][:, None, None] * unit  # on each segment's proximal end
    bodies = i_par[:, B.BODY0:B.BODY0 + B.MAX_PATH_POINTS]
    for ends, sign, where in ((bodies[:, :-1], 1.0, world[:, :-1]),
                              (bodies[:, 1:], -1.0, world[:, 1:])):
        f = sign * force[seg_used]
        b = ends[seg_used]
        torque = np.cross(where[seg_used] - data.xipos[b], f)
        np.add.at(xfrc, b, np.concatenate([f, torque], axis=1))
    xfrc[0] = 0.0
    return xfrc, out, nxt


def _rupture(time, criterion, released, r, state, nxt, out):
    nxt[r, B.RUPTURED], nxt[r, B.RUPTURE_TIME], nxt[r, B.RUPTURE_FORCE] = 1.0, time, criterion
    nxt[r, B.E_D] = state[r, B.E_D]
    nxt[r, B.DISSIPATED] = state[r, B.DISSIPATED] + released
    out[r, [B.OUT_TENSION, B.OUT_BELT, B.OUT_MAXWELL, B.OUT_STORED]] = 0.0
    out[r, B.OUT_FX:B.OUT_FZ + 1] = 0.0
    out[r, B.OUT_RUPTURED], out[r, B.OUT_RUPTURE_TIME] = 1.0, time
    out[r, B.OUT_RUPTURE_FORCE], out[r, B.OUT_DISSIPATED] = criterion, nxt[r, B.DISSIPATED]
