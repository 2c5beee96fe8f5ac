"""The compiled step loop's plumbing: arrays read from a packed block are the arrays packed
(reads and writes reach them), a kernel called by its address gets its arrays and scalars and
returns its status, and a second process fills numba's cache for this one."""

import importlib
import textwrap

import numba
import numpy as np
import pytest

from legsim.forces.compile_ahead import cached, compile_elsewhere
from legsim.forces.compile_options import KERNEL
from legsim.forces.compiled_call import argument_at, block_call, entry_point, pack


@numba.njit(**KERNEL)
def _scaled_sum(block, arguments, factor):
    """sum(first) * factor, written into third[1, 2]; second[0] read back."""
    first, third = argument_at(block, arguments, 0), argument_at(block, arguments, 2)
    third[1, 2] = first.sum() * factor
    return argument_at(block, arguments, 1)[0]


@numba.njit(**KERNEL)
def _toy_kernel(dt, values, out, with_energy, time):
    """Writes dt, time and the flag into ``out``; returns 1 + the row of the first negative
    value (0 when none)."""
    out[0], out[1], out[2] = dt, time, 1.0 if with_energy else 0.0
    for i in range(values.shape[0]):
        if values[i] < 0.0:
            return i + 1
    return 0


_call_toy = block_call(("dt", 0, 1, "with_energy", "time"))


@numba.njit(**KERNEL)
def _call_by_address(address, block, arguments, time, dt, with_energy):
    return _call_toy(address, block, arguments, time, dt, with_energy)


def test_arrays_read_from_a_block_are_the_arrays_packed():
    rng = np.random.default_rng(3)
    first, second = rng.normal(size=7), np.arange(4, dtype=np.int64) + 11
    third = np.zeros((3, 4))
    block, arguments = pack((first, second, third))
    assert _scaled_sum(block.ctypes.data, arguments, 2.5) == 11
    assert third[1, 2] == pytest.approx(2.5 * first.sum(), rel=1e-15)
    assert np.count_nonzero(third) == 1


def test_a_kernel_called_by_address_gets_its_arrays_and_scalars():
    values, out = np.array([0.5, 2.0, -1.0, 3.0]), np.zeros(3)
    block, arguments = pack((values, out))
    signature = (numba.float64, arguments.instance_type[0], arguments.instance_type[1],
                 numba.boolean, numba.float64)
    address = entry_point(_toy_kernel, signature)
    assert _call_by_address(address, block.ctypes.data, arguments, 0.25, 1e-5, True) == 3
    np.testing.assert_array_equal(out, [1e-5, 0.25, 1.0])
    values[2] = 1.0
    assert _call_by_address(address, block.ctypes.data, arguments, 0.5, 2e-5, False) == 0
    np.testing.assert_array_equal(out, [2e-5, 0.5, 0.0])


def test_a_second_process_fills_the_cache_this_one_reads(tmp_path, monkeypatch):
    (tmp_path / "far_kernel.py").write_text(textwrap.dedent("""
        import numba

        @numba.njit(cache=True)
        def twice_the_sum(values):
            return 2.0 * values.sum()
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    monkeypatch.setattr("os.cpu_count", lambda: 2)  # the second process, even on one core
    kernel = importlib.import_module("far_kernel").twice_the_sum
    signature = (numba.float64[::1],)
    assert cached(kernel, signature) is False
    child = compile_elsewhere([(kernel, signature)])
    assert child is not None and child.wait(timeout=300) == 0
    assert cached(kernel, signature) is True
    kernel.compile(signature)
    assert kernel.stats.cache_hits[signature] == 1  # loaded, not compiled here
    assert kernel(np.array([1.0, 2.5])) == 7.0
