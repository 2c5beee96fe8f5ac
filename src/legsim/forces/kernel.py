"""The per-step force kernel: every force family in one compiled call.

``ForceSystem`` owns the parameter, state and output arrays of each family (built once from a
:class:`~legsim.engine.build.BuiltModel`) and the generated call that evaluates them all
between ``mj_step1`` and ``mj_step2``.

The families are the ``FAMILY`` declarations of their modules, in ``FAMILIES_IN_ORDER``; the
compiled call, ``commit_states``, ``record_state`` and the argument tuple are generated from
them (:mod:`legsim.forces.registry`, which says how to add a family). The compiled step loop
(:mod:`legsim.engine.loop`) calls ``evaluate_step`` with ``ForceSystem.packed``: the arrays
of ``ForceSystem.arguments`` (their layout is ``KERNEL_ARGUMENTS``, ``family.array`` by name)
packed into one block, and the families' compiled kernels by address
(:mod:`legsim.forces.compiled_call`); it reads arrays out of the block by the ``ARG_*``
positions (``argument("plane_contact.plate")``).

The force-element contract, shared by every family (joint restraints, belts, plane contacts,
ellipsoid contacts, rig loads):

1. Parameters are plain arrays built once; no Python runs per element per step.
2. A family reads the engine's arrays and its committed ``state``, and writes its loads into
   ``qfrc`` (joint-space, for torques internal to a joint) or ``xfrc`` (world-frame body wrenches
   about the body's centre of mass, for everything that acts on a body, so that the bracket load
   cells read right).
3. Internal states (hysteresis peaks, Maxwell elongations, warm starts, dissipated energy) are
   written to ``next_state`` as a trial; once the step is accepted (after ``mj_step2``) the
   engine copies ``next_state`` into ``state``: ``commit()`` in the plain loop,
   ``commit_states`` in the compiled one, so a table's commit must be nothing but that copy.
4. Each element writes its channels into its row of ``out`` (force, stored and dissipated energy
   included), so results never need a second evaluation; energies may be skipped on steps that are
   not recorded (``with_energy``).
5. The kernel returns 0, or a code naming the element that cannot go on (``describe_status``).
6. A kernel allocates nothing per step: its scratch rows are a table array (``work``), since a
   numpy allocation in compiled code costs about as much as a small element's whole evaluation.
"""

from __future__ import annotations

import copy

import numpy as np

from legsim.forces import belt as blt
from legsim.forces import contact, contact_ellipsoid, contact_plane, restraint, rig_loads
from legsim.forces.compiled_call import pack
from legsim.forces.laws import LawPool
from legsim.forces.registry import STATUS_STRIDE, Kernel  # noqa: F401 (status codes)

#: the parameter columns that set how fast the leg creeps (``ForceSystem.hasten_creep``):
#: (table, columns, True where a faster creep divides them)
_SLIP = [contact.FRICTION_VELOCITY, contact.INV_MASS, contact.INV_INERTIA, contact.INV_MASS2,
         contact.INV_INERTIA2]
CREEP_RATES = (("belts", [blt.MAXWELL_DAMPING], True), ("plane_contacts", _SLIP, False),
               ("ellipsoid_contacts", _SLIP, False))

#: the force families, in the order the kernel evaluates them
FAMILIES_IN_ORDER = (restraint.FAMILY, blt.FAMILY, contact_plane.FAMILY, contact_ellipsoid.FAMILY,
                     rig_loads.FAMILY)
FAMILIES = tuple(f.name for f in FAMILIES_IN_ORDER)
#: the compiled call of the model's families (the compiled step loop's)
STANDARD = Kernel(FAMILIES_IN_ORDER)
evaluate_forces, commit_states, record_state = STANDARD.evaluate, STANDARD.commit, STANDARD.record
#: ``evaluate_forces`` reading the arrays from the packed block, calling the kernels by
#: address (the compiled loop's, inlined there)
evaluate_step = STANDARD.evaluate_step

#: the kernel's array arguments after (time, dt, with_energy), as ``ForceSystem.arguments``
#: returns them: the engine's arrays, then ``family.array`` of each family, then qfrc, xfrc
KERNEL_ARGUMENTS = STANDARD.arguments


def argument(name: str) -> int:
    """Position of an argument (``"qpos"``, ``"belt.out"``) in ``KERNEL_ARGUMENTS``."""
    return STANDARD.position[name]


ARG_QPOS, ARG_QVEL, ARG_XPOS = argument("qpos"), argument("qvel"), argument("xpos")
ARG_PLATE, ARG_RIG_F = argument("plane_contact.plate"), argument("rig.f_par")
ARG_PLATE_OUT = argument("plane_contact.out")
#: the recording fields the generated ``record_state`` writes after the engine's seven
RECORDED = STANDARD.fields


#: what ``ForceSystem.bind`` keeps of one MjData (a copy or a pickle binds to its own)
_BOUND_VIEWS = ("_args", "_data", "_packed", "_data_arrays")


class ForceSystem:
    """All force elements of a built model, ready for the step loop."""

    def __init__(self, built, rig_loads=(), families=FAMILIES_IN_ORDER, **options):
        """``families``: the :class:`~legsim.forces.registry.Family` declarations to evaluate,
        in order (the model's by default; another tuple compiles its own kernel, and the
        engine then takes its steps in the plain loop); ``options`` go to the families' table
        builders (``rig_loads`` to the rig's)."""
        self.kernel = STANDARD if tuple(families) == FAMILIES_IN_ORDER else Kernel(families)
        self.pool = LawPool()
        options = {"rig_loads": rig_loads, **options}
        for family in self.kernel.families:
            setattr(self, family.attribute, family.make_table(built, self.pool, options))
        self.law_x, self.law_y, self.law_n = self.pool.arrays()
        self._rootid = np.ascontiguousarray(built.mj.body_rootid, dtype=np.int64)
        self._args = self._packed = self._data = self._data_arrays = None
        self._creep_rates = {}  # the model's values of CREEP_RATES, kept by hasten_creep

    def __deepcopy__(self, memo):
        # the bound argument list views one MjData's buffers: a copy binds to its own data
        new = self.__class__.__new__(self.__class__)
        memo[id(self)] = new
        for key, value in self.__dict__.items():
            if key == "kernel":  # compiled code: shared
                new.kernel = value
                continue
            setattr(new, key, None if key in _BOUND_VIEWS
                    else copy.deepcopy(value, memo))
        return new

    def __getstate__(self):
        # pickled (sent to another process): the bound arguments view this process's MjData
        return {key: None if key in _BOUND_VIEWS else value for key, value in self.__dict__.items()}

    def families(self):
        """(name, table) of each family, in kernel order."""
        return [(f.name, getattr(self, f.attribute)) for f in self.kernel.families]

    def arguments(self, data) -> tuple:
        """The kernel's array arguments (``KERNEL_ARGUMENTS``) for one MjData."""
        if self._args is None or self._data is not data:
            self.bind(data)
        return self._args

    def bind(self, data) -> tuple:
        """Fix the argument list for one MjData (its arrays keep their addresses) and return it:
        the same tuple as before while every argument is the same array (the compiled loop
        then reuses what it prepared from it), a new one when a table or the data changed."""
        if self._data is not data:
            self._data_arrays = self.kernel.data_arrays(data)
        tables = [getattr(self, f.attribute) for f in self.kernel.families]
        args = self.kernel.bind(self._data_arrays, self._rootid,
                                (self.law_x, self.law_y, self.law_n), tables)
        old = self._args
        if old is None or len(old) != len(args) or any(a is not b for a, b in zip(args, old)):
            self._args = args
        self._data = data
        return self._args

    def packed(self, data, meanwhile=None) -> tuple[int, object, tuple[int, ...]]:
        """The compiled loop's view of ``arguments(data)``: the address of the packed block,
        its tuple type, and the family kernels' addresses (``block``, ``arguments`` and
        ``entries`` of ``evaluate_step``; :mod:`legsim.forces.compiled_call`). Packed again
        only when an argument is another array than last time; the block is held here.
        ``meanwhile(packed)``: what to compile while a second process compiles kernels on a
        first run, given the three with placeholder entries of the same type
        (:meth:`~legsim.forces.registry.Kernel.entry_points`)."""
        args = self.arguments(data)
        if self._packed is None or args is not self._packed[0]:  # bind keeps an unchanged tuple
            block, tuple_type = pack(args)
            address = block.ctypes.data

            def waiting(entries):
                if meanwhile is not None:
                    meanwhile((address, tuple_type, entries))

            entries = self.kernel.entry_points(tuple_type, waiting)
            self._packed = (args, block, (address, tuple_type, entries))
        return self._packed[2]

    def evaluate(self, data, dt: float, with_energy: bool = True) -> int:
        """Write all loads into ``data.qfrc_applied`` and ``data.xfrc_applied``."""
        if self._args is None or self._data is not data:
            self.bind(data)
        return self.kernel.evaluate(data.time, dt, with_energy, *self._args)

    def relax_maxwell(self, data, dt: float) -> None:
        """Start every Maxwell element relaxed at the current pose (a leg long at rest): its
        damper takes up the present elongation beyond the branch's slack (and the belt's
        longest length so far counts this pose, whose length set the damper)."""
        self.evaluate(data, dt, with_energy=False)
        length = self.belts.out[:, blt.OUT_LENGTH]
        elongation = np.maximum(length - self.belts.f_par[:, blt.MAXWELL_SLACK], 0.0)
        longest = np.maximum(self.belts.state[:, blt.LONGEST], length)
        for state in (self.belts.state, self.belts.next_state):
            state[:, blt.E_D] = elongation
            state[:, blt.LONGEST] = longest

    def hasten_creep(self, factor: float) -> None:
        """Run the leg's slow creep ``factor`` times faster from now on (1 restores the model's
        values): the Maxwell dampers (damping divided by ``factor``) and the contacts'
        regularised friction, whose slip velocity v_s + mu F_n dt w (``contact.friction_force``)
        is multiplied by ``factor`` through v_s and w. At ``factor`` times the speeds both give
        the forces of the old speeds, so a leg slow enough to be quasi-static takes the same
        path in 1/``factor`` of the time (``scenario.run._settle``)."""
        for name, columns, divide in CREEP_RATES:
            table = getattr(self, name, None)
            if table is None:
                continue
            if name not in self._creep_rates:
                self._creep_rates[name] = table.f_par[:, columns].copy()
            original = self._creep_rates[name]
            table.f_par[:, columns] = original / factor if divide else original * factor

    def set_parameter(self, attribute: str, row: int, column: int, value: float) -> None:
        """Set one ``f_par`` value of table ``attribute`` (``"belts"``), as the model's value
        too where ``hasten_creep`` keeps one to restore."""
        getattr(self, attribute).f_par[row, column] = value
        for name, columns, _ in CREEP_RATES:
            if name == attribute and column in columns and name in self._creep_rates:
                self._creep_rates[name][row, columns.index(column)] = value

    def commit(self):
        """Accept the trial states of every family."""
        for _, table in self.families():
            table.commit()

    def describe_status(self, status: int) -> str:
        """The element a non-zero status code names."""
        return self.kernel.describe_status(status, [table for _, table in self.families()])
