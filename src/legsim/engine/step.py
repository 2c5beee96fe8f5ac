"""The step loop: MuJoCo integrates, our kernel adds the forces, states advance on accepted steps.

One step::

    mj_step1            kinematics and velocities of the state at t
    ForceSystem         every force element -> qfrc_applied, xfrc_applied (trial states)
    mj_step2            semi-implicit Euler to t + dt (locks are joint equalities)
    commit              the step is accepted: hysteresis, Maxwell and energy states advance

The loop records a snapshot every ``record_every`` steps and stops with a
:class:`SimulationError` naming the element and the time when the run goes unstable.
"""

from __future__ import annotations

import math
import time as wallclock

import mujoco
import numpy as np

from legsim.engine.build import BuiltModel
from legsim.forces.kernel import ForceSystem

#: speeds beyond which a run is declared a runaway [rad/s or m/s]
RUNAWAY_SPEED = 1.0e4


class SimulationError(RuntimeError):
    """A run that cannot go on (NaN, runaway, a singular element); the message names it."""


class Engine:
    """A built model, its MuJoCo data and force system, stepped together."""

    def __init__(self, built: BuiltModel, forces: ForceSystem | None = None, rig_loads=()):
        self.built = built
        self.mj = built.mj
        self.mj.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
        self.data = mujoco.MjData(self.mj)
        self.forces = ForceSystem(built, rig_loads) if forces is None else forces
        self.dt = float(self.mj.opt.timestep)
        self.steps = 0
        self.wall_s = 0.0
        self.snapshots: list[dict] = []
        self.on_step = None  # optional f(engine) -> None, run before the forces each step
        self.progress = None  # optional f(time_s) -> None, called at every snapshot

    # -- state ------------------------------------------------------------------------------
    def set_coordinate(self, joint: str, dof: str, value: float, rate: float = 0.0):
        """Set one joint coordinate [rad or m] and its rate."""
        d = self.built.dof(joint, dof)
        self.data.qpos[d.qpos] = value
        self.data.qvel[d.dof] = rate

    def coordinate(self, joint: str, dof: str = "rotation") -> float:
        """Current value of one joint coordinate [rad or m]."""
        return float(self.data.qpos[self.built.dof(joint, dof).qpos])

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

    # -- stepping ---------------------------------------------------------------------------
    def advance(self, duration: float, record_every: int = 0, stop=None):
        """Step for ``duration`` seconds; snapshot every ``record_every`` steps (0: never).

        ``stop(engine) -> bool`` is checked at every snapshot and ends the advance early.
        Returns True when stopped early.
        """
        m, d, forces, dt = self.mj, self.data, self.forces, self.dt
        n = int(round(duration / dt))
        start = wallclock.perf_counter()
        qvel = d.qvel
        try:
            for i in range(n):
                mujoco.mj_step1(m, d)
                if self.on_step is not None:
                    self.on_step(self)
                record = bool(record_every) and i % record_every == 0
                status = forces.evaluate(d, dt, record)
                if status:
                    raise SimulationError(f"t = {d.time:.6f} s: {forces.describe_status(status)}")
                if record:
                    snap = self._state_snapshot()
                mujoco.mj_step2(m, d)
                forces.commit()
                self.steps += 1
                if record:
                    # the sensors computed in mj_step2 belong to the state at the step's start
                    snap["sensor"] = d.sensordata.copy()
                    self.snapshots.append(snap)
                    self._check(qvel)
                    if self.progress is not None:
                        self.progress(snap["time"])
                    if stop is not None and stop(self):
                        return True
            self._check(qvel)
        finally:
            self.wall_s += wallclock.perf_counter() - start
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

    def _fastest_dof(self) -> str:
        fastest = int(np.nanargmax(np.abs(np.nan_to_num(self.data.qvel, nan=np.inf))))
        for dof in list(self.built.dofs.values()) + list(self.built.ball_joints.values()):
            if dof.dof <= fastest < dof.dof + (3 if dof.name == "ball" else 1):
                return f"fastest coordinate {dof.mj_name}"
        return f"degree of freedom {fastest}"

    def _state_snapshot(self) -> dict:
        """State, element outputs and energies at the start of the current step."""
        d = self.data
        snap = {"time": float(d.time), "qpos": d.qpos.copy(), "qvel": d.qvel.copy(),
                "energy": d.energy.copy(), "xpos": d.xpos.copy(), "xquat": d.xquat.copy(),
                "eq_active": d.eq_active.copy()}
        for family, table in self.forces.families():
            snap[family] = table.out.copy()
        snap["plate"] = self.forces.plane_contacts.plate.copy()
        return snap

    def stacked(self, key: str) -> np.ndarray:
        """A snapshot field over all snapshots, stacked along axis 0."""
        return np.stack([s[key] for s in self.snapshots])
