"""Force laws as tables: one compiled evaluator for every loading function.

Every loading function of the model file (linear, exponential, tabulated, ...) is turned into a
piecewise-linear table once, at build time; the kernels only know tables. A table is linearly
extrapolated beyond its ends with the slopes of its end segments, so a linear law is exact with two
points, and a stiff "bottoming" branch is simply the last segment continued.

All tables of a simulation live in one pool: ``law_x[k, :n]``, ``law_y[k, :n]`` with
``n = law_n[k]``. Elements refer to their laws by row index ``k``. The second half of each
``law_y`` row, ``law_y[k, TABLE_POINTS_MAX + i]``, holds the integral of the law from node 0 to
node i, so an element's stored energy costs one segment search, not a sum over the table.

Units are those of the element: N over m for belts and contacts, N·m over rad for restraints.
"""

from __future__ import annotations

import numba
import numpy as np

from legsim.forces.compile_options import HELPER, KERNEL

#: the most points a table may have; analytic laws are sampled with fewer
TABLE_POINTS_MAX = 128


@numba.njit(**HELPER)
def _segment(law_x, law_n, k, x):
    """Index i of the segment [x_i, x_i+1] used for x (end segments extrapolate)."""
    n = law_n[k]
    if x <= law_x[k, 1]:
        return 0
    if x >= law_x[k, n - 2]:
        return n - 2
    lo = 1
    hi = n - 2
    while hi - lo > 1:  # bisection: law_x[k, lo] <= x < law_x[k, hi]
        mid = (lo + hi) // 2
        if law_x[k, mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@numba.njit(**KERNEL)
def law_force(law_x, law_y, law_n, k, x):
    """Value and slope of law ``k`` at ``x``.

    Returns
    -------
    (float, float)
        f(x) and df/dx, in the element's units.
    """
    i = _segment(law_x, law_n, k, x)
    x0 = law_x[k, i]
    slope = (law_y[k, i + 1] - law_y[k, i]) / (law_x[k, i + 1] - x0)
    return law_y[k, i] + slope * (x - x0), slope


@numba.njit(**HELPER)
def _integral_from_node(law_x, law_y, law_n, k, i, x):
    """Integral of law k from node i to x, where x lies in segment i (or its extrapolation)."""
    x0 = law_x[k, i]
    slope = (law_y[k, i + 1] - law_y[k, i]) / (law_x[k, i + 1] - x0)
    dx = x - x0
    return law_y[k, i] * dx + 0.5 * slope * dx * dx


@numba.njit(**KERNEL)
def law_energy(law_x, law_y, law_n, k, x):
    """Exact integral of law ``k`` from 0 to ``x``: the stored elastic energy [J] of a conservative
    element at coordinate ``x`` (negative x integrates backwards, so the energy of an odd law is
    positive on both sides)."""
    return _antiderivative(law_x, law_y, law_n, k, x) - _antiderivative(law_x, law_y, law_n, k, 0.0)


@numba.njit(**HELPER)
def _antiderivative(law_x, law_y, law_n, k, x):
    """Antiderivative of law k with value 0 at node 0 (node integrals are precomputed)."""
    i = _segment(law_x, law_n, k, x)
    return law_y[k, TABLE_POINTS_MAX + i] + _integral_from_node(law_x, law_y, law_n, k, i, x)


class LawPool:
    """Collects the tables of one simulation and packs them into the kernel's arrays."""

    def __init__(self):
        self._tables: list[tuple[np.ndarray, np.ndarray]] = []

    def add(self, x, y) -> int:
        """Add a table (strictly increasing ``x``, at least two points); returns its index."""
        self._tables.append(_checked(x, y))
        return len(self._tables) - 1

    def arrays(self):
        """``(law_x, law_y, law_n)`` for the kernels; padded rows repeat their last point, and
        ``law_y``'s second half holds the node integrals (trapezoids: exact for linear pieces)."""
        count = max(len(self._tables), 1)
        law_x = np.zeros((count, TABLE_POINTS_MAX))
        law_y = np.zeros((count, 2 * TABLE_POINTS_MAX))
        law_n = np.full(count, 2, dtype=np.int64)
        law_x[:, 1] = 1.0  # a harmless zero law in an empty pool
        for k, (x, y) in enumerate(self._tables):
            _pack(law_x, law_y, law_n, k, x, y)
        return law_x, law_y, law_n

    def replace(self, k: int, x, y, arrays) -> None:
        """Put another table in row ``k``, here and in ``arrays`` (``law_x, law_y, law_n`` as
        :meth:`arrays` gave them): row ``k`` as :meth:`arrays` would now pack it."""
        self._tables[k] = _checked(x, y)
        _pack(*arrays, k, *self._tables[k])


def _checked(x, y):
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 1 or x.shape != y.shape or x.size < 2 or x.size > TABLE_POINTS_MAX:
        raise ValueError(f"a law table needs 2..{TABLE_POINTS_MAX} (x, y) points of equal count")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("a law table must be finite")
    if np.any(np.diff(x) <= 0):
        raise ValueError("a law table's x values must increase strictly")
    return x, y


def _pack(law_x, law_y, law_n, k, x, y):
    """Row ``k`` of the pool's arrays from table (x, y); the node integrals are sums from the
    table's first node on (cumsum: sequential, so a node's sum holds only the nodes before it)."""
    n = x.size
    law_x[k, :n], law_y[k, :n], law_n[k] = x, y, n
    law_x[k, n:TABLE_POINTS_MAX], law_y[k, n:TABLE_POINTS_MAX] = x[-1], y[-1]
    nodes = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(x))])
    law_y[k, TABLE_POINTS_MAX:TABLE_POINTS_MAX + n] = nodes
    law_y[k, TABLE_POINTS_MAX + n:] = 0.0
