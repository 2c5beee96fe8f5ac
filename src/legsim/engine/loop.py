"""The compiled step loop: many steps per call, no Python between them.

One step, exactly as the plain loop in :mod:`legsim.engine.step` takes it::

    mj_step1                          (libmujoco, called from compiled code)
    prescribed footplate and rig loads for this step, if any; or the free plate's row
    evaluate_forces                   every family, trial states (energies on recorded steps)
    record_state                      on recorded steps, before mj_step2
    mj_step2
    commit_states                     the step is accepted: trial states become the states
    free plate                        its motion advances under this step's plate loads
    record the sensors                mj_step2 computed them for the state at the step's start

States advance only on accepted steps: a step whose kernel returns a non-zero status ends the
call before ``mj_step2`` and before the commit, as in the plain loop.

MuJoCo's sensors and energy are computed on recorded steps and on the last step of an advance
only (``m.opt`` flags switched from compiled code, restored after every call): nothing else reads
them and nothing they compute feeds the dynamics, so the trajectory is the same bit for bit.

What a scenario changes during a run (the footplate, the rig load magnitudes) is computed ahead
for a window of steps by the ``prescribe`` method of ``Engine.on_step`` (see
:class:`~legsim.engine.step.Engine`) and applied here step by step. A free footplate (an
impactor drive, :mod:`legsim.engine.free_plate`) is integrated here instead, step by step, from
the contact loads of each step. A ``stop`` callback is
Python: with one, a call ends after each recorded step so that ``stop`` sees that snapshot. A
contact stop (:class:`~legsim.engine.contact_stop.ContactStop`) is data instead: the loop checks
it itself at the same recorded steps and ends the advance at the same step, without the returns.
"""

from __future__ import annotations

import weakref

import mujoco
import numba
import numpy as np

from legsim.engine import free_plate as fpl
from legsim.engine.contact_stop import ContactStop, reached
from legsim.engine.errors import RUNAWAY_SPEED, SimulationError
from legsim.engine.native import (
    as_pointer,
    borrowed,
    data_time_offset,
    float64_at,
    int32_at,
    mj_step1,
    mj_step2,
    option_flags,
)
from legsim.engine.recording import FIELDS, Segment, row_layout
from legsim.forces.compile_options import KERNEL
from legsim.forces.compiled_call import argument_at, pack
from legsim.forces.contact_plane import OUT_PLATE
from legsim.forces.kernel import (
    ARG_PLATE,
    ARG_PLATE_OUT,
    ARG_QVEL,
    ARG_RIG_F,
    commit_states,
    evaluate_step,
    record_state,
)
from legsim.forces.registry import copy_vector
from legsim.forces.rig_loads import MAGNITUDE

try:  # numba's own argument fingerprint: private, so a numba without it takes the slow call
    from numba._dispatcher import compute_fingerprint as fingerprint
except ImportError:  # pragma: no cover - numba 0.59-0.68 have it
    fingerprint = None

#: steps prescribed (and, without a stop callback, taken) per call
WINDOW = 4096
#: status of a call that ended on a runaway or non-finite speed at a recorded step
RUNAWAY = -1
#: status of a call that a contact stop ended at a recorded step
CONTACT = -2
#: the sensors' field in a recording segment (the last; mj_step2 computes them)
SENSOR = FIELDS.index("sensor")
#: the arguments of a loop with no contact stop
_NO_CONTACT_STOP = ContactStop((), 0.0)
#: offsets of the option flags in the mjModel struct (libmujoco's layout: found once)
_OFFSETS: list[tuple[tuple[int, int], int]] = []
#: each live recording segment's packed arrays (``_packed_fields``)
_PACKED_SEGMENTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
#: the segments of no rows, by layout (``_idle_segment``)
_IDLE: dict[tuple, Segment] = {}
#: each live engine's ``_Bound``
_BOUND: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
#: run_steps' compiled code, its type references, by the types of its arguments (``_run_steps``)
_ENTRIES: dict[tuple, tuple] = {}
#: the option bits of the steps that neither record nor end an advance
_SENSOR_OFF = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
_ENERGY_ON = int(mujoco.mjtEnableBit.mjENBL_ENERGY)
#: and of every step of an advance with no lock active (no constraint for MuJoCo to solve)
_CONSTRAINT_OFF = int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)


@numba.njit(cache=True, inline="always")
def _speeds_ok(qvel, limit):
    for v in qvel:
        if not abs(v) < limit:  # NaN fails too
            return False
    return True


@numba.njit(**KERNEL)
def run_steps(model, data, steps, first_step, time, dt, record_every, stop_at_record,
              runaway_speed, kernel_block, kernel_types, kernel_entries, mj_arrays, plate_plan,
              rig_plan, prescribed, record_block, record_types, row, flags, clock, all_stages,
              lean_stages, last_complete, free_plate, contact_rows, contact_ends, contact_force):
    """Take up to ``steps`` steps of the engine whose MjModel/MjData live at ``model``/``data``.

    Parameters
    ----------
    model, data : int
        ``MjModel._address`` and ``MjData._address``.
    steps, first_step : int
        Steps to take; index of the first one in the current advance (for ``record_every``).
    time, dt : float
        ``d.time`` at the first step [s] and the time step [s].
    record_every : int
        Record the steps whose index is a multiple of it (0: none).
    stop_at_record : bool
        Return after the first recorded step (a Python ``stop`` callback looks at it).
    runaway_speed : float
        Largest |qvel| accepted at a recorded step [rad/s or m/s].
    kernel_block, kernel_types, kernel_entries : int, numba type, tuple of int
        ``ForceSystem.packed(data)``: the force arguments packed into one block, its tuple
        type, the family kernels' addresses (:mod:`legsim.forces.compiled_call`).
    mj_arrays : tuple
        ``(d.energy, d.xquat, d.eq_active, d.sensordata)``.
    plate_plan, rig_plan : ndarray, shapes (steps, 9) and (steps, nrig)
        Footplate (point, normal, velocity) and rig load magnitudes [N] of each step.
    prescribed : bool
        Apply the plans (False: the footplate and rig loads stay as they are).
    record_block, record_types : int, numba type
        The arrays of a recording segment, in ``recording.FIELDS`` order, packed into one
        block (:func:`legsim.forces.compiled_call.pack`), and their tuple type.
    row : int
        First free row of the segment.
    flags : (int, int)
        Byte offsets of ``opt.disableflags`` and ``opt.enableflags`` in the mjModel struct
        (``native.option_flags``; negative: leave the flags alone).
    clock : int
        Byte offset of ``time`` in the mjData struct (``native.data_time_offset``; negative:
        unknown, the caller then checks once per call). A clock that does not read the loop's
        time after a step means MuJoCo reset the state: the loop returns, the caller raises.
    all_stages, lean_stages : (int, int)
        (disableflags, enableflags) of steps that record (sensors and energy on) and of steps
        that do not (off: nothing reads them, and nothing they compute feeds the dynamics).
    last_complete : bool
        The last step computes all stages too (it ends the advance: ``d.sensordata`` and
        ``d.energy`` are left as the plain loop leaves them).
    free_plate : ndarray, shape (free_plate.STATE_SIZE,)
        A free footplate's state (:mod:`legsim.engine.free_plate`), advanced in place; a mass
        of 0: none (the plate row is prescribed or stays as it is).
    contact_rows, contact_ends, contact_force : ndarray, ndarray, float
        A contact stop (``ContactStop.rows``, ``.ends``, ``.force_N``): return with ``CONTACT``
        after the first recorded step at which it holds; no groups (``ends`` empty): none.

    Returns
    -------
    (int, int, int, float)
        Steps taken (accepted), status (0, a kernel status, ``RUNAWAY`` or ``CONTACT``), the
        next free row,
        and the time after the last step taken [s].
    """
    m, d = as_pointer(model), as_pointer(data)
    energy, xquat, eq_active, sensordata = borrowed(mj_arrays)
    qvel = argument_at(kernel_block, kernel_types, ARG_QVEL)
    plate = argument_at(kernel_block, kernel_types, ARG_PLATE)
    rig_f = argument_at(kernel_block, kernel_types, ARG_RIG_F)
    contact_out = argument_at(kernel_block, kernel_types, ARG_PLATE_OUT)
    plate_loads = contact_out[:, OUT_PLATE:OUT_PLATE + 3]
    watch_contact = contact_ends.shape[0] > 0
    free = free_plate[fpl.MASS] > 0.0
    switch = flags[0] >= 0 and flags[1] >= 0
    disable = numba.carray(int32_at(model + max(flags[0], 0)), (1,))
    enable = numba.carray(int32_at(model + max(flags[1], 0)), (1,))
    watch = clock >= 0
    clock_now = numba.carray(float64_at(data + max(clock, 0)), (1,))
    for k in range(steps):
        recorded = record_every > 0 and (first_step + k) % record_every == 0
        if switch:
            stages = all_stages if recorded or (last_complete and k == steps - 1) else lean_stages
            disable[0], enable[0] = stages[0], stages[1]
        mj_step1(m, d)
        if prescribed:
            for c in range(plate.shape[0]):
                plate[c] = plate_plan[k, c]
            for r in range(rig_f.shape[0]):
                rig_f[r, MAGNITUDE] = rig_plan[k, r]
        if free:
            fpl.place(free_plate, plate)
        status = evaluate_step(time, dt, recorded, kernel_block, kernel_types, kernel_entries)
        if status != 0:
            return k, status, row, time
        if recorded:
            record_state(record_block, record_types, row, time, kernel_block, kernel_types,
                         energy, xquat, eq_active)
        mj_step2(m, d)
        commit_states(kernel_block, kernel_types)
        if free:
            fpl.advance(free_plate, plate_loads, dt)
        time += dt
        if watch and clock_now[0] != time:  # reset, its clock too, on a NaN or huge qacc
            return k + 1, 0, row, time
        if recorded:
            copy_vector(argument_at(record_block, record_types, SENSOR), row, sensordata)
            row += 1
            if not _speeds_ok(qvel, runaway_speed):
                return k + 1, RUNAWAY, row, time
            if stop_at_record:
                return k + 1, 0, row, time
            if watch_contact and reached(contact_out, contact_rows, contact_ends, contact_force):
                return k + 1, CONTACT, row, time
    return steps, 0, row, time


#: positions of run_steps' type-reference arguments (typed by identity in ``_run_steps``)
_TYPE_REFS = tuple(sorted(run_steps.py_func.__code__.co_varnames.index(name)
                          for name in ("kernel_types", "record_types")))


def _records_in(first: int, count: int, every: int) -> int:
    """Recorded steps among steps first .. first + count - 1."""
    return 0 if not every or count <= 0 else (first + count - 1) // every - (first - 1) // every


class Prescription:
    """The footplate and rig magnitudes of a window of steps, from ``on_step.prescribe``."""

    def __init__(self, engine, size: int):
        forces = engine.forces
        self.engine, self.on_step = engine, engine.on_step
        self.active = hasattr(engine.on_step, "prescribe")
        rows = size if self.active else 1
        self.plate = np.zeros((rows, forces.plane_contacts.plate.size))
        self.rig = np.zeros((rows, forces.rig.f_par.shape[0]))
        self.start, self.count = 0, 0  # step indices of the advance this window covers

    def window(self, first: int, steps: int, last: int, time: float, dt: float):
        """Plans for steps first .. first + steps - 1 (the first at ``time``), as views; a new
        window is prescribed when needed, never beyond step ``last - 1`` of the advance."""
        if not self.active:
            return self.plate, self.rig
        if not self.start <= first or first + steps > self.start + self.count:
            count = min(self.plate.shape[0], last - first)
            times = np.full(count, dt)
            times[0] = time
            np.add.accumulate(times, out=times)  # sequential sums, as MuJoCo advances d.time
            forces = self.engine.forces
            plate, rig = self.plate[:count], self.rig[:count]
            plate[:] = forces.plane_contacts.plate
            rig[:] = forces.rig.f_par[:, MAGNITUDE]
            self.on_step.prescribe(self.engine, times, plate, rig)
            self.start, self.count = first, count
        offset = first - self.start
        return self.plate[offset:offset + steps], self.rig[offset:offset + steps]


def advance_compiled(engine, n: int, record_every: int, stop) -> bool:
    """Take ``n`` steps of ``engine`` in the compiled loop; True when ``stop`` (a Python
    callable, or a :class:`~legsim.engine.contact_stop.ContactStop` checked in the loop) ended
    them early.

    Raises :class:`~legsim.engine.errors.SimulationError` as the plain loop does.
    """
    m, d, forces, dt = engine.mj, engine.data, engine.forces, engine.dt
    bound = _bound(engine, forces.bind(d))  # rebound: a table may hold new arrays (a copy)
    layout, idle, mj_arrays = bound.layout, bound.idle, bound.mj_arrays
    plans = Prescription(engine, min(n, WINDOW))
    opt = m.opt
    own_stages = (int(opt.disableflags), int(opt.enableflags))
    all_stages = own_stages
    if not d.eq_active.any():  # no lock active: MuJoCo's constraint stage has nothing to solve
        all_stages = (own_stages[0] | _CONSTRAINT_OFF, own_stages[1])
    lean_stages = (all_stages[0] | _SENSOR_OFF, all_stages[1] & ~_ENERGY_ON)
    flags, clock = _offsets(m, d)
    checked_here = isinstance(stop, ContactStop) and stop.ends.size > 0
    contact = stop if checked_here else _NO_CONTACT_STOP
    pause = stop is not None and not checked_here and record_every > 0
    free = fpl.NONE if engine.free_plate is None else engine.free_plate.state

    def arguments(steps, done, segment, plans_now, packed):
        return (m._address, d._address, steps, done, d.time, dt, record_every, pause,
                RUNAWAY_SPEED, *packed, mj_arrays, *plans_now, plans.active,
                *_packed_fields(segment), segment.used, flags, clock, all_stages, lean_stages,
                done + steps == n, free, contact.rows, contact.ends, contact.force_N)

    def compile_loop(packed):  # while a second process compiles kernels (a first run)
        probe = arguments(1, 0, idle, (plans.plate, plans.rig), packed)  # the types only
        run_steps.compile(tuple(numba.typeof(a) for a in probe))

    kernel = forces.packed(d, meanwhile=compile_loop)
    done = 0
    try:
        while done < n:
            steps = min(WINDOW, n - done)
            if pause:  # up to and including the next recorded step
                steps = min(steps, (-done) % record_every + 1)
            rows = _records_in(done, steps, record_every)
            segment = engine.snapshots.room(layout, rows) if rows else idle
            plans_now = plans.window(done, steps, n, d.time, dt)
            first_row = segment.used
            taken, status, segment.used, time = _run_steps(
                arguments(steps, done, segment, plans_now, kernel))
            done += taken
            engine.steps += taken
            engine.raise_if_reset(time)
            if status > 0:
                raise SimulationError(f"t = {d.time:.6f} s: {forces.describe_status(status)}")
            if status == RUNAWAY:
                engine._check(d.qvel)
            if engine.progress is not None:
                for t in segment.arrays["time"][first_row:segment.used]:
                    engine.progress(float(t))
            if status == CONTACT or (pause and segment.used > first_row and stop(engine)):
                return True
        return False
    finally:
        opt.disableflags, opt.enableflags = own_stages


class _Bound:
    """What an advance takes from an engine's MjData and force arguments (``ForceSystem.bind``)
    besides the arrays themselves: the row layout of its record, the segment of calls that
    record nothing, MuJoCo's arrays that the loop reads. Made again when either changes."""

    def __init__(self, data, forces, arguments: tuple):
        self.data, self.arguments = data, arguments
        self.layout = row_layout(data, forces)
        self.idle = _idle_segment(self.layout)
        self.mj_arrays = (data.energy, data.xquat, data.eq_active, data.sensordata)


def _bound(engine, arguments: tuple) -> _Bound:
    """The engine's :class:`_Bound` for its data and these force arguments (the same tuple
    while no argument changed: a deep copy of the engine, or a new table array, makes anew)."""
    bound = _BOUND.get(engine)
    if bound is None or bound.data is not engine.data or bound.arguments is not arguments:
        bound = _BOUND[engine] = _Bound(engine.data, engine.forces, arguments)
    return bound


def _run_steps(arguments: tuple) -> tuple:
    """``run_steps(*arguments)``, calling its compiled code directly once the dispatcher has
    chosen it for arguments of the same numba types: the dispatcher types the two type
    references anew on every call (hashing the fifty-array tuple types, ~0.1 ms a call).
    Equal types are told by numba's own fingerprint of the other arguments and the identity
    of the type references (``compiled_call.pack`` keeps one object per tuple type)."""
    if fingerprint is None:
        return run_steps(*arguments)
    first, second = _TYPE_REFS
    refs = (arguments[first], arguments[second])
    try:
        key = (fingerprint(arguments[:first] + arguments[first + 1:second]
                           + arguments[second + 1:]), id(refs[0]), id(refs[1]))
    except (NotImplementedError, TypeError):  # a value numba takes no fingerprint of
        return run_steps(*arguments)
    known = _ENTRIES.get(key)
    if known is not None and known[1] is refs[0] and known[2] is refs[1]:
        return known[0](*arguments)
    result = run_steps(*arguments)  # typed, compiled or loaded from the cache if need be
    chosen = run_steps.overloads.get(tuple(numba.typeof(a) for a in arguments))
    if chosen is not None:
        _ENTRIES[key] = (chosen.entry_point, *refs)
    return result


def _packed_fields(segment) -> tuple[int, object]:
    """The block address and tuple type of a segment's arrays packed for ``run_steps``, packed
    once per segment (the block is kept until the segment is gone)."""
    fields = segment.fields()
    cached = _PACKED_SEGMENTS.get(segment)
    if cached is None or any(a is not b for a, b in zip(fields, cached[0])):
        block, tuple_type = pack(fields)
        cached = _PACKED_SEGMENTS[segment] = (fields, block, block.ctypes.data, tuple_type)
    return cached[2], cached[3]


def _idle_segment(layout) -> Segment:
    """A segment of no rows for calls that record nothing, one per layout (packed once)."""
    key = tuple((name, tuple(shape), np.dtype(dtype).str) for name, (shape, dtype)
                in layout.items())
    if key not in _IDLE:
        _IDLE[key] = Segment(layout, 0)
    return _IDLE[key]


def _offsets(m, d) -> tuple[tuple[int, int], int]:
    """``native.option_flags`` and ``native.data_time_offset``, found on the first model and
    data stepped in this process (the struct layouts are the library's)."""
    if not _OFFSETS:
        _OFFSETS.append((option_flags(m), data_time_offset(d)))
    return _OFFSETS[0]
