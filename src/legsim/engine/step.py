"""The step loop: MuJoCo integrates, our kernel adds the forces, states advance on accepted steps.

One step::

    mj_step1            kinematics and velocities of the state at t
    on_step             the scenario moves the footplate, ramps the rig loads
    ForceSystem         every force element -> qfrc_applied, xfrc_applied (trial states)
    mj_step2            semi-implicit Euler to t + dt (locks are joint equalities)
    commit              the step is accepted: hysteresis, Maxwell and energy states advance

The loop records a snapshot every ``record_every`` steps and stops with a
:class:`SimulationError` naming the element and the time when the run goes unstable.

Two loops take these steps: the compiled one (:mod:`legsim.engine.loop`, many steps per call,
used whenever ``on_step`` is None or prescribes ahead) and the plain Python one here, the
reference, used for any other ``on_step`` callable or when ``Engine.compiled`` is False. Both
give the same numbers (tests/engine/test_fast_path.py).
"""

from __future__ import annotations

import copy
import math
import time as wallclock
import warnings
from collections import deque

import mujoco
import numpy as np

from legsim.engine import free_plate as fpl
from legsim.engine.build import BuiltModel
from legsim.engine.errors import RUNAWAY_SPEED, SimulationError
from legsim.engine.recording import Recording, row_layout
from legsim.forces.contact_plane import OUT_PLATE
from legsim.forces.kernel import STANDARD, ForceSystem

try:  # the compiled loop needs libmujoco's own step functions
    from legsim.engine.loop import advance_compiled
except ImportError as exc:  # pragma: no cover - a mujoco install without its shared library
    advance_compiled = None
    warnings.warn(f"legsim: the compiled step loop is unavailable ({exc}); stepping in Python",
                  RuntimeWarning, stacklevel=1)


#: MuJoCo's own warnings in this process, latest last. Its default handler prints WARNING lines
#: and appends to MUJOCO_LOG.TXT in the working folder (the user's); legsim keeps the text for
#: the one-line message of the run instead.
MUJOCO_WARNINGS: deque[str] = deque(maxlen=8)


def _keep_mujoco_warning(message: str) -> None:
    MUJOCO_WARNINGS.append(" ".join(str(message).split()))


mujoco.set_mju_user_warning(_keep_mujoco_warning)


class Engine:
    """A built model, its MuJoCo data and force system, stepped together.

    ``on_step`` lets a scenario change the footplate and the rig loads during a run, either

    * an object with ``prescribe(engine, times, plate, rig_force)``: it fills, for the steps
      starting at ``times`` (n,) [s], the footplate rows ``plate`` (n, 9: point [m], normal
      toward the foot, velocity [m/s], world) and the rig load magnitudes ``rig_force``
      (n, nrig) [N], both pre-filled with the current values. Called once per window of up to
      ``loop.WINDOW`` steps, before they are taken; the compiled loop applies the rows step by
      step. Such an object may also be callable (used by the plain loop);
    * any other callable ``f(engine)``, run after ``mj_step1`` of every step (plain loop).

    ``free_plate`` (a :class:`~legsim.engine.free_plate.FreePlate`, or None) makes the footplate
    a free mass on its drive axis instead (an impactor): both loops set the plate row from its
    motion before the forces and advance it after each accepted step (``on_step`` then None).

    After an advance, ``forces.plane_contacts.plate`` and the rig magnitudes hold the values of
    the last step taken, whichever loop took it.
    """

    def __init__(self, built: BuiltModel, forces: ForceSystem | None = None, rig_loads=()):
        self.built = built
        self.mj = built.mj
        self.mj.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
        self.data = mujoco.MjData(self.mj)
        self.forces = ForceSystem(built, rig_loads) if forces is None else forces
        self.dt = float(self.mj.opt.timestep)
        self.steps = 0
        self.wall_s = 0.0
        self.snapshots = Recording()
        self.on_step = None  # None, a callable f(engine), or an object with prescribe(...)
        self.free_plate = None  # None, or a FreePlate: the footplate driven by the contacts
        self.progress = None  # optional f(time_s) -> None, called at every snapshot
        # False: the plain loop (the reference; also for a ForceSystem of other families)
        self.compiled = advance_compiled is not None and self.forces.kernel is STANDARD

    def __deepcopy__(self, memo):
        """An engine that goes on independently from the same state (a kept positioning's
        copy for one run). The model file's objects are frozen, so the copy shares them instead
        of copying 4,500 pydantic objects; everything stepping changes is copied."""
        memo[id(self.built.model)] = self.built.model
        new = self.__class__.__new__(self.__class__)
        memo[id(self)] = new
        for key, value in self.__dict__.items():
            setattr(new, key, copy.deepcopy(value, memo))
        return new

    # -- state ------------------------------------------------------------------------------
    def set_coordinate(self, joint: str, dof: str, value: float, rate: float = 0.0):
        """Set one joint coordinate [rad or m] and its rate."""
        d = self.built.dof(joint, dof)
        self.data.qpos[d.qpos] = value
        self.data.qvel[d.dof] = rate

    def coordinates(self) -> dict[str, float]:
        """Every hinge and slide coordinate by MuJoCo name [rad or m]."""
        return {name: float(self.data.qpos[d.qpos]) for name, d in self.built.dofs.items()}

    def lock(self, *mj_names: str):
        """Lock joint coordinates at their current values (names like ``"knee_rotation"``)."""
        for name in mj_names:
            d = self.built.dofs[name]
            self.mj.eq_data[d.lock, 0] = self.data.qpos[d.qpos]
            self.data.eq_active[d.lock] = 1

    def unlock(self, *mj_names: str):
        """Release locked coordinates."""
        for name in mj_names:
            dof = self.built.dofs[name]
            self.data.eq_active[dof.lock] = 0
        self.forces.restraints.engage("unlock", self.coordinates())

    def forward(self):
        """Recompute derived quantities (positions, sensors) of the current state."""
        mujoco.mj_forward(self.mj, self.data)

    # -- the state, read and set through the engine (MuJoCo's arrays stay behind it) ---------
    @property
    def time(self) -> float:
        """The simulated time [s] (negative in the positioning phase, 0 at impact)."""
        return float(self.data.time)

    @time.setter
    def time(self, value: float) -> None:
        self.data.time = value

    @property
    def qpos(self) -> np.ndarray:
        """A copy of the joint coordinates (MuJoCo's qpos layout: ``built.dofs``)."""
        return self.data.qpos.copy()

    def use_time_step(self, dt: float) -> None:
        """Take the next steps at ``dt`` [s]: MuJoCo's integrator and every force kernel (they
        receive ``self.dt`` at each advance)."""
        self.mj.opt.timestep = dt
        self.dt = float(self.mj.opt.timestep)

    def body_rotation(self, body: str) -> np.ndarray:
        """The world orientation of a model body now (3x3, columns its axes in the world)."""
        return self.data.xmat[self.built.body_ids[body]].reshape(3, 3)

    def body_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Every body's world position (nbody, 3) [m] and orientation (nbody, 9), row-major
        3x3; read-only views of the current state."""
        return self.data.xpos, self.data.xmat

    def geom_pose(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A geom's world centre (3,) [m], orientation (3x3) and half-sizes (3,) [m] now."""
        g = self.mj.geom(name).id
        return self.data.geom_xpos[g], self.data.geom_xmat[g].reshape(3, 3), self.mj.geom_size[g]

    def relax_maxwell(self) -> None:
        """Start every Maxwell element relaxed at the current pose.

        The compiled loop's kernels are made ready first (an advance of no steps): on the first
        run after an install that compiles them in two processes at once, where the Python
        calls of the family kernels below would compile them one after another."""
        if self.compiled:
            advance_compiled(self, 0, 0, None)
        self.forces.relax_maxwell(self.data, self.dt)

    # -- stepping ---------------------------------------------------------------------------
    def advance(self, duration: float, record_every: int = 0, stop=None):
        """Step for ``duration`` seconds; snapshot every ``record_every`` steps (0: never).

        ``stop(engine) -> bool`` is checked at every snapshot and ends the advance early; a
        :class:`~legsim.engine.contact_stop.ContactStop` is such a callable that the compiled
        loop checks itself (same snapshots, same step), without going back to Python at each.
        Returns True when stopped early.
        """
        n = round(duration / self.dt)
        start = wallclock.perf_counter()
        try:
            if self.compiled and (self.on_step is None or hasattr(self.on_step, "prescribe")):
                stopped = advance_compiled(self, n, record_every, stop)
            else:
                stopped = self._advance_plain(n, record_every, stop)
            if not stopped:
                self._check(self.data.qvel)
        finally:
            self.wall_s += wallclock.perf_counter() - start
        return stopped

    def hold(self, duration: float, record_every: int = 0) -> None:
        """Let ``duration`` [s] pass without steps, for a leg at rest: the clock advances as
        ``advance`` would and the snapshots due meanwhile repeat the last one (their times the
        sample times); nothing else changes (states, velocities, the plate, the rig loads)."""
        n = round(duration / self.dt)
        if n <= 0:
            return
        times = np.full(n, self.dt)
        times[0] = self.data.time
        np.add.accumulate(times, out=times)  # sequential sums, as the step loops advance d.time
        if record_every and self.snapshots:
            last = self.snapshots[-1]
            due = times[::record_every]
            segment = self.snapshots.room(row_layout(self.data, self.forces), len(due))
            rows = slice(segment.used, segment.used + len(due))
            for name, values in segment.arrays.items():
                values[rows] = last[name]
            segment.arrays["time"][rows] = due
            segment.used += len(due)
            if self.progress is not None:
                for t in due:
                    self.progress(float(t))
        self.data.time = float(times[-1] + self.dt)

    def _advance_plain(self, n: int, record_every: int, stop) -> bool:
        """The reference loop: one Python iteration per step."""
        m, d, forces, dt = self.mj, self.data, self.forces, self.dt
        layout = row_layout(d, forces)
        qvel = d.qvel
        for i in range(n):
            start = d.time
            mujoco.mj_step1(m, d)
            if self.on_step is not None:
                self.on_step(self)
            free = self.free_plate
            if free is not None:
                fpl.place(free.state, forces.plane_contacts.plate)
            record = bool(record_every) and i % record_every == 0
            status = forces.evaluate(d, dt, record)
            if status:
                raise SimulationError(f"t = {d.time:.6f} s: {forces.describe_status(status)}")
            if record:
                segment = self.snapshots.room(layout, 1)
                self._state_snapshot(segment, segment.used)
            mujoco.mj_step2(m, d)
            forces.commit()
            if free is not None:
                fpl.advance_plain(free.state, forces.plane_contacts.out, OUT_PLATE, dt)
            self.steps += 1
            self.raise_if_reset(start + dt)
            if record:
                # the sensors computed in mj_step2 belong to the state at the step's start
                segment.arrays["sensor"][segment.used] = d.sensordata
                segment.used += 1
                self._check(qvel)
                if self.progress is not None:
                    self.progress(float(segment.arrays["time"][segment.used - 1]))
                if stop is not None and stop(self):
                    return True
        return False

    def _check(self, qvel):
        speed = float(np.max(np.abs(qvel))) if qvel.size else 0.0
        if math.isfinite(speed) and speed < RUNAWAY_SPEED:
            return
        what = "NaN in the state" if not math.isfinite(speed) else "runaway speed"
        culprit = self._non_finite_element() or self._fastest_dof()
        raise SimulationError(f"t = {self.data.time:.6f} s: unstable ({what}); {culprit}")

    def _non_finite_element(self) -> str | None:
        for family, table in self.forces.families():
            bad = ~np.all(np.isfinite(table.out), axis=1)
            if np.any(bad):
                return f"{family} {table.names[int(np.argmax(bad))]} has a non-finite output"
        return None

    def raise_if_reset(self, time: float) -> None:
        """SimulationError if MuJoCo has reset the state: on a NaN or a huge acceleration it
        resets the data, its clock too, so the clock no longer reads ``time`` [s]."""
        if self.data.time != time:
            raise SimulationError(f"t = {time:.6f} s: unstable (MuJoCo reset the state on a "
                                  f"NaN or huge acceleration); {self.culprit_before_reset()}")

    def culprit_before_reset(self) -> str:
        """The coordinate behind a run MuJoCo has reset: its check of positions, velocities and
        accelerations keeps the index of the degree of freedom it found bad (``lastinfo``)."""
        for kind, what in ((mujoco.mjtWarning.mjWARN_BADQACC, "acceleration"),
                           (mujoco.mjtWarning.mjWARN_BADQVEL, "velocity"),
                           (mujoco.mjtWarning.mjWARN_BADQPOS, "position")):
            warning = self.data.warning[int(kind)]
            if warning.number > 0:
                return f"bad {what} of {self._dof_name(int(warning.lastinfo))}"
        if MUJOCO_WARNINGS:  # no coordinate named: MuJoCo's own words
            return f"MuJoCo: {MUJOCO_WARNINGS[-1]}"
        return "MuJoCo gave no warning naming a coordinate"

    def _fastest_dof(self) -> str:
        fastest = int(np.nanargmax(np.abs(np.nan_to_num(self.data.qvel, nan=np.inf))))
        return f"fastest coordinate {self._dof_name(fastest)}"

    def _dof_name(self, index: int) -> str:
        """The coordinate of MuJoCo degree of freedom ``index``."""
        for dof in list(self.built.dofs.values()) + list(self.built.ball_joints.values()):
            if dof.dof <= index < dof.dof + (3 if dof.name == "ball" else 1):
                return dof.mj_name
        return f"degree of freedom {index}"

    def _state_snapshot(self, segment, row: int) -> None:
        """State, element outputs and energies at the start of the current step into a row."""
        d, rows = self.data, segment.arrays
        rows["time"][row] = d.time
        for name in ("qpos", "qvel", "energy", "xpos", "xquat", "eq_active"):
            rows[name][row] = getattr(d, name)
        tables = dict(self.forces.families())
        for field, source in self.forces.kernel.field_sources.items():  # outputs, the plate
            family, _, attr = source.partition(".")
            rows[field][row] = getattr(tables[family], attr)

    def stacked(self, key: str, index: tuple = (), start: int = 0) -> np.ndarray:
        """A snapshot field over the snapshots from ``start`` on (0: all), stacked along axis 0
        (``index``: within a row; see :meth:`~legsim.engine.recording.Recording.stacked`)."""
        return self.snapshots.stacked(key, index, start)
