"""The registry of force families: what each family declares, and the code generated from it.

How to add a force family (a new force element type): read this docstring, then copy
``tests/forces/toy_spring.py`` (a linear spring on one joint coordinate, the smallest whole
family) and its test ``tests/forces/test_registry.py``.

1. **Columns.** In a new module ``legsim/forces/<family>.py`` name the columns of every 2-D
   array of the table with :class:`Columns`: ``i_par`` (int64 parameters: MuJoCo addresses,
   law indices), ``f_par`` (float parameters, SI), ``state`` (what a row carries from step to
   step: hysteresis peaks, damper elongations, work so far) and ``out`` (what a row reports
   each step: forces, lengths, its ``STORED`` and ``DISSIPATED`` energy [J])::

       OUT = Columns("out", ("MOMENT", 1, "N m", "k (q - q0)"), ("POINT", 3, "m", "world"),
                     ("STORED", 1, "J", "k x^2 / 2"), ("DISSIPATED", 1, "J", "0"))

   Each entry is (name, width, unit, meaning); columns follow each other. ``OUT.MOMENT`` is a
   plain int: kernels, tables and tests index by these names, never by a number.

2. **Kernel.** A ``numba.njit(**KERNEL)`` function (:mod:`legsim.forces.compile_options`:
   its private helpers take ``HELPER``) that loops over the rows, reads the
   engine's arrays and ``state``, adds its loads to ``qfrc`` (joint space, for a torque inside
   one joint) or ``xfrc`` (world-frame wrench about each body's centre of mass, for anything
   that acts on a body), writes its trial state into ``next_state`` and its row of ``out``, and
   returns 0, or 1 + the row that cannot go on. Its parameters are, in order, the names in the
   declaration's ``arguments``: a name from :data:`SHARED` (the step's time, step and energy
   flag, MuJoCo's arrays, the law pool, the applied loads) or ``.attr``, an array attribute of
   the family's table. The rules every kernel keeps are the contract in
   :mod:`legsim.forces.kernel` (no Python per element per step; ``state`` is written only by
   the commit; no allocation per step: scratch rows are a table array, ``.work``).

3. **Table.** A class built once per model, ``table(built, pool)`` (or the declaration's
   ``build(built, pool, options)``): it reads its rows from ``built.model`` (the validated
   model file) and holds ``names`` (one per row; the channels' ``{name}``), the arrays the
   kernel takes, ``state``, ``next_state`` and ``out`` (2-D float, one row per element, the
   widths of their ``Columns``), the class attributes ``OUT_STORED_COLUMN`` and
   ``OUT_DISSIPATED_COLUMN`` (the energy columns of ``out``, summed in the element energy
   channels) and ``commit()`` (``state[:] = next_state``, nothing else). The declared columns'
   table is appended to its docstring.

4. **Exports.** The raw channels of the family: a tuple of :class:`Export`, made with
   ``Columns.export``::

       EXPORTS = (OUT.export("spring_{name}_moment_Nm", "MOMENT", "N m",
                             "toy spring moment k (q - q0)", "linear spring {name}",
                             sign="+ resists q > q0"),)

   One channel per table row (``{name}``: the row's name), from the recorded column of
   ``out`` named there, with that unit, description, source, and optional ``frame``, ``sign``
   and ``rows`` (a row filter on the name). A column three wide gives three channels,
   ``{axis}`` = x, y, z. An export of another recorded array (:func:`recorded_arrays`: the
   footplate ``plate``) gives one channel per family. :mod:`legsim.channels.raw` writes every
   declared export and the element energy channels; it names no family.

5. **Declaration.** The module ends with::

       FAMILY = Family(
           name="linear_spring",               # the recording field and the status prefix
           attribute="linear_springs",         # ForceSystem.<attribute>, the table
           table=LinearSpringTable,
           kernel=linear_spring_forces,
           arguments=("dt", "qpos", "qvel", ".i_par", ".f_par", ".state", ".next_state",
                      ".out", "qfrc"),
           failure="linear spring {element}: past its limit",  # the message of status 1 + row
           columns=(I_PAR, F_PAR, STATE, OUT),
           exports=EXPORTS,
       )

   and one line adds it to ``FAMILIES_IN_ORDER`` in :mod:`legsim.forces.kernel` (the order
   the kernel evaluates the families in, and the channels' order). A ``ForceSystem(built,
   families=...)`` of another tuple evaluates it too, in the plain step loop (the toy test).

6. **Schema and data.** The model file's section for the new elements: a pydantic class in
   ``legsim/model/`` (every number with its unit, ``source`` and ``confidence``, checked on
   load with a message naming the key), a field of ``Model`` in ``legsim/model/schema.py``,
   and the elements themselves in ``legsim/models/<model>.toml``. The table reads only that.

7. **Test.** Closed forms of the element's law, its energy (stored + dissipated against the
   work done on it), a failure naming the element, and a run in which its exports are
   channels (``tests/forces/test_registry.py`` does each for the toy spring;
   ``tests/channels/test_raw_exports.py`` checks every family's exports in a built-in run).

What the registry generates from the tuple of families: :func:`kernel_source` writes the call
of every family in order (the status code of the first that fails: ``evaluate_forces`` with the
arrays as arguments, a Python function for the plain loop, and ``evaluate_step``, for the
compiled loop: the arrays read from a packed block, each family's kernel called by its address,
:mod:`legsim.forces.compiled_call`), ``commit_states`` (every family's state copy) and
``record_state`` (the recording fields: every family's ``out`` and recorded arrays);
:class:`Kernel` makes them (the compiled loop inlines the last three; the on-disk numba cache
keeps what is compiled: the names carry a hash of the source), binds the argument tuple, finds
the kernels' addresses (on a first run compiling half of them in a second process,
:mod:`legsim.forces.compile_ahead`) and names the element of a failed status.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numba

from legsim.forces.compile_ahead import cached, compile_elsewhere, wait_for
from legsim.forces.compile_options import KERNEL
from legsim.forces.compiled_call import SCALAR_TYPES, SCALARS, argument_at, block_call, entry_point

#: arguments every family may ask for, with what the generated call passes
SHARED = {
    "time": "the step's time [s]",
    "dt": "the time step [s]",
    "with_energy": "True on recorded steps (energy columns needed)",
    "qpos": "MjData.qpos", "qvel": "MjData.qvel", "xpos": "MjData.xpos", "xmat": "MjData.xmat",
    "xipos": "MjData.xipos", "cvel": "MjData.cvel", "subtree_com": "MjData.subtree_com",
    "rootid": "MjModel.body_rootid (int64)",
    "law_x": "law pool abscissae", "law_y": "law pool ordinates", "law_n": "law pool sizes",
    "qfrc": "MjData.qfrc_applied (written)", "xfrc": "MjData.xfrc_applied (written)",
}
#: the engine's arrays at the head of the argument tuple, and the applied loads at its end
_HEAD = ("qpos", "qvel", "xpos", "xmat", "xipos", "cvel", "subtree_com", "rootid",
         "law_x", "law_y", "law_n")
_TAIL = ("qfrc", "xfrc")
#: status codes are (1 + family index) * STATUS_STRIDE + 1 + row
STATUS_STRIDE = 1_000_000


#: names a column cannot take (the attributes of ``Columns`` itself)
_RESERVED = ("array", "entries", "size", "describe", "entries_spec", "export")


class Columns:
    """The named columns of one table array (``i_par``, ``f_par``, ``state``, ``out``, ...).

    ``Columns("out", ("TENSION", 1, "N", "belt + Maxwell tension"), ...)``: each entry is a
    name, a width (consecutive columns from the previous entry's end), a unit and a meaning.
    ``columns.TENSION`` is the first column's index (a plain int, for kernels and readers
    alike), ``columns.size`` the array's width, ``columns.describe()`` the docstring table.
    """

    def __init__(self, array: str, *entries: tuple[str, int, str, str]):
        self.array = array
        self.entries = []
        start = 0
        for name, width, unit, meaning in entries:
            if not name.isidentifier() or name in _RESERVED:
                raise ValueError(f"{array}: bad column name {name!r}")
            self.entries.append((name, start, width, unit, meaning))
            setattr(self, name, start)
            start += width
        self.size = start

    def entries_spec(self) -> tuple:
        """The (name, width, unit, meaning) entries, to start another ``Columns`` with."""
        return tuple((name, width, unit, meaning)
                     for name, _, width, unit, meaning in self.entries)

    def export(self, channel: str, column: str, unit: str, description: str, source: str,
               **options) -> Export:
        """An :class:`Export` of the column named ``column`` of this array (``options``:
        ``frame``, ``sign``, ``rows``)."""
        if not any(name == column for name, *_ in self.entries):
            raise ValueError(f"{self.array}: no column {column!r} to export as {channel!r}")
        return Export(channel, column, unit, description, source, array=self.array, **options)

    def describe(self) -> str:
        """A column table for a docstring: index (range), name, unit, meaning."""
        lines = [f"``{self.array}`` (n, {self.size}):"]
        for name, start, width, unit, meaning in self.entries:
            index = str(start) if width == 1 else f"{start}-{start + width - 1}"
            lines.append(f"    {index:>6}  {name:<18} [{unit}]  {meaning}")
        return "\n".join(lines)


@dataclass(frozen=True)
class Export:
    """One raw channel (per row of the family's table, or one per family) a family exports.

    ``Export("contact_{name}_normal_N", "NORMAL", "N", "normal contact force, >= 0",
    source="contact {name}", sign="+ compression")``: the recorded value of column ``NORMAL``
    of ``out``, one channel per table row, ``{name}`` the row's name. A column three wide gives
    three channels, ``{axis}`` (x, y, z) in ``channel``, ``description`` and ``sign``; the
    texts are format strings (a literal brace is doubled).

    ``array``: the recorded array the column is in; ``"out"`` (per row) or another recorded
    array of the table (:func:`recorded_arrays`; one value per step, so one channel per family,
    without ``{name}``, exported when the table has rows). ``rows``: which rows export it,
    a function of the row's name (every row when None; a module-level function, so that the
    declaration pickles).
    """

    channel: str
    column: str
    unit: str
    description: str
    source: str
    frame: str = ""
    sign: str = ""
    rows: object = None
    array: str = "out"

    def per_row(self) -> bool:
        """One channel per table row (``out``), or one per family."""
        return self.array == "out"


@dataclass(frozen=True)
class Family:
    """One force family: its table, its kernel and the kernel's parameters (see the module)."""

    name: str
    attribute: str
    table: type
    kernel: object
    arguments: tuple[str, ...]
    failure: str = "{family} {element} cannot go on"
    #: ``build(built, pool, options) -> table`` where the table needs more than (built, pool)
    build: object = None
    #: the named columns of the table's 2-D arrays (:class:`Columns`); their description is
    #: appended to the table's docstring
    columns: tuple = ()
    #: the raw channels the family exports (:class:`Export`), in channel order
    exports: tuple = ()

    def make_table(self, built, pool, options):
        """The family's table for a built model (``options``: ForceSystem's keyword options)."""
        return self.table(built, pool) if self.build is None else self.build(built, pool, options)

    def __post_init__(self):
        for arg in self.arguments:
            if not (arg in SHARED or (arg.startswith(".") and arg[1:].isidentifier())):
                raise ValueError(f"force family {self.name}: unknown kernel argument {arg!r} "
                                 f"(one of {', '.join(SHARED)} or .<table array>)")
        if not self.name.isidentifier():
            raise ValueError(f"force family name {self.name!r} is not an identifier")
        if self.columns and "Columns (from the family's declaration)" not in (
                self.table.__doc__ or ""):
            text = "\n\n".join(c.describe() for c in self.columns)
            self.table.__doc__ = ((self.table.__doc__ or "").rstrip() + "\n\n"
                                  "    Columns (from the family's declaration)::\n\n"
                                  + "\n".join("        " + line for line in text.splitlines())
                                  + "\n")

        for export in self.exports:
            self._check_export(export)

    def _check_export(self, export: Export) -> None:
        where = f"force family {self.name}: export {export.channel!r}"
        if export.array not in recorded_arrays(self):
            raise ValueError(f"{where}: array {export.array!r} is not recorded "
                             f"(one of {', '.join(recorded_arrays(self))})")
        columns = self.column_map().get(export.array)
        entry = next((e for e in (columns.entries if columns else ()) if e[0] == export.column),
                     None)
        if entry is None:
            raise ValueError(f"{where}: no declared column {export.column!r} in "
                             f"{export.array!r}")
        if entry[2] not in (1, 3) or ("{axis}" in export.channel) != (entry[2] == 3):
            raise ValueError(f"{where}: a column 3 wide needs {{axis}} in the channel name, "
                             f"one 1 wide none (column {export.column} is {entry[2]} wide)")
        if ("{name}" in export.channel) != export.per_row():
            raise ValueError(f"{where}: an export of out needs {{name}} in the channel name, "
                             f"one of another array none")
        for text in (export.channel, export.description, export.source, export.sign):
            try:
                text.format(name="row", axis="x")
            except (KeyError, IndexError, ValueError) as exc:
                raise ValueError(f"{where}: {text!r} may hold only {{name}} and {{axis}} "
                                 f"(a literal brace doubled): {exc}") from None

    def export_channels(self, export: Export, row_name: str = ""):
        """(channel, column index, description, source, sign) of each channel of ``export``
        for a row (``row_name``; "" for an export of the family)."""
        start = getattr(self.column_map()[export.array], export.column)
        axes = ("x", "y", "z") if "{axis}" in export.channel else ("",)
        for i, axis in enumerate(axes):
            fill = {"name": row_name, "axis": axis}
            yield (export.channel.format(**fill), start + i, export.description.format(**fill),
                   export.source.format(**fill), export.sign.format(**fill))

    def column_map(self) -> dict[str, Columns]:
        """The declared columns by array name."""
        return {c.array: c for c in self.columns}

    def table_arrays(self) -> tuple[str, ...]:
        """The table attributes the kernel reads, then ``state``, ``next_state``, ``out``
        (the ones the engine itself needs), each once."""
        own = [a[1:] for a in self.arguments if a.startswith(".")]
        for needed in ("state", "next_state", "out"):
            if needed not in own:
                own.append(needed)
        return tuple(own)


def argument_names(families) -> tuple[str, ...]:
    """The argument tuple's layout: the engine's arrays, ``family.attr`` of each family, the
    applied loads."""
    names = list(_HEAD)
    for family in families:
        names += [f"{family.name}.{a}" for a in family.table_arrays()]
    return tuple(names) + _TAIL


def _variable(name: str) -> str:
    return name.replace(".", "__")


def kernel_source(families, tag: str) -> str:
    """Python source of ``evaluate_forces_<tag>`` (the arrays as arguments), and of
    ``evaluate_step_<tag>``, ``commit_states_<tag>`` and ``record_state_<tag>`` (the arrays
    read from the packed block, :mod:`legsim.forces.compiled_call`; the families called by
    address through ``call_<index>``) for ``families`` (in kernel order)."""
    args = [_variable(n) for n in argument_names(families)]
    position = {n: i for i, n in enumerate(argument_names(families))}

    def at(name):
        return f"argument_at(block, arguments, {position[name]})"

    def calls(call):
        lines = []
        for index, family in enumerate(families):
            lines += [f"    status = {call(index, family)}",
                      "    if status != 0:",
                      f"        return {(index + 1) * STATUS_STRIDE} + status"]
        return [*lines, "    return 0"]

    lines = [f"def evaluate_forces_{tag}({', '.join(SCALARS + tuple(args))}):",
             "    qfrc[:] = 0.0",
             "    xfrc[:, :] = 0.0",
             *calls(lambda index, family: "kernel_{}({})".format(index, ", ".join(
                 a if a in SHARED else _variable(family.name + a) for a in family.arguments))),
             "", "", f"def evaluate_step_{tag}({', '.join(SCALARS)}, block, arguments, entries):",
             f"    qfrc = {at('qfrc')}",
             f"    xfrc = {at('xfrc')}",
             "    qfrc[:] = 0.0",
             "    xfrc[:, :] = 0.0",
             *calls(lambda index, family: f"call_{index}(entries[{index}], block, arguments, "
                                          f"{', '.join(SCALARS)})"),
             "", "", f"def commit_states_{tag}(block, arguments):"]
    for family in families:
        lines.append(f"    accept({at(family.name + '.state')}, "
                     f"{at(family.name + '.next_state')})")
    if not families:
        lines.append("    pass")
    lines += ["", "", (f"def record_state_{tag}(fields, fields_type, row, time, block, "
                       "arguments, energy, xquat, eq_active):"),
              "    argument_at(fields, fields_type, 0)[row] = time",
              f"    copy_vector(argument_at(fields, fields_type, 1), row, {at('qpos')})",
              f"    copy_vector(argument_at(fields, fields_type, 2), row, {at('qvel')})",
              "    copy_vector(argument_at(fields, fields_type, 3), row, energy)",
              f"    copy_matrix(argument_at(fields, fields_type, 4), row, {at('xpos')})",
              "    copy_matrix(argument_at(fields, fields_type, 5), row, xquat)",
              "    copy_vector(argument_at(fields, fields_type, 6), row, eq_active)"]
    for k, name in enumerate(extra_fields(families)):  # outputs are 2-D, a plate 1-D
        copy = "copy_matrix" if name.endswith(".out") else "copy_vector"
        lines.append(f"    {copy}(argument_at(fields, fields_type, {7 + k}), row, {at(name)})")
    return "\n".join(lines) + "\n"


def kernel_parameters(families) -> tuple[tuple, ...]:
    """Per family, its kernel's parameters as ``block_call`` takes them: a position in the
    argument tuple, or the name of a scalar."""
    position = {n: i for i, n in enumerate(argument_names(families))}
    return tuple(tuple(a if a in SCALARS else position[a if a in SHARED else family.name + a]
                       for a in family.arguments) for family in families)


def recorded_arrays(family) -> tuple[str, ...]:
    """The table arrays of ``family`` the engine records every sample: ``out``, and ``plate``
    where the kernel takes one (the footplate of plane contacts)."""
    return ("out",) + (("plate",) if ".plate" in family.arguments else ())


def extra_fields(families) -> tuple[str, ...]:
    """Arguments recorded after the engine's fields: each family's ``out``, then every
    ``plate`` a family declares (the footplate of plane contacts)."""
    outs = tuple(f"{f.name}.out" for f in families)
    plates = tuple(f"{f.name}.plate" for f in families if ".plate" in f.arguments)
    return outs + plates


# element by element, not ``a[row] = b``: numba's broadcast check compiles an error path with
# string formatting for every array type (seconds of the first run's compile time)
@numba.njit(**KERNEL)
def copy_vector(dst, row, src):
    """``dst[row, :] = src`` for a 1-D ``src``."""
    for i in range(src.shape[0]):
        dst[row, i] = src[i]


@numba.njit(**KERNEL)
def copy_matrix(dst, row, src):
    """``dst[row, :, :] = src`` for a 2-D ``src``."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[row, i, j] = src[i, j]


@numba.njit(**KERNEL)
def accept(state, next_state):
    """``state[:] = next_state`` for 2-D arrays (the commit of rule 3)."""
    for r in range(state.shape[0]):
        for c in range(state.shape[1]):
            state[r, c] = next_state[r, c]


#: compiled functions by source hash, for this process
_BUILT: dict[str, tuple] = {}


class Kernel:
    """The compiled call of one tuple of families (generated once per tuple and process)."""

    def __init__(self, families):
        self.families = tuple(families)
        names = [f.name for f in self.families]
        if len(set(names)) != len(names):
            raise ValueError(f"force families named twice: {names}")
        self.arguments = argument_names(self.families)
        self.position = {n: i for i, n in enumerate(self.arguments)}
        #: where ``bind`` finds each argument: (0, position in its shared arrays) or
        #: (1 + family index, attribute of the family's table)
        tables = {f.name: i for i, f in enumerate(self.families)}
        self._sources = tuple((1 + tables[family], attr) if attr
                              else (0, (_HEAD + _TAIL).index(name))
                              for name in self.arguments
                              for family, _, attr in [name.partition(".")])
        probe = kernel_source(self.families, "x")
        digest = hashlib.sha1(probe.encode())
        for family in self.families:
            digest.update(f"{family.kernel.py_func.__module__}.{family.kernel.__name__}".encode())
        tag = digest.hexdigest()[:12]
        if tag not in _BUILT:
            _BUILT[tag] = _compile(self.families, tag)
        self.evaluate, self.evaluate_step, self.commit, self.record = _BUILT[tag]
        self._entries = {}
        #: recording fields after the engine's (family outputs, then the plate) and the
        #: argument each records
        self.field_sources = {
            (n.partition(".")[0] if n.endswith(".out") else n.partition(".")[2]): n
            for n in extra_fields(self.families)}
        self.fields = tuple(self.field_sources)

    def entry_points(self, arguments, meanwhile=None) -> tuple[int, ...]:
        """The address of each family's kernel compiled for the argument tuple's numba type
        (``arguments``, a reference to it, as ``pack`` returns it), the ``entries`` of
        ``evaluate_step``: compiled, or loaded from numba's cache, the first time in a
        process. When the cache lacks two or more, every other one is compiled in a second
        process (:mod:`legsim.forces.compile_ahead`); ``meanwhile(entries)`` (what the caller
        compiles next, given placeholder entries of the same type) runs before waiting for
        it."""
        tuple_type = arguments.instance_type
        if tuple_type not in self._entries:
            scalar = dict(zip(SCALARS, SCALAR_TYPES))
            jobs = [(family.kernel, tuple(scalar[p] if isinstance(p, str) else tuple_type[p]
                                          for p in parameters))
                    for family, parameters in zip(self.families, kernel_parameters(self.families))]
            known = [cached(kernel, signature) for kernel, signature in jobs]
            # not in the cache (the first run): the later half compiled in a second process
            # (neighbours share helpers: the contacts' are compiled in one process only)
            misses = [i for i, hit in enumerate(known) if not hit]
            handed = misses[len(misses) // 2:] if None not in known and len(misses) > 1 else []
            child = compile_elsewhere([jobs[i] for i in handed])
            if child is None:
                handed = []
            entries = {i: entry_point(*job) for i, job in enumerate(jobs) if i not in handed}
            if child is not None:
                if meanwhile is not None:
                    meanwhile((0,) * len(jobs))
                wait_for(child)  # what it did not compile is compiled here
            entries.update((i, entry_point(*jobs[i])) for i in handed)
            self._entries[tuple_type] = tuple(entries[i] for i in range(len(jobs)))
        return self._entries[tuple_type]

    @staticmethod
    def data_arrays(data) -> tuple:
        """The MjData arrays of the argument tuple (``bind``'s ``data_arrays``: MuJoCo hands out
        the same array objects for the life of an MjData, so they can be taken once)."""
        return (data.qpos, data.qvel, data.xpos, data.xmat, data.xipos, data.cvel,
                data.subtree_com, data.qfrc_applied, data.xfrc_applied)

    def bind(self, data_arrays, rootid, laws, tables) -> tuple:
        """The argument tuple for one MjData's ``data_arrays``, the law pool ``laws``
        (x, y, n) and the tables (in family order)."""
        *head, qfrc, xfrc = data_arrays
        shared = (*head, rootid, *laws, qfrc, xfrc)  # _HEAD, _TAIL
        return tuple(shared[attr] if where == 0 else getattr(tables[where - 1], attr)
                     for where, attr in self._sources)

    def describe_status(self, status: int, tables) -> str:
        """The element a non-zero status code names."""
        index, row = divmod(status, STATUS_STRIDE)
        family = self.families[index - 1]
        element = tables[index - 1].names[row - 1]
        return family.failure.format(family=family.name, element=element)


def _compile(families, tag: str) -> tuple:
    """(evaluate, evaluate_step, commit, record) from the generated source; the functions are
    given this file as their source file (numba's on-disk cache needs one) and names that carry
    the source's hash.

    ``evaluate`` stays Python: it calls each family's compiled kernel (the plain loop's call;
    a compiled whole would be compiled, optimized and machine-coded once more on every first
    run). The other three are inlined into the compiled loop (numba IR inlining), so they are
    never compiled on their own there.
    """
    source = kernel_source(families, tag)
    namespace = {"__name__": __name__, "accept": accept, "copy_vector": copy_vector,
                 "copy_matrix": copy_matrix, "argument_at": argument_at}
    for index, (family, parameters) in enumerate(zip(families, kernel_parameters(families))):
        namespace[f"kernel_{index}"] = family.kernel
        namespace[f"call_{index}"] = block_call(parameters)
    exec(compile(source, str(Path(__file__)), "exec"), namespace)  # noqa: S102 (our own source)
    inlined = [numba.njit(inline="always", **KERNEL)(namespace[f"{stem}_{tag}"])
               for stem in ("evaluate_step", "commit_states", "record_state")]
    return (namespace[f"evaluate_forces_{tag}"], *inlined)
