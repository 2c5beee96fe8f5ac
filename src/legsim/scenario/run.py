"""Running a scenario: build the leg, place it in the rig, position it, impact, collect channels.

Rig frame (docs/validation-contract.md): X forward, Z up, gravity -Z. The leg is placed with its
tibia along +X (knee behind, foot ahead, toes up), the posture of the UVA toepan rig whose plate
travels along the tibia; the scenario's knee flexion sets the femur's angle, the hip angle
follows as -(90 deg + knee flexion), and the footplate faces the sole, pitched
(``rotation_y_deg``, about the leg's Y) and rolled (``rotation_x_deg``, about the foot's long
axis) in the leg frame.

Phases (the paper's model environment), with the scenario's ``[positioning]`` times:

1. ``start_s`` (-0.7 s): the leg hangs with hip and knee locked; the footplate, a few mm from the
   sole, is pulled toward the foot along -X with a constant acceleration;
2. heel and ball in contact: the plate stops, hip and knee are unlocked, the harness mass is
   released: the harness force rises to ``harness_N`` along the tibia toward the foot (half-cosine
   over ``harness_ramp_ms``), as does the bracing pull down on the knee;
   once the ramp is over and the leg has stopped ringing (``positioning.hold_at_rest``), what is
   left is a slow creep as the ligaments' Maxwell elements relax (time constant 0.1 s): it is
   stepped with the Maxwell dampers and the friction slip hastened up to a creep speed, back to
   its own speed at the lock, and the clock is held (no steps) for the time saved (``_settle``),
   so the leg reaches the lock as it would have, in 30-45 % fewer steps on the built-ins;
3. ``harness_lock_s`` (-0.01 s): the mass is locked: the harness becomes a strap of fixed length
   (tension only, ``rig.harness_locked_stiffness``);
4. t = 0: the plate translates in -X by the intrusion pulse, or, with an impactor drive, moves
   as a free mass along -X from the scenario's speed (:func:`start_impactor`).

Without ``footplate.rotation_y_deg`` the positioning is repeated with the plate pitch refined by
secant steps until the ankle sits at ``ankle.initial_flexion_deg`` at t = 0 (within
``PITCH_TOLERANCE_DEG``): the sole conforms to the plate, so the starting angle alone does not
survive the preload (+10, 0 and -10 deg all ended near +3.5 deg on an unpitched plate).

Phases 1 and 2 are stepped at ``solver.positioning_time_step_s``, phase 3 (the preload window,
-10...0 ms) and the impact at ``solver.time_step_s``; both divide the output period, so the record
has one output rate throughout.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import re

import numpy as np

from legsim.channels.leg import add_leg_channels
from legsim.channels.raw import raw_result
from legsim.channels.result import Event, Result, finite_prefix, until
from legsim.engine.build import build
from legsim.engine.contact_stop import ContactStop
from legsim.engine.free_plate import FreePlate
from legsim.engine.shapes import add_contact_geoms
from legsim.engine.step import Engine, SimulationError
from legsim.forces import belt as blt
from legsim.forces import contact_plane as cpl
from legsim.model.loader import model_from_dict, set_dotted
from legsim.model.schema import Model, Posture
from legsim.scenario.energy import add_impactor_channels, energy_balance
from legsim.scenario.schema import Scenario, ScenarioError

GRAVITY = (0.0, 0.0, -9.81)
#: normal force above which a plantar contact counts as established [N]
CONTACT_FORCE_N = 5.0
TRAVEL = np.array([-1.0, 0.0, 0.0])  # the footplate moves in -X of the rig
#: the ankle at t = 0 is the scenario's within this [deg] when the positioning solves the pitch
PITCH_TOLERANCE_DEG = 0.1
#: positioning runs allowed to find that pitch
PITCH_ITERATIONS = 8
#: first guess of d(ankle dorsiflexion at t = 0) / d(pitch) (secants measured on the built-ins
#: and seeded variants: -0.91 to -1.25)
PITCH_SLOPE = -1.1
#: first guess of the ankle at t = 0 on an unpitched plate [deg] (measured: +3.5 on the built-in
#: leg for any starting angle, +1 to +3.5 over knee, roll and preload): with PITCH_SLOPE the
#: first pitch tried, which saves one positioning of the three it took from a pitch of -target
LEVEL_PLATE_ANKLE_DEG = 3.5
#: the leg is at rest when over ``REST_WINDOW_S`` [s] no coordinate moves faster than
#: ``REST_SPEED`` and none departs from its mean speed by more than ``REST_WOBBLE`` (what still
#: rings beside the slow creep under the relaxing Maxwell elements) [rad/s or m/s]
REST_SPEED = 1e-3
REST_WOBBLE = 1e-4
REST_WINDOW_S = 5e-3
#: a leg at rest later than this before the harness lock [s] is stepped up to it (a leg that
#: came to rest late was sensitive to any change of its creep: 1e-4 of the heel force)
REST_BEFORE_LOCK_S = 0.2
#: a leg at rest creeps on hastened (``_settle``) in windows of ``CREEP_WINDOW_S`` [s], at
#: most ``CREEP_SPEED`` fast [rad/s or m/s] (2e-3 moved the forefoot forces of heavily
#: preloaded legs by up to 1e-4), its hastening back to 1 over the last ``CREEP_EASE_S`` [s]
CREEP_WINDOW_S = 2.5e-3
CREEP_SPEED = 1e-3
CREEP_EASE_S = 0.01


def apply_overrides(model: Model, scenario: Scenario) -> Model:
    """The model with the scenario's footplate friction (on every footplate contact that has
    friction) and its ``model_overrides`` applied, validated again; ``model`` when they change
    nothing."""
    plate = scenario.footplate
    overrides = {f"plane_contacts.{name}.characteristic.friction.value": plate.friction
                 for name, contact in model.plane_contacts.items()
                 if plate is not None and contact.characteristic.friction is not None
                 and contact.characteristic.friction.si != plate.friction}
    overrides.update(scenario.model_overrides)
    if not overrides:
        return model
    # one run asks three times (positioning, simulation, judging): validate the model once
    key = (scenario.name, json.dumps(overrides, sort_keys=True, default=str))
    for base, cached_key, judged in _OVERRIDDEN:
        if base is model and cached_key == key:
            return judged
    data = _overridden_data(_dumped(model), overrides)
    judged = model_from_dict(data, label=f"{scenario.name} model_overrides")
    _OVERRIDDEN.insert(0, (model, key, judged))
    del _OVERRIDDEN[4:]  # the models of the last few runs
    return judged


#: (model, overrides, the model with them) of the last few calls of :func:`apply_overrides`
_OVERRIDDEN: list[tuple[Model, tuple[str, str], Model]] = []
#: (model, its content as nested dicts) of the last few base models
_DUMPED: list[tuple[Model, dict]] = []


def _dumped(model: Model) -> dict:
    """A model's content as nested dicts, dumped once per model (it is frozen); never changed:
    :func:`_overridden_data` copies what it changes."""
    for base, data in _DUMPED:
        if base is model:
            return data
    data = model.model_dump(mode="json", exclude_none=True)
    _DUMPED.insert(0, (model, data))
    del _DUMPED[2:]
    return data


def _overridden_data(data: dict, overrides: dict) -> dict:
    """``data`` with ``overrides`` ({dotted path: value}) set as the loader sets them
    (:func:`legsim.model.loader.set_dotted`, its messages for a path the model lacks), copying
    only the tables on the paths, so ``data`` stays as it was (a whole copy of the model's
    tables cost more than validating them)."""
    data = dict(data)
    copied = {id(data)}
    for path in overrides:
        node = data
        for key in path.split(".")[:-1]:
            child = node.get(key) if isinstance(node, dict) else None
            if not isinstance(child, dict):
                break  # set_dotted names the missing key
            if id(child) not in copied:
                child = node[key] = dict(child)
                copied.add(id(child))
            node = child
    for path, value in overrides.items():
        set_dotted(data, path, value)
    return data


def _rig_loads(built):
    """(name, body, point in body frame, direction) of the harness and bracing pulls."""
    rig = built.model.rig
    if rig is None:
        return ()
    loads = []
    for name, where in (("harness", rig.harness), ("bracing", rig.bracing)):
        point = built.body_point(where.body, where.point.si)
        loads.append((name, built.body_ids[where.body], point, (1.0, 0.0, 0.0)))
    return loads


def leg_frame(engine: Engine) -> np.ndarray:
    """The leg frame in the world now (3x3, columns X, Y, Z of M): the frame of the body the
    rig's harness pulls on (``rig.harness.body``, the tibia; parallel to M in the neutral
    pose), its +Z up the tibia."""
    body = engine.built.model.rig.harness.body
    return engine.body_rotation(body)


def posture(model: Model, scenario: str) -> Posture:
    """The model's ``[posture]`` (which joints the scenario's angles set and the positioning
    locks); a model file without one cannot place a leg."""
    if model.posture is None:
        raise ScenarioError(
            f"{scenario}: the model file has no [posture] section: name the joints the "
            "scenario's knee and ankle angles set (knee, hip, ankle) and those held while the "
            "footplate approaches (locked_while_approaching), as the built-in model does")
    return model.posture


def approach_locks(engine: Engine, scenario: str) -> tuple[str, ...]:
    """Every coordinate (MuJoCo name) of the joints the model holds while the plate approaches."""
    held = posture(engine.built.model, scenario).locked_while_approaching
    return tuple(name for name, dof in engine.built.dofs.items() if dof.joint in held)


def place_leg(engine: Engine, scenario: Scenario) -> None:
    """Set the initial posture (the model's ``[posture]`` joints): knee and ankle from the
    scenario, the hip turned so that the tibia lies along the rig's +X."""
    joints = posture(engine.built.model, scenario.name)
    knee = scenario.knee_flexion_rad
    engine.set_coordinate(joints.knee, "rotation", knee)
    engine.set_coordinate(joints.hip, "rotation", -math.pi / 2 - knee)
    engine.set_coordinate(joints.ankle, "rotation", scenario.ankle_rotation_rad)
    engine.forward()
    engine.relax_maxwell()
    if engine.forces.rig.names:  # harness toward the foot along the tibia; bracing down
        rig = engine.forces.rig
        rig.set_direction("harness", -leg_frame(engine)[:, 2])
        rig.set_direction("bracing", (0.0, 0.0, -1.0))


def plate_normal(engine: Engine, scenario: Scenario) -> np.ndarray:
    """World normal of the footplate (toward the foot) from its pitch and roll in the leg frame."""
    fp = scenario.footplate
    ay, ax = math.radians(fp.rotation_y_deg), math.radians(fp.rotation_x_deg)
    roll = np.array([0.0, -math.sin(ax), math.cos(ax)])          # Rx(ax) applied to +Z_M
    n_leg = np.array([math.sin(ay) * roll[2], roll[1], math.cos(ay) * roll[2]])  # then Ry(ay)
    return leg_frame(engine) @ n_leg


def _plantar_penetrations(engine: Engine, normal: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Penetration of each plantar ellipsoid into the plane (point, normal) [m]."""
    out = []
    for name in engine.forces.plane_contacts.names:
        ellipsoid = engine.built.model.plane_contacts[name].ellipsoid
        centre, rot, size = engine.geom_pose(f"contact_{ellipsoid}")
        h = np.linalg.norm(size * (rot.T @ normal))
        out.append(h - normal @ (centre - point))
    return np.array(out)


class _Plate:
    """The footplate's motion, a function of time: approach, then hold plus the pulse.

    Positions are displacements u along TRAVEL from ``origin``. ``prescribe`` fills a window of
    steps for the engine's compiled loop; calling the object sets one step (the plain loop).
    """

    def __init__(self, engine, scenario, normal):
        self.normal = normal
        self.table = engine.forces.plane_contacts
        gap = scenario.positioning.approach_gap_mm * 1e-3
        deepest = float(np.max(_plantar_penetrations(engine, normal, np.zeros(3))))
        self.origin = -(gap + deepest) * normal  # plate point with the nearest pad `gap` away
        self.accel = scenario.positioning.approach_acceleration_m_s2
        self.t_start = scenario.positioning.start_s
        self.hold_at = None  # displacement where the approach stopped
        pulse = scenario.footplate.pulse
        self.pulse = None if pulse is None else pulse.build()  # None: held (an impactor's)

    def motion(self, t):
        """(u [m], du/dt [m/s]) at times ``t`` (array)."""
        t = np.asarray(t, dtype=float)
        if self.hold_at is None:  # constant acceleration toward the foot
            tau = t - self.t_start
            return 0.5 * self.accel * tau * tau, self.accel * tau
        if self.pulse is None:
            return np.full_like(t, self.hold_at), np.zeros_like(t)
        if t.size and t.max() < 0.0:  # before the pulse, which gives +0.0 there
            return np.full_like(t, 0.0 + self.hold_at), np.zeros_like(t)
        u, v = self.pulse(t)  # zero before t = 0: the plate holds where it stopped
        return u + self.hold_at, v

    def prescribe(self, engine, times, plate, rig_force):
        u, v = self.motion(times)
        plate[:, 0:3] = self.origin + u[:, None] * TRAVEL
        plate[:, 3:6] = self.normal
        plate[:, 6:9] = v[:, None] * TRAVEL

    def __call__(self, engine):
        u, v = self.motion(np.array([engine.time]))
        self.table.set_plate(self.origin + u[0] * TRAVEL, self.normal, v[0] * TRAVEL)

    def stop(self):
        """Hold the plate where the last step left it."""
        self.hold_at = float((self.table.plate[0:3] - self.origin) @ TRAVEL)


class _RigRamp:
    """The harness and bracing forces rising over the ramp, with the plate held."""

    def __init__(self, plate, rig, t_contact, ramp_s, harness_n, bracing_n):
        self.plate, self.rig = plate, rig
        self.t0, self.ramp = t_contact, ramp_s
        self.harness, self.bracing = harness_n, bracing_n

    def share(self, t):
        f = np.clip((np.asarray(t, dtype=float) - self.t0) / self.ramp, 0.0, 1.0)
        return 0.5 * (1.0 - np.cos(np.pi * f))

    def prescribe(self, engine, times, plate, rig_force):
        self.plate.prescribe(engine, times, plate, rig_force)
        s = self.share(times)
        rig_force[:, self.rig.row("harness")] = s * self.harness
        rig_force[:, self.rig.row("bracing")] = s * self.bracing

    def __call__(self, engine):
        self.plate(engine)
        s = float(self.share(engine.time))
        self.rig.set_force("harness", s * self.harness)
        self.rig.set_force("bracing", s * self.bracing)


def heel_and_ball(model: Model, names) -> tuple[list[int], list[int]]:
    """Rows (in ``names``, the model's plane contacts: every one is against the footplate) of
    the contacts behind the ankle (their ellipsoid's centre at x < 0 in frame M, whose origin is
    the ankle joint centre: the heel) and of those ahead of it (the ball of the foot, toes)."""
    behind, ahead = [], []
    for row, name in enumerate(names):
        centre = model.contact_ellipsoids[model.plane_contacts[name].ellipsoid].centre.si
        (behind if centre[0] < 0.0 else ahead).append(row)
    return behind, ahead


def _position(engine: Engine, scenario: Scenario, plate: _Plate, events: list) -> None:
    """The positioning phase, from ``start_s`` to t = 0: at the positioning step up to the
    harness lock, at the impact step from there on."""
    pos, pre = scenario.positioning, scenario.preload
    engine.use_time_step(scenario.solver.positioning_time_step_s)
    record_every = scenario.positioning_steps_per_sample
    forces = engine.forces
    groups = [rows for rows in heel_and_ball(engine.built.model, forces.plane_contacts.names)
              if rows]
    held = approach_locks(engine, scenario.name)
    engine.lock(*held)
    events.append(Event(engine.time, f"positioning start: {_joints(engine, held)} locked, "
                                     "footplate approaching"))

    # a pad of the heel and one of the ball (of each that the model has), checked in the loop
    in_contact = ContactStop(groups, CONTACT_FORCE_N)
    stopped = engine.advance(pos.harness_lock_s - pos.start_s - pos.harness_ramp_ms * 1e-3,
                             record_every, stop=in_contact)
    if not stopped:
        raise ScenarioError(
            f"{scenario.name}: the footplate did not reach both heel and ball before "
            f"t = {pos.harness_lock_s - pos.harness_ramp_ms * 1e-3:.3f} s; increase "
            "positioning.approach_acceleration_m_s2 or check footplate.rotation_y_deg")
    plate.stop()
    t_contact = engine.time
    events.append(Event(t_contact, "heel and ball contact: footplate stopped"))
    engine.unlock(*held)
    events.append(Event(t_contact, f"{_joints(engine, held)} unlocked; harness mass released"))
    rig = forces.rig
    engine.on_step = _RigRamp(plate, rig, t_contact, pos.harness_ramp_ms * 1e-3, pre.harness_N,
                              pre.bracing_N)
    if record_every > 1:  # the stop came a step after a sample: on to the next sample time
        engine.advance((record_every - 1) * engine.dt)
    if pos.hold_at_rest:
        _settle(engine, scenario, t_contact + pos.harness_ramp_ms * 1e-3, events)
    engine.advance(pos.harness_lock_s - engine.time, record_every)
    world = rig.point_world("harness", *engine.body_poses())
    rig.set_force("harness", pre.harness_N)
    rig.lock("harness", world, engine.built.model.rig.harness_locked_stiffness.si)
    held = engine.forces.restraints.engage("harness_lock", engine.coordinates())
    events.append(Event(engine.time, "harness mass locked" + (f"; engaged {', '.join(held)}"
                                                          if held else "")))
    engine.on_step = plate
    engine.use_time_step(scenario.solver.time_step_s)
    engine.advance(-engine.time, scenario.steps_per_sample)


def _joints(engine: Engine, coordinates) -> str:
    """The joints of some coordinates, in the model's order: "hip and knee"."""
    names = list(dict.fromkeys(engine.built.dofs[c].joint for c in coordinates)) or ["no joint"]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _settle(engine: Engine, scenario: Scenario, ramp_end: float, events: list) -> None:
    """Step from the harness ramp on until the leg has stopped ringing, then take its slow creep
    (the ligaments' Maxwell elements relaxing) up to the harness lock faster, if it is at rest
    early enough; otherwise return, and the leg is stepped up to the lock as before.

    The leg is at rest when over ``REST_WINDOW_S`` no coordinate departs from its mean speed by
    more than ``REST_WOBBLE`` and none moves faster than ``REST_SPEED``, at least
    ``REST_BEFORE_LOCK_S`` before the lock. From there it is stepped in windows of
    ``CREEP_WINDOW_S`` with its creep hastened s times (``ForceSystem.hasten_creep``: Maxwell
    dampers and friction slip), each window standing for s times its length of creep:
    s = ``CREEP_SPEED`` / (the creep speed of the window before), at least 1, and at most
    1 + (the creep time left) / ``CREEP_EASE_S``, so that it is back to 1 at the lock and the leg
    arrives with its own creep speed. The clock is then held (no steps) for the creep time the
    windows took in less time, up to the lock. Ends at a sample time."""
    pos, forces = scenario.positioning, engine.forces
    record_every = scenario.positioning_steps_per_sample
    period = record_every * engine.dt
    window = max(round(REST_WINDOW_S / period), 1) * period
    latest = pos.harness_lock_s - REST_BEFORE_LOCK_S
    while True:
        if engine.time + window > latest + 0.5 * engine.dt:
            return  # not at rest early enough: stepped up to the lock
        rows = len(engine.snapshots)
        engine.advance(window, record_every)
        if engine.time < ramp_end - 0.5 * engine.dt:
            continue
        speeds = engine.stacked("qvel", start=rows)
        wobble = speeds - speeds.mean(axis=0)  # what still rings, beside the slow creep
        if np.max(np.abs(speeds)) <= REST_SPEED and np.max(np.abs(wobble)) <= REST_WOBBLE:
            break
    at_rest, creep = engine.time, float(np.max(np.abs(speeds)))
    step = max(round(CREEP_WINDOW_S / period), 1) * period
    reached, fastest = at_rest, 1.0  # the creep time the state has reached [s]
    try:
        while pos.harness_lock_s - reached > 0.5 * period:
            left = pos.harness_lock_s - reached
            hasten = max(min(CREEP_SPEED / max(creep, 1e-12), 1.0 + left / CREEP_EASE_S), 1.0)
            if hasten * step > left:  # the last window: it ends at the lock
                hasten = max(left / step, 1.0)
                if left < step:
                    step = round(left / period) * period
            forces.hasten_creep(hasten)
            rows = len(engine.snapshots)
            engine.advance(step, record_every)
            reached += hasten * step
            fastest = max(fastest, hasten)
            creep = float(np.max(np.abs(engine.stacked("qvel", start=rows)))) / hasten
    finally:
        forces.hasten_creep(1.0)
    held = round((pos.harness_lock_s - engine.time) / period) * period
    if held <= 0.0:
        return
    events.append(Event(engine.time, f"leg at rest from t = {at_rest:.4f} s (ringing <= "
                        f"{REST_WOBBLE:g}, speeds <= {REST_SPEED:g}): its creep up to the lock "
                        f"taken in {1e3 * (engine.time - at_rest):.1f} ms of steps, Maxwell "
                        f"dampers and friction slip up to {fastest:.1f} times faster; held "
                        f"{1e3 * held:.1f} ms", value=held))
    engine.hold(held, record_every)


class Prepared:
    """A leg positioned in the rig at t = 0, ready for any pulse (see :func:`prepare`)."""

    def __init__(self, model, scenario, engine, events):
        self.model, self.scenario, self.engine, self.events = model, scenario, engine, events

    @staticmethod
    def key(scenario: Scenario) -> dict:
        """What the positioning depends on: the scenario without pulse, duration and name."""
        data = scenario.model_dump(exclude={"name", "duration_ms"})
        if data.get("footplate"):
            data["footplate"].pop("pulse")
            data["footplate"].pop("impactor")
        return data


def ankle_dorsiflexion_deg(engine: Engine) -> float:
    """The ankle's flexion now [deg], + dorsiflexion (the scenario's sign)."""
    return -math.degrees(engine.coordinates()["ankle_rotation"])


def prepare(model: Model, scenario: Scenario, progress=None) -> Prepared:
    """Build the leg and run the positioning phase up to t = 0.

    The result serves every scenario that differs from ``scenario`` only in its pulse, duration
    and name (pulse calibration, severity studies). The engine returned steps at
    ``solver.time_step_s``. A footplate without ``rotation_y_deg`` is pitched so that the ankle
    is at ``ankle.initial_flexion_deg`` at t = 0 (:func:`_prepare_pitched`).
    """
    plate = scenario.footplate
    if plate is not None and plate.rotation_y_deg is None:
        return _prepare_pitched(model, scenario, progress)
    return _prepare(model, scenario, progress)


def _with_pitch(scenario: Scenario, pitch_deg: float) -> Scenario:
    plate = scenario.footplate.model_copy(update={"rotation_y_deg": pitch_deg})
    return scenario.model_copy(update={"footplate": plate})


def _prepare_pitched(model: Model, scenario: Scenario, progress=None) -> Prepared:
    """Positioning with the plate pitch solved for the scenario's ankle angle at t = 0: secant
    steps on the pitch, each a full positioning phase (the foot settles under the preload)."""
    target = scenario.ankle.initial_flexion_deg
    pitch = float(np.clip((target - LEVEL_PLATE_ANKLE_DEG) / PITCH_SLOPE, -45.0, 45.0))
    slope, previous, best = PITCH_SLOPE, None, None
    for _ in range(PITCH_ITERATIONS):
        prepared = _prepare(model, _with_pitch(scenario, pitch), progress)
        ankle = ankle_dorsiflexion_deg(prepared.engine)
        if best is None or abs(ankle - target) < abs(best[1] - target):
            best = (pitch, ankle, prepared)
        if abs(ankle - target) <= PITCH_TOLERANCE_DEG:
            break
        if previous is not None and abs(pitch - previous[0]) > 1e-9:
            secant = (ankle - previous[1]) / (pitch - previous[0])
            slope = secant if secant < 0.1 * PITCH_SLOPE else slope  # keep a falling slope
        previous = (pitch, ankle)
        step = float(np.clip(-(ankle - target) / slope, -15.0, 15.0))
        pitch = float(np.clip(pitch + step, -45.0, 45.0))
        if pitch == previous[0]:  # at the pitch limit: no nearer pitch exists
            break
    pitch, ankle, prepared = best
    if abs(ankle - target) > PITCH_TOLERANCE_DEG:
        raise ScenarioError(
            f"{scenario.name}: no footplate pitch within +-45 deg leaves the ankle at "
            f"{target:g} deg at t = 0 (nearest {ankle:.2f} deg at rotation_y_deg = "
            f"{pitch:.2f}); change ankle.initial_flexion_deg or give footplate.rotation_y_deg")
    events = prepared.events[:-1] + [Event(
        prepared.engine.time, f"footplate pitched {pitch:.3f} deg (solved for the ankle "
        "at t = 0)", value=pitch)] + prepared.events[-1:]
    return Prepared(prepared.model, scenario, prepared.engine, events)


def _prepare(model: Model, scenario: Scenario, progress=None) -> Prepared:
    """Build the leg and run the positioning phase for a scenario whose pitch is given."""
    original, model = model, apply_overrides(model, scenario)
    built = build(model, time_step=scenario.solver.time_step_s, gravity=GRAVITY,
                  decorate=add_contact_geoms(model))
    engine = Engine(built, rig_loads=_rig_loads(built))
    engine.progress = progress
    place_leg(engine, scenario)
    events: list[Event] = []
    if scenario.footplate is not None:
        if model.rig is None or not engine.forces.plane_contacts.names:
            raise ScenarioError(f"{scenario.name}: a footplate needs a model with plantar "
                                "contacts and a [rig] section")
        plate = _Plate(engine, scenario, plate_normal(engine, scenario))
        engine.time = scenario.positioning.start_s
        engine.on_step = plate
        try:
            _position(engine, scenario, plate, events)
        except SimulationError as exc:  # what the positioning computed, marked incomplete
            exc.result = _partial_result(engine, scenario, events, model, exc)
            raise
        events.append(Event(engine.time, "intrusion start: ankle at "
                            f"{ankle_dorsiflexion_deg(engine):.2f} deg (+ dorsiflexion)",
                            value=ankle_dorsiflexion_deg(engine)))
    else:  # no positioning: rig restraints hold the starting posture
        engine.forces.restraints.engage("all", engine.coordinates())
    return Prepared(original, scenario, engine, events)


def simulate(model: Model, scenario: Scenario, prepared: Prepared | None = None,
             progress=None, stop=None) -> Result:
    """Run ``scenario`` on ``model`` and return its channels.

    ``prepared`` (from :func:`prepare` with a scenario that differs only in pulse, duration and
    name) skips the positioning phase; the result is the same as a full run. ``progress(t)`` is
    called at every output sample. ``stop(result) -> float | None``, when given, is called on
    the channels so far every ``STOP_CHECK_S`` of simulated time; a time [s] it returns ends the
    run there (``solver["stopped_at_s"]``), e.g. shortly after the first failure.

    ``result.solver`` holds ``complete`` (True), ``energy_error`` (never NaN: see
    :func:`~legsim.scenario.energy.energy_balance`), ``reliable`` and, when False, ``unreliable``
    (the reasons: energy residual above ``RELIABLE_ENERGY_ERROR`` of the plate work, a pad
    compressed past its tissue thickness); ``energy_error_reference`` says what the residual is
    a fraction of (without plate work, the largest energy term: reported, not judged).

    Raises
    ------
    SimulationError
        When the run goes unstable; the message names the element and the time, and the
        exception's ``result`` holds the channels up to then, ``solver["complete"]`` False and
        ``solver["failure"]`` (time, reason).
    ScenarioError
        When the scenario cannot be carried out on this model (e.g. the plate never reaches
        the foot).
    """
    return simulate_on(model, scenario, prepared, progress, stop)[0]


def simulate_on(model: Model, scenario: Scenario, prepared: Prepared | None = None,
                progress=None, stop=None) -> tuple[Result, Engine]:
    """:func:`simulate`, and the engine the run went on in: its state at the run's end says
    what the run reached (:func:`legsim.scenario.reuse.reach`)."""
    if prepared is None:  # positioned for this run alone: its engine goes on as it is
        prepared = prepare(model, scenario, progress)
        engine = prepared.engine
    elif prepared.key(scenario) != prepared.key(prepared.scenario) or prepared.model != model:
        raise ScenarioError(f"{scenario.name}: the prepared positioning belongs to a different "
                            "model or scenario (only pulse, duration and name may differ)")
    else:  # kept for more runs: each goes on from a copy
        engine = copy.deepcopy(prepared.engine)
    engine.progress = progress
    events = list(prepared.events)
    if scenario.footplate is not None and scenario.footplate.impactor is not None:
        start_impactor(engine, scenario)
    elif scenario.footplate is not None:
        engine.on_step.pulse = scenario.footplate.pulse.build()
    # one step past the duration: a snapshot is the state at a step's start, so this records
    # the sample at t = duration itself
    end = scenario.duration_ms * 1e-3 + engine.dt
    judged = apply_overrides(model, scenario)
    stopped_at = None
    try:
        if stop is None:
            engine.advance(end - engine.time, scenario.steps_per_sample)
        else:
            stopped_at = _advance_until_stop(engine, scenario, events, end, stop)
    except SimulationError as exc:
        exc.result = _partial_result(engine, scenario, events, judged, exc)
        raise
    result = _collect(engine, scenario, events, judged)
    if stopped_at is not None:
        result = until(result, stopped_at)
        result.solver["stopped_at_s"] = stopped_at
        _trust(result, judged)
    return result, engine


def start_impactor(engine: Engine, scenario: Scenario) -> FreePlate:
    """Release the footplate at t = 0 as a free mass on the drive axis (``TRAVEL``) with the
    scenario's impactor speed; the rig's support keeps pushing with the force that held the
    plate against the preloaded foot (the contacts' load on the plate along the axis, read from
    the last step before t = 0)."""
    impactor = scenario.footplate.impactor
    table = engine.forces.plane_contacts
    held = float(np.sum(table.out[:, cpl.OUT_PLATE:cpl.OUT_PLATE + 3] @ TRAVEL))
    free = FreePlate(impactor.mass_kg, impactor.speed_m_s, impactor.rig_stiffness_N_m,
                     impactor.rig_damping_N_s_m, table.plate[0:3].copy(), TRAVEL, -held,
                     impactor.stroke_mm * 1e-3)
    engine.on_step, engine.free_plate = None, free
    return free


#: simulated time between two ``stop`` checks [s]
STOP_CHECK_S = 1e-3
#: energy residual, as a fraction of the footplate work, above which a run is not reliable
RELIABLE_ENERGY_ERROR = 0.01


def _advance_until_stop(engine: Engine, scenario: Scenario, events, end: float, stop):
    """Advance in ``STOP_CHECK_S`` windows up to ``end`` [s] until ``stop`` returns a time;
    run on to that time and return it (None: the run went to ``end``)."""
    every = scenario.steps_per_sample
    while engine.time < end - 0.5 * engine.dt:
        engine.advance(min(STOP_CHECK_S, end - engine.time), every)
        if engine.time < 0.0:
            continue
        at = stop(_collect(engine, scenario, events, None))
        if at is not None:
            at = min(float(at), end)
            if at > engine.time:
                engine.advance(at - engine.time + engine.dt, every)
            return at
    return None


def _collect(engine: Engine, scenario: Scenario, events, judged) -> Result:
    """The channels, events and solver statistics of what the engine has recorded; with the
    trust signals when ``judged`` (the model the run used) is given."""
    result = finite_prefix(raw_result(engine, scenario.name, scenario.output_rate_hz))
    add_leg_channels(result)
    if engine.free_plate is not None:
        add_impactor_channels(result, engine.free_plate)
    events = list(events)
    for row, name in enumerate(engine.forces.belts.names):
        out = engine.forces.belts.out[row]
        ruptured_at = float(out[blt.OUT_RUPTURE_TIME])
        if out[blt.OUT_RUPTURED] != 0.0 and ruptured_at <= result.time_s[-1]:
            events.append(Event(ruptured_at, "rupture", name, float(out[blt.OUT_RUPTURE_FORCE])))
    result.events.extend(sorted(events, key=lambda e: e.time_s))
    result.solver["complete"] = True
    if scenario.footplate is not None:
        result.solver["positioning_time_step_s"] = scenario.solver.positioning_time_step_s
    if judged is not None:
        _trust(result, judged)
    return result


def _partial_result(engine: Engine, scenario: Scenario, events, judged, exc) -> Result | None:
    """What an unstable run computed up to the failure, marked incomplete (None when it
    recorded nothing usable)."""
    try:
        result = _collect(engine, scenario, events, judged)
    except (ValueError, KeyError):
        return None
    match = re.match(r"t = (-?[0-9.eE+-]+) s", str(exc))
    result.solver["complete"] = False
    result.solver["failure"] = {"time_s": float(match.group(1)) if match else None,
                                "reason": str(exc)}
    result.solver["reliable"] = False
    result.solver.setdefault("unreliable", []).append(f"the run went unstable: {exc}")
    return result


def trusted_on(result: Result, judged: Model) -> Result:
    """The channels and events of ``result`` (shared, not copied) with the trust signals of a
    run on model ``judged``: an earlier run reused for a model that differs from its own only
    in values it never used (:mod:`legsim.scenario.reuse`)."""
    again = dataclasses.replace(result, events=list(result.events), solver=dict(result.solver))
    _trust(again, judged)
    return again


def _trust(result: Result, judged: Model) -> None:
    """``energy_error``, ``reliable`` and the ``unreliable`` reasons into ``result.solver``."""
    balance = energy_balance(result)
    error = balance["energy_error"]
    reasons = []
    # the 1 % criterion is on the plate work; without it the residual is reported, not judged
    if error > RELIABLE_ENERGY_ERROR and balance["reference"] == "footplate work":
        reasons.append(f"energy residual {100 * error:.2g} % of the footplate work "
                       f"(> {100 * RELIABLE_ENERGY_ERROR:g} %)")
    keep = result.time_s >= 0.0
    contacts = {**judged.plane_contacts, **judged.ellipsoid_contacts}
    for name, contact in contacts.items():
        bottoming = contact.characteristic.bottoming
        channel = f"contact_{name}_penetration_m"
        if bottoming is None or channel not in result or not keep.any():
            continue
        deepest = float(np.max(result[channel][keep]))
        if deepest > bottoming.tissue_thickness.si:
            reasons.append(f"contact {name} compressed {1e3 * deepest:.1f} mm, past its "
                           f"{1e3 * bottoming.tissue_thickness.si:.1f} mm tissue thickness")
    result.solver["energy_error"] = error
    result.solver["energy_error_reference"] = balance["reference"]
    result.solver["reliable"] = not reasons
    if reasons:
        result.solver["unreliable"] = reasons
    else:
        result.solver.pop("unreliable", None)
