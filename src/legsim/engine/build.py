"""From a validated model to a MuJoCo model, through ``mujoco.MjSpec``.

The only module (with ``engine/step.py``) that knows MuJoCo's names. Choices made here:

* every body frame is parallel to M in the neutral pose and sits at its parent joint's centre;
  the neutral pose is qpos = 0;
* MuJoCo's own contacts, joint limits and springs are off: every force element is ours;
* a universal joint is two hinges in the child body: MuJoCo maps each joint axis through the
  rotations of the joints before it, so the first axis is fixed in the parent and the second in
  the child, as a universal joint's are; a universal slide puts its slide first, so it moves
  the joint centre along an axis fixed in the parent (the ankle's cartilage compression);
* a bracket is a jointless child body carrying a ``force`` and a ``torque`` sensor at a site at
  the bracket: they read the load of the proximal part on the distal subtree, in the site frame
  (z along the bone toward proximal, x anterior), moment about the site. Loads of our force
  elements must therefore be applied through ``xfrc_applied`` (docs/frames-and-signs.md, load
  cells);
* every hinge and slide has a lock (a joint equality, stiff solref), inactive until a phase
  activates it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from legsim.model.schema import JointKind, Model

#: solref/solimp of the joint locks: a lock that creeps less than 1e-4 rad under load
#: (docs/engine-choices.md)
LOCK_SOLREF = (0.0002, 1.0)
LOCK_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
DEFAULT_TIME_STEP = 1e-5


@dataclass(frozen=True)
class Dof:
    """One degree of freedom of a model joint, with its MuJoCo addresses."""

    joint: str
    name: str            # e.g. "rotation"
    mj_name: str         # MuJoCo joint name, e.g. "ankle_rotation"
    linear: bool
    qpos: int
    dof: int
    lock: int            # equality id, -1 for ball components


@dataclass(frozen=True)
class LoadCellSensor:
    """Section load channel of a bracket and its sensor addresses."""

    channel: str
    body: str            # the distal body
    force_adr: int
    torque_adr: int


@dataclass
class BuiltModel:
    """The MuJoCo model of a legsim model and the maps between their names."""

    model: Model
    mj: mujoco.MjModel
    body_ids: dict[str, int]
    dofs: dict[str, Dof]                 # keyed by MuJoCo joint name, e.g. "knee_rotation"
    ball_joints: dict[str, Dof]          # keyed by model joint name; qpos is the quaternion
    load_cells: list[LoadCellSensor]
    frame_origin: dict[str, np.ndarray]  # body frame origin in M (neutral pose)

    def dof(self, joint: str, name: str = "rotation") -> Dof:
        """The degree of freedom ``name`` of model joint ``joint``."""
        return self.dofs[f"{joint}_{name}"]

    def body_point(self, body: str, point_m) -> np.ndarray:
        """A point given in M (neutral pose) in the body's own frame."""
        return np.asarray(point_m, dtype=float) - self.frame_origin[body]


def _children(model: Model) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for name, j in model.joints.items():
        out.setdefault(j.parent, []).append(name)
    return out


def _site_quat(z_axis: np.ndarray) -> np.ndarray:
    """Quaternion of a frame whose z is ``z_axis`` and whose x is M's X made normal to it."""
    z = z_axis / np.linalg.norm(z_axis)
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([x, y, z]).ravel())
    return quat


def build(model: Model, time_step: float = DEFAULT_TIME_STEP,
          gravity=(0.0, 0.0, -9.81), decorate=None) -> BuiltModel:
    """Compile ``model`` into a MuJoCo model.

    Parameters
    ----------
    model : Model
        A validated model (:func:`legsim.load_model`).
    time_step : float
        Integration step [s] (semi-implicit Euler).
    gravity : (3,) array_like
        Gravity in the world (rig) frame [m/s^2].
    decorate : callable, optional
        ``decorate(spec, bodies, origin)`` adds geoms, sites or bodies (footplate, contact
        ellipsoids) before compilation; ``bodies`` maps names to spec bodies.

    Returns
    -------
    BuiltModel
    """
    spec = mujoco.MjSpec()
    spec.modelname = model.meta.name
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = time_step
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.gravity = np.asarray(gravity, dtype=float)
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)

    children = _children(model)
    bodies = {"ground": spec.worldbody}
    origin = {"ground": np.zeros(3)}
    lock_names: list[tuple[str, str, str, bool]] = []  # (mj joint, model joint, dof, linear)
    cells: list[tuple[str, str]] = []

    def add(joint_name: str):
        j = model.joints[joint_name]
        parent = bodies[j.parent]
        loc = np.asarray(j.location.si, dtype=float)
        body = parent.add_body(name=j.child, pos=loc - origin[j.parent])
        b = model.bodies[j.child]
        body.mass = b.mass.si
        body.ipos = np.asarray(b.com.si) - loc
        body.inertia = np.asarray(b.inertia.si)
        body.explicitinertial = True
        bodies[j.child], origin[j.child] = body, loc
        kind = j.kind
        if kind is JointKind.BALL:
            body.add_joint(name=f"{joint_name}_ball", type=mujoco.mjtJoint.mjJNT_BALL)
        elif kind is JointKind.BRACKET:
            z = origin[j.parent] - loc
            body.add_site(name=f"load_cell_{j.load_cell.channel}", pos=[0, 0, 0],
                          quat=_site_quat(z))
            cells.append((j.load_cell.channel, j.child))
        else:
            axes = {"rotation": j.unit_axis("axis")}
            if kind is JointKind.CYLINDRICAL:
                axes["slide"] = j.unit_axis("axis")
            elif kind is JointKind.REVOLUTE_SLIDE:
                axes["slide"] = j.unit_axis("slide_axis")
            elif kind in (JointKind.UNIVERSAL, JointKind.UNIVERSAL_SLIDE):
                axes["second_rotation"] = j.unit_axis("second_axis")
                if kind is JointKind.UNIVERSAL_SLIDE:  # first: the slide turns no axis
                    axes["slide"] = j.unit_axis("slide_axis")
            for dof in kind.dofs:
                linear = kind.is_linear(dof)
                mj_type = mujoco.mjtJoint.mjJNT_SLIDE if linear else mujoco.mjtJoint.mjJNT_HINGE
                body.add_joint(name=f"{joint_name}_{dof}", type=mj_type, axis=axes[dof],
                               pos=[0, 0, 0])
                lock_names.append((f"{joint_name}_{dof}", joint_name, dof, linear))
        for child_joint in children.get(j.child, []):
            add(child_joint)

    for root_joint in children["ground"]:
        add(root_joint)

    for mj_joint, _, _, _ in lock_names:
        spec.add_equality(name=f"lock_{mj_joint}", type=mujoco.mjtEq.mjEQ_JOINT,
                          name1=mj_joint, active=False, solref=LOCK_SOLREF, solimp=LOCK_SOLIMP,
                          data=np.zeros(mujoco.mjNEQDATA))
    for channel, _ in cells:
        spec.add_sensor(name=f"{channel}_force", type=mujoco.mjtSensor.mjSENS_FORCE,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"load_cell_{channel}")
        spec.add_sensor(name=f"{channel}_torque", type=mujoco.mjtSensor.mjSENS_TORQUE,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"load_cell_{channel}")
    if decorate is not None:
        decorate(spec, bodies, origin)

    try:
        mj = spec.compile()
    except ValueError as exc:  # what the schema let through and MuJoCo cannot build
        from legsim.model.loader import ModelError

        raise ModelError(f"the engine cannot build this model: {' '.join(str(exc).split())}") \
            from None
    if not (mj.jnt_stiffness.any() or mj.dof_damping.any() or mj.nu or mj.ntendon):
        # our force families carry every spring and damper: MuJoCo's passive and actuation
        # stages would only add zeros (bit for bit the same state; 10-15 % of a bare step)
        mj.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SPRING
                                   | mujoco.mjtDisableBit.mjDSBL_DAMPER
                                   | mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    dofs = {}
    for mj_joint, joint_name, dof, linear in lock_names:
        jid = mj.joint(mj_joint).id
        dofs[mj_joint] = Dof(joint_name, dof, mj_joint, linear, int(mj.jnt_qposadr[jid]),
                             int(mj.jnt_dofadr[jid]), mj.equality(f"lock_{mj_joint}").id)
    balls = {}
    for name, j in model.joints.items():
        if j.kind is JointKind.BALL:
            jid = mj.joint(f"{name}_ball").id
            balls[name] = Dof(name, "ball", f"{name}_ball", False, int(mj.jnt_qposadr[jid]),
                              int(mj.jnt_dofadr[jid]), -1)
    sensors = [LoadCellSensor(c, body, int(mj.sensor(f"{c}_force").adr[0]),
                              int(mj.sensor(f"{c}_torque").adr[0])) for c, body in cells]
    body_ids = {name: mj.body(name).id for name in model.bodies}
    body_ids["ground"] = 0
    return BuiltModel(model, mj, body_ids, dofs, balls, sensors,
                      {k: v for k, v in origin.items()})
