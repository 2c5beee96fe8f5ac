"""Calling the family kernels from the compiled step loop by address, their arrays read from
one packed block: the loop's own code stays small, so it compiles fast.

Two costs of the first run after an install are avoided here:

- numba copies the code of every compiled function that another one calls into the caller,
  and optimizes and translates the copy once more there. The step loop calls the five family
  kernels by their address instead (:func:`entry_point`), with numba's own calling convention
  (the call a first-class function makes), so their code is compiled once, on its own.
- numba turns a tuple of arrays into code for every copy and reference count of each member;
  the force arguments, about fifty arrays, made most of the step loop's code. They are packed
  instead into a block of memory (:func:`pack`), and the loop reads each array from it where
  it is used (:func:`argument_at`, :func:`block_call`): its address and the tuple's numba type
  are all the loop receives.

Nothing is baked into the caller's code (addresses arrive as arguments), so it is cached on
disk as before. An address is only valid for the exact argument types it was compiled for:
:func:`entry_point` takes them from the block's own tuple type. The block holds the arrays
without reference counts: whoever passes it keeps the arrays alive
(:class:`~legsim.forces.kernel.ForceSystem` holds both).
"""

from __future__ import annotations

import functools

import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.core.registry import cpu_target
from numba.extending import intrinsic

#: what every kernel called this way returns (0, or a status code naming an element)
STATUS = types.int64
#: the scalars a kernel may take besides arrays, in the order ``block_call`` receives them,
#: and the types it passes them as
SCALARS = ("time", "dt", "with_energy")
SCALAR_TYPES = (types.float64, types.float64, types.boolean)
#: the type references ``pack`` returns, by what numba types an array by (its class, dtype,
#: dimensions and flags)
_TUPLE_TYPES: dict[tuple, types.TypeRef] = {}
#: numba's array structure, field by field (``pack`` writes it)
_ARRAY_FIELDS = ("meminfo", "parent", "nitems", "itemsize", "data", "shape", "strides")


def _member(context, builder, block, tuple_type, index):
    """Member ``index`` of the ``tuple_type`` value stored at address ``block``."""
    base = builder.inttoptr(block, context.get_data_type(tuple_type).as_pointer())
    raw = builder.load(cgutils.gep_inbounds(builder, base, 0, index))
    return context.data_model_manager[tuple_type[index]].from_data(builder, raw)


def _call(context, builder, address, argument_types, values):
    """Call the compiled function at ``address`` (numba's convention; an int64 result)."""
    function_type = context.call_conv.get_function_type(STATUS, argument_types)
    function = builder.inttoptr(address, function_type.as_pointer())
    status, result = context.call_conv.call_function(builder, function, STATUS,
                                                     argument_types, values)
    with cgutils.if_unlikely(builder, status.is_error):  # a kernel raised: pass it on
        context.call_conv.return_status_propagate(builder, status)
    return result


@intrinsic
def argument_at(typingctx, block, arguments, index):
    """Array ``index`` (a constant) of the packed block at ``block`` whose tuple type is
    ``arguments`` (:func:`pack`)."""
    if not (isinstance(block, types.Integer) and isinstance(arguments, types.TypeRef)
            and isinstance(index, types.IntegerLiteral)):
        return None
    tuple_type, position = arguments.instance_type, index.literal_value

    def codegen(context, builder, sig, args):
        return _member(context, builder, args[0], tuple_type, position)

    return tuple_type[position](block, arguments, index), codegen


def block_call(parameters: tuple):
    """An intrinsic ``call(address, block, arguments, time, dt, with_energy)``: the kernel at
    ``address`` called with ``parameters``, each a position in the packed block or one of
    :data:`SCALARS`; it returns the kernel's int64 status."""

    @intrinsic
    def call(typingctx, address, block, arguments, time, dt, with_energy):
        tuple_type = arguments.instance_type
        scalar_types = dict(zip(SCALARS, SCALAR_TYPES))
        argument_types = tuple(scalar_types[p] if isinstance(p, str) else tuple_type[p]
                               for p in parameters)

        def codegen(context, builder, sig, args):
            scalars = {name: context.cast(builder, value, given, wanted) for name, value, given,
                       wanted in zip(SCALARS, args[3:], sig.args[3:], SCALAR_TYPES)}
            values = [scalars[p] if isinstance(p, str)
                      else _member(context, builder, args[1], tuple_type, p)
                      for p in parameters]
            return _call(context, builder, args[0], argument_types, values)

        return STATUS(address, block, arguments, time, dt, with_energy), codegen

    return call


@functools.cache
def _check_layout(tuple_type) -> None:
    """The packed words are numba's layout of ``tuple_type`` (arrays only, no padding)."""
    context = cpu_target.target_context
    words = 0
    for member in tuple_type:
        if not isinstance(member, types.Array) or member.ndim < 1:
            raise TypeError(f"only arrays of one or more dimensions are packed, not {member}")
        model = context.data_model_manager[member]
        if tuple(model._fields) != _ARRAY_FIELDS:
            raise TypeError(f"numba's array structure changed: {model._fields}")
        words += 5 + 2 * member.ndim
    if context.get_abi_sizeof(context.get_data_type(tuple_type)) != 8 * words:
        raise TypeError(f"the packed layout of {tuple_type} is not numba's")


def pack(arrays: tuple) -> tuple[np.ndarray, types.TypeRef]:
    """The arrays as numba holds a tuple of them, without reference counts (a block of int64
    words: its address is the ``block`` of :func:`argument_at`), and a reference to the tuple's
    numba type (the ``arguments`` of :func:`argument_at`: numba types a reference it is given
    without building it anew, which a call from Python would otherwise do every time)."""
    key = tuple((type(a), a.dtype, a.ndim, a.flags.num) for a in arrays)
    arguments = _TUPLE_TYPES.get(key)
    if arguments is None:  # numba's typeof is slow: ~10 us an array
        tuple_type = numba.typeof(tuple(arrays))
        _check_layout(tuple_type)
        arguments = _TUPLE_TYPES[key] = types.TypeRef(tuple_type)
    words = []
    for a in arrays:
        words += (0, 0, a.size, a.itemsize, a.__array_interface__["data"][0], *a.shape,
                  *a.strides)
    return np.array(words, dtype=np.int64), arguments


def entry_point(kernel, argument_types: tuple) -> int:
    """Address of ``kernel`` (a numba dispatcher) compiled for ``argument_types`` (exactly
    what the caller passes), compiled or loaded from the cache if need be."""
    kernel.compile(argument_types)
    result = kernel.overloads[argument_types]
    if types.unliteral(result.signature.return_type) != STATUS:  # a literal 0: an int64 too
        raise TypeError(f"{kernel.__name__} returns {result.signature.return_type}, not the "
                        f"{STATUS} status that block_call expects")
    return result.library.get_pointer_to_function(result.fndesc.llvm_func_name)
