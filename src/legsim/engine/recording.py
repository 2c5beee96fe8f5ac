"""The engine's snapshots, kept in preallocated arrays rather than one dict per sample.

A snapshot is what the step loop records every ``record_every`` steps: the state at the start of
the step and what the step computed from it (field names and shapes per row)::

    time ()             d.time [s]
    qpos (nq,)          coordinates [rad or m; quaternions for balls]
    qvel (nv,)          velocities [rad/s or m/s]
    energy (2,)         gravity potential, kinetic [J]
    xpos (nbody, 3)     body frame origins [m];  xquat (nbody, 4): body orientations
    eq_active (neq,)    lock flags (uint8)
    restraint, belt, plane_contact, ellipsoid_contact, rig:  each family's ``out`` rows
    plate (9,)          footplate point [m], normal, velocity [m/s]
    sensor (nsensordata,)  sensors, computed by mj_step2 for the state at the step's start

Rows live in segments of ``SEGMENT_ROWS`` (or more); ``stacked`` joins one field over all rows,
and the recording still reads as a list of snapshot dicts (``len``, indexing, iteration).
A deep copy of an engine shares the finished segments and copies the last one's arrays, not
thousands of small dicts.

A long record streams to disk: once ``SPILL_ROWS`` finished rows are in memory they are written
to a temporary folder (one ``.npy`` file per field) and read back memory-mapped, so the
recording holds at most about ``SPILL_ROWS`` rows (4.7 KB each on the built-in leg) whatever the
duration and output rate; ``stacked(key, index)`` reads one column at a time. A built-in run
(7,600 rows) never spills. The files are deleted when no recording refers to them any more.
"""

from __future__ import annotations

import copy
import shutil
import tempfile
import weakref
from pathlib import Path

import numpy as np

from legsim.forces.kernel import RECORDED

#: rows per segment (a segment is allocated when the last one is full)
SEGMENT_ROWS = 1024
#: finished rows held in memory before they are written to disk (about 38 MB on the built-in leg)
SPILL_ROWS = 8192
#: the fields of a snapshot, in the order the compiled loop writes them
#: (the families' outputs and the plate come from the force registry: ``kernel.RECORDED``)
FIELDS = (("time", "qpos", "qvel", "energy", "xpos", "xquat", "eq_active") + RECORDED
          + ("sensor",))


def row_layout(data, forces) -> dict[str, tuple[tuple[int, ...], type]]:
    """Shape and dtype of one row of each field for an ``MjData`` and a ``ForceSystem``."""
    layout = {"time": ((), np.float64)}
    for name in ("qpos", "qvel", "energy", "xpos", "xquat", "eq_active"):
        value = getattr(data, name)
        layout[name] = (value.shape, value.dtype.type)
    for family, table in forces.families():
        layout[family] = (table.out.shape, np.float64)
    tables = dict(forces.families())
    for field, source in forces.kernel.field_sources.items():  # the plate of plane contacts
        if field not in layout:
            family, _, attr = source.partition(".")
            layout[field] = (getattr(tables[family], attr).shape, np.float64)
    layout["sensor"] = (data.sensordata.shape, np.float64)
    return layout


class Segment:
    """Preallocated rows of every field; ``used`` of them are filled."""

    def __init__(self, layout, rows: int):
        self.arrays = {name: np.zeros((rows,) + shape, dtype=dtype)
                       for name, (shape, dtype) in layout.items()}
        self.rows = rows
        self.used = 0

    def fields(self) -> tuple:
        """The arrays in ``FIELDS`` order (what the compiled loop writes into)."""
        return tuple(self.arrays[name] for name in FIELDS)


class Spilled:
    """Finished segments written to a temporary folder, one raw file per field, each stored
    column by column (shape ``row shape + (rows,)``), so that one column reads back in one piece.

    Never written again once made, so the deep copies of a recording share it; the folder is
    removed when the last recording referring to it is gone (or at the interpreter's exit).
    """

    def __init__(self, segments: list[Segment]):
        self.folder = Path(tempfile.mkdtemp(prefix="legsim-record-"))
        self._remove = weakref.finalize(self, shutil.rmtree, str(self.folder), True)
        self.used = self.rows = sum(s.used for s in segments)
        self.layout = {}
        for name, first in segments[0].arrays.items():
            self.layout[name] = (first.shape[1:], first.dtype)
            rows = np.concatenate([s.arrays[name][:s.used] for s in segments])
            np.ascontiguousarray(np.moveaxis(rows, 0, -1)).tofile(self.folder / name)

    def _field(self, name: str) -> np.ndarray:
        shape, dtype = self.layout[name]
        if 0 in shape:  # a family the model lacks: no bytes to map
            return np.zeros((*shape, self.rows), dtype=dtype)
        return np.memmap(self.folder / name, dtype=dtype, mode="r", shape=(*shape, self.rows))

    def column(self, name: str, index: tuple = (), start: int = 0) -> np.ndarray:
        """The rows of field ``name`` (``index`` within a row) from row ``start`` on, read into
        memory."""
        return np.moveaxis(np.array(self._field(name)[index][..., start:]), -1, 0)

    def row(self, i: int) -> dict:
        """Snapshot ``i`` of this block."""
        return {name: np.array(self._field(name)[..., i]) for name in self.layout}

    def __deepcopy__(self, memo) -> Spilled:
        return self


class Recording:
    """All snapshots of one engine, oldest first; reads like a list of dicts."""

    def __init__(self):
        self.segments: list[Segment | Spilled] = []

    def room(self, layout, rows: int) -> Segment:
        """A segment with at least ``rows`` free rows (the last one, or a new one); the finished
        segments go to disk first when they hold ``SPILL_ROWS`` rows or more."""
        if self.segments and self.segments[-1].rows - self.segments[-1].used >= rows:
            return self.segments[-1]
        self._spill()
        segment = Segment(layout, max(rows, SEGMENT_ROWS))
        self.segments.append(segment)
        return segment

    def _spill(self) -> None:
        held = [s for s in self.segments if isinstance(s, Segment) and s.used]
        if sum(s.used for s in held) >= SPILL_ROWS:
            self.segments = [s for s in self.segments if isinstance(s, Spilled)]
            self.segments.append(Spilled(held))

    def __deepcopy__(self, memo) -> Recording:
        """A recording that grows on its own: it shares the finished segments, which nothing
        writes again (only the last segment takes rows), made read-only so that a write fails
        loudly, and copies the last one."""
        new = Recording()
        memo[id(self)] = new
        *finished, last = self.segments or [None]
        for segment in finished:
            if isinstance(segment, Segment):
                for values in segment.arrays.values():
                    values.flags.writeable = False
        new.segments = [*finished, *([] if last is None else [copy.deepcopy(last, memo)])]
        return new

    def __len__(self) -> int:
        return sum(s.used for s in self.segments)

    def __bool__(self) -> bool:
        return len(self) > 0

    def __getitem__(self, index: int) -> dict:
        count = len(self)
        if index < 0:
            index += count
        if not 0 <= index < count:
            raise IndexError("snapshot index out of range")
        for segment in self.segments:
            if index < segment.used and isinstance(segment, Spilled):
                row = segment.row(index)
                row["time"] = float(row["time"])
                return row
            if index < segment.used:
                row = {name: values[index] for name, values in segment.arrays.items()}
                row["time"] = float(row["time"])
                return row
            index -= segment.used
        raise IndexError("snapshot index out of range")  # unreachable: count checked above

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]

    def stacked(self, key: str, index: tuple = (), start: int = 0) -> np.ndarray:
        """One field over the snapshots from ``start`` on (0: all; negative: counted from the
        end, as in a slice), stacked along axis 0 (a new array); ``index`` picks within a row
        (``(row, column)`` of a family's outputs), so a long record is read one column at a
        time. Only the segments holding those snapshots are read: the tail of a long record
        costs what the tail holds."""
        if not len(self):
            raise ValueError("the engine recorded no samples")
        start = max(start + len(self), 0) if start < 0 else start
        where = (slice(None), *index)
        parts, first = [], 0  # first: index of the segment's first snapshot in the record
        for s in self.segments:
            skip, first = max(start - first, 0), first + s.used
            if skip >= s.used:
                continue
            parts.append(s.column(key, index, skip) if isinstance(s, Spilled)
                         else s.arrays[key][skip:s.used][where])
        if not parts:  # start at or past the end: no rows, a row's shape
            return self.stacked(key, index)[:0]
        return np.concatenate(parts)
