"""The model file's schema: bodies, joints, their restraints.

Every position and axis is written in the leg frame M of ``docs/geometry.md`` with the leg in its
neutral pose (all joints at zero, every body frame parallel to M):

* origin at the ankle joint centre; +X anterior along the foot; +Z up the tibia;
* +Y = Z x X, to the subject's left: medial for this right leg.

The file is parsed into these frozen objects; the engine never sees the file.
"""

from __future__ import annotations

from enum import Enum

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from legsim.model.contacts import Ellipsoid, EllipsoidContact, PlaneContact, check_contacts
from legsim.model.injury import InjurySection, check_elements
from legsim.model import units
from legsim.model.laws import Law
from legsim.model.quantity import Q
from legsim.model.tissues import AchillesTendon, Belt, check_tissues

_FROZEN = ConfigDict(extra="forbid", frozen=True)


class JointKind(str, Enum):
    """Joint types of Table 2, each a fixed set of degrees of freedom (``dofs``)."""

    CYLINDRICAL = "cylindrical"        # hinge + slide on one axis (hip)
    REVOLUTE_SLIDE = "revolute_slide"  # hinge about axis + slide along slide_axis (knee)
    UNIVERSAL = "universal"            # hinge about axis, then about second_axis
    UNIVERSAL_SLIDE = "universal_slide"  # slide along slide_axis, then a universal (ankle)
    REVOLUTE = "revolute"
    BALL = "ball"                      # three Cardan angles X-Y'-Z'' (midtarsal)
    BRACKET = "bracket"                # 0 DOF, a load cell (tibia and fibula sections)

    @property
    def dofs(self) -> tuple[str, ...]:
        """Names of the degrees of freedom, in MuJoCo order."""
        return {
            JointKind.CYLINDRICAL: ("rotation", "slide"),
            JointKind.REVOLUTE_SLIDE: ("rotation", "slide"),
            JointKind.UNIVERSAL: ("rotation", "second_rotation"),
            JointKind.UNIVERSAL_SLIDE: ("slide", "rotation", "second_rotation"),
            JointKind.REVOLUTE: ("rotation",),
            JointKind.BALL: ("cardan_1", "cardan_2", "cardan_3"),
            JointKind.BRACKET: (),
        }[self]

    def is_linear(self, dof: str) -> bool:
        """True for a translational degree of freedom."""
        return dof == "slide"


#: the lightest body and smallest principal inertia the engine is given: far below any bone of
#: the leg (the lightest, the distal fibula, is 20 g and 1.75e-7 kg m^2) and far above the 1e-15
#: under which MuJoCo refuses to build a moving body
MIN_MASS_KG = 1e-6
MIN_INERTIA_KG_M2 = 1e-12


class Body(BaseModel):
    """A rigid body: Table 1 inertia, centre of mass in M (neutral pose).

    The principal axes of inertia are the body's axes, parallel to M in the neutral pose.
    """

    model_config = _FROZEN

    description: str = ""
    mass: Q("mass", positive=True)
    inertia: Q("inertia", 3, positive=True)
    com: Q("length", 3)

    @field_validator("mass")
    @classmethod
    def _buildable_mass(cls, q):
        if q.si < MIN_MASS_KG:
            raise ValueError(f"value {q.value:g} {q.unit} is below {MIN_MASS_KG:g} kg, lighter "
                             f"than the engine can integrate")
        return q

    @field_validator("inertia")
    @classmethod
    def _buildable_inertia(cls, q):
        if float(np.min(q.si)) < MIN_INERTIA_KG_M2:
            raise ValueError(f"a principal inertia is below {MIN_INERTIA_KG_M2:g} kg m^2, smaller "
                             f"than the engine can integrate")
        return q

    @field_validator("inertia")
    @classmethod
    def _triangle(cls, q):
        i = np.asarray(q.si)
        for j in range(3):
            if i[j] > i[(j + 1) % 3] + i[(j + 2) % 3] * (1 + 1e-9):
                raise ValueError(
                    "principal inertias violate the triangle inequality "
                    f"(I{'xyz'[j]*2} = {q.value[j]:g} > sum of the other two)")
        return q


class EngagedFrom(str, Enum):
    """When a restraint starts acting. Rig elements that hold the leg where the positioning
    phase left it take the coordinate's value at that moment as their neutral."""

    START = "start"                  # from the beginning, about the file's neutral
    UNLOCK = "unlock"                # when the joint is unlocked (the femur fixture)
    HARNESS_LOCK = "harness_lock"    # when the harness mass is locked (the knee's slide)


class Restraint(BaseModel):
    """Restraint of one degree of freedom: loading function, hysteresis, damping.

    Generalised force on the joint coordinate q (positive q = positive rotation about, or
    translation along, the joint axis)::

        Q = -(F_el(q - q0) + c dq/dt)

    with F_el the loading function under MADYMO hysteresis model 1 (``unloading_slope``,
    ``elastic_limit``; absent slope = elastic).
    """

    model_config = _FROZEN

    loading: Law
    damping: Q("rotational_damping", nonnegative=True) | Q(
        "linear_damping", nonnegative=True) | None = None
    neutral: Q("angle") | Q("length") | None = None
    engaged_from: EngagedFrom = EngagedFrom.START
    unloading_slope: Q("rotational_stiffness", positive=True) | Q(
        "linear_stiffness", positive=True) | None = None
    elastic_limit: Q("angle", nonnegative=True) | Q("length", nonnegative=True) | None = None


class LoadCell(BaseModel):
    """Where a bracket reports its section force and moment."""

    model_config = _FROZEN

    channel: str = Field(pattern=r"^[a-z][a-z0-9_]*$")


class Joint(BaseModel):
    """A joint between a parent and a child body, at ``location`` (M, neutral pose)."""

    model_config = _FROZEN

    description: str = ""
    kind: JointKind
    parent: str
    child: str
    location: Q("length", 3)
    axis: Q("dimensionless", 3) | Q("angle", 2) | None = None
    second_axis: Q("dimensionless", 3) | None = None
    slide_axis: Q("dimensionless", 3) | None = None
    restraints: dict[str, Restraint] = {}
    load_cell: LoadCell | None = None

    @model_validator(mode="after")
    def _axes(self):
        needs = {
            JointKind.CYLINDRICAL: {"axis"},
            JointKind.REVOLUTE_SLIDE: {"axis", "slide_axis"},
            JointKind.UNIVERSAL: {"axis", "second_axis"},
            JointKind.UNIVERSAL_SLIDE: {"axis", "second_axis", "slide_axis"},
            JointKind.REVOLUTE: {"axis"},
            JointKind.BALL: set(),
            JointKind.BRACKET: set(),
        }[self.kind]
        for name in ("axis", "second_axis", "slide_axis"):
            given = getattr(self, name) is not None
            if name in needs and not given:
                raise ValueError(f"a {self.kind.value} joint needs {name}")
            if name not in needs and given:
                raise ValueError(f"a {self.kind.value} joint takes no {name}")
            if given and getattr(self, name).unit != "deg" and np.linalg.norm(
                    getattr(self, name).si) < 1e-9:
                raise ValueError(f"{name} has zero length")
        unknown = set(self.restraints) - set(self.kind.dofs)
        if unknown:
            raise ValueError(
                f"no degree of freedom {', '.join(sorted(unknown))} in a {self.kind.value} joint "
                f"(it has {', '.join(self.kind.dofs) or 'none'})")
        for dof, r in self.restraints.items():
            want = "length" if self.kind.is_linear(dof) else "angle"
            if r.loading.dimensions()[0] != want:
                raise ValueError(f"restraints.{dof}.loading: x_unit must be a {want} unit")
            load = "force" if want == "length" else "moment"  # a rotation is restrained by a moment
            if r.loading.dimensions()[1] != load:
                raise ValueError(f"restraints.{dof}.loading: y_unit {r.loading.y_unit!r} is not a "
                                 f"{load} unit (a {want} restraint gives a {load}: use "
                                 f"{', '.join(repr(u) for u in units.UNITS[load])})")
            for name, dims in (("damping", ("linear_damping", "rotational_damping")),
                               ("unloading_slope", ("linear_stiffness", "rotational_stiffness"))):
                q = getattr(r, name)
                dim = dims[0] if want == "length" else dims[1]
                if q is not None and units.normalise(q.unit) not in units.UNITS[dim]:
                    raise ValueError(f"restraints.{dof}.{name}: unit {q.unit!r} is not a "
                                     f"{dim.replace('_', ' ')} unit")
            for name in ("neutral", "elastic_limit"):
                q = getattr(r, name)
                if q is not None and (q.unit in ("m", "mm", "cm")) != (want == "length"):
                    raise ValueError(f"restraints.{dof}.{name}: unit must be a {want} unit")
            if r.unloading_slope is not None:
                span = (-0.1, 0.1) if want == "length" else (-np.pi / 2, np.pi / 2)
                steepest = r.loading.max_slope(*span)
                if r.unloading_slope.si < steepest * (1 - 1e-9):
                    raise ValueError(
                        f"restraints.{dof}.unloading_slope ({r.unloading_slope.si:g} SI) is "
                        f"below the loading function's steepest slope ({steepest:g} SI)")
        if (self.load_cell is not None) != (self.kind is JointKind.BRACKET):
            raise ValueError("a load_cell belongs to a bracket joint, and every bracket has one")
        if self.kind in (JointKind.UNIVERSAL, JointKind.UNIVERSAL_SLIDE):
            a, b = self.unit_axis("axis"), self.unit_axis("second_axis")
            if abs(float(a @ b)) > 0.999:
                raise ValueError("second_axis is parallel to axis")
        return self

    def unit_axis(self, name: str = "axis") -> np.ndarray:
        """The unit vector of an axis in M. An axis given as two angles is (azimuth about Z from
        +X, elevation above the XY plane), as the Inman subtalar axis is written."""
        q = getattr(self, name)
        if q.unit == "deg" or len(np.atleast_1d(q.si)) == 2:
            azimuth, elevation = q.si
            v = np.array([np.cos(elevation) * np.cos(azimuth),
                          np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
        else:
            v = np.asarray(q.si, dtype=float)
        return v / np.linalg.norm(v)


class RigPoint(BaseModel):
    """A point on a body (M, neutral pose) where the rig acts."""

    model_config = _FROZEN
    body: str
    point: Q("length", 3)


class Rig(BaseModel):
    """The test rig around the leg: the preload harness and the bracing pull (paper, Model
    environment). Their magnitudes are scenario values; their attachment and the stiffness of the
    harness once its mass is locked are the rig's, one rig for every scenario. The harness pulls
    along its body's -Z (toward the foot): that body (the tibia) carries the leg frame in which
    a scenario places the leg and pitches and rolls the footplate."""

    model_config = _FROZEN
    harness: RigPoint
    harness_locked_stiffness: Q("linear_stiffness", positive=True)
    bracing: RigPoint


class Posture(BaseModel):
    """The joints a scenario's posture keys set and the positioning locks (model file
    ``[posture]``): the scenario's knee flexion is the ``knee`` joint's rotation; the ``hip``
    joint is turned to -90 deg minus it, so that the leg's tibia lies along the rig's +X; the
    ankle's dorsiflexion is minus the ``ankle`` joint's rotation (its positive sense is
    plantarflexion); every coordinate of the ``locked_while_approaching`` joints is held from
    the start of the positioning until heel and ball touch the footplate."""

    model_config = _FROZEN
    knee: str
    hip: str
    ankle: str
    locked_while_approaching: list[str] = []


class Meta(BaseModel):
    """What the model is, and which frame its numbers are in."""

    model_config = _FROZEN

    name: str
    description: str
    frame: str
    references: dict[str, str] = {}


class Model(BaseModel):
    """A lower-extremity model: the validated content of one model file."""

    model_config = _FROZEN

    meta: Meta
    root: str = Field(description="the body jointed to the rig (ground)")
    bodies: dict[str, Body]
    joints: dict[str, Joint]
    ligaments: dict[str, Belt] = {}
    muscles: dict[str, Belt] = {}
    achilles: AchillesTendon | None = None
    _tissues = model_validator(mode="after")(check_tissues)
    contact_ellipsoids: dict[str, Ellipsoid] = {}
    plane_contacts: dict[str, PlaneContact] = {}
    ellipsoid_contacts: dict[str, EllipsoidContact] = {}
    _contacts = model_validator(mode="after")(check_contacts)
    injury: InjurySection | None = None
    rig: Rig | None = None
    posture: Posture | None = None

    @model_validator(mode="after")
    def _tree(self):
        if self.root not in self.bodies:
            raise ValueError(f"root body {self.root!r} is not in [bodies]")
        seen_child = {}
        for name, j in self.joints.items():
            for end in ("parent", "child"):
                body = getattr(j, end)
                if body != "ground" and body not in self.bodies:
                    raise ValueError(f"joints.{name}.{end}: no body {body!r} in [bodies]")
            if j.child in seen_child:
                raise ValueError(f"joints.{name}.child: body {j.child!r} already has a parent "
                                 f"joint ({seen_child[j.child]}): the model must be a tree")
            seen_child[j.child] = name
            if j.child == "ground":
                raise ValueError(f"joints.{name}.child: ground cannot be a child")
        orphans = set(self.bodies) - set(seen_child)
        if orphans:
            raise ValueError(f"bodies without a joint to a parent: {', '.join(sorted(orphans))}")
        # every body must reach ground without cycles
        parent_of = {j.child: j.parent for j in self.joints.values()}
        for body in self.bodies:
            path, b = [], body
            while b != "ground":
                if b in path:
                    raise ValueError(f"joints form a loop through {' -> '.join(path)}")
                path.append(b)
                b = parent_of[b]
        if self.rig is not None:
            for name in ("harness", "bracing"):
                if getattr(self.rig, name).body not in self.bodies:
                    raise ValueError(f"rig.{name}.body: no body "
                                     f"{getattr(self.rig, name).body!r} in [bodies]")
        if self.posture is not None:
            self._check_posture()
        roots = [j.child for j in self.joints.values() if j.parent == "ground"]
        if roots != [self.root]:
            raise ValueError(f"exactly the root body {self.root!r} must be jointed to ground "
                             f"(found {roots})")
        check_elements(self.injury, self.ligaments,
                       {j.load_cell.channel for j in self.joints.values() if j.load_cell})
        return self

    def _check_posture(self) -> None:
        for role in ("knee", "hip", "ankle"):
            name = getattr(self.posture, role)
            if name not in self.joints:
                raise ValueError(f"posture.{role}: no joint {name!r} in [joints]")
            if "rotation" not in self.joints[name].kind.dofs:
                raise ValueError(f"posture.{role}: joint {name!r} ({self.joints[name].kind.value}) "
                                 "has no rotation for the scenario's angle to set")
        for name in self.posture.locked_while_approaching:
            if name not in self.joints:
                raise ValueError(f"posture.locked_while_approaching: no joint {name!r} in "
                                 "[joints]")
