"""MADYMO DAMP_AMP_FUNC as a table: the damping force is c x factor(penetration) x rate."""

from __future__ import annotations

import numpy as np
import pytest

from legsim.forces import contact_plane as cp
from legsim.forces.laws import LawPool
from legsim.model.contacts import DampingAmplification


def _normal(delta, rate, amp_table):
    pool = LawPool()
    k = pool.add([-1.0, 1.0], [-1e5, 1e5])                # 100 N/mm, elastic
    amp = pool.add(*amp_table.table())
    lx, ly, ln = pool.arrays()
    f_par = np.zeros((1, cp.F_PAR_SIZE))
    f_par[0, cp.DAMPING] = 300.0
    state = np.zeros((1, cp.STATE_SIZE))
    out = np.zeros((1, cp.OUT_SIZE))
    f_n = cp.normal_force(lx, ly, ln, k, amp, f_par, 0, delta, rate, 1e-5, state, state.copy(),
                          out)
    return f_n, out[0, cp.OUT_DAMPING]


AMP = DampingAmplification(x=[0.0, 2.0, 9.0, 12.0], y=[0.0, 1.0, 1.0, 4.0], x_unit="mm",
                           source="test")


@pytest.mark.parametrize("delta_mm, factor", [(1.0, 0.5), (5.0, 1.0), (10.5, 2.5), (12.0, 4.0),
                                              (20.0, 4.0)])
def test_damping_follows_the_table(delta_mm, factor):
    f_n, damping = _normal(delta_mm * 1e-3, 0.2, AMP)
    assert damping == pytest.approx(300.0 * factor * 0.2, rel=1e-12)
    assert f_n == pytest.approx(1e5 * delta_mm * 1e-3 + 300.0 * factor * 0.2, rel=1e-12)


def test_no_damping_force_jump_at_first_contact():
    # the factor grows from 0 with the penetration: at 1 nm it is 5e-7
    assert _normal(1e-9, 5.0, AMP)[1] == pytest.approx(300.0 * 5.0 * 1e-9 / 2e-3, rel=1e-9)


@pytest.mark.parametrize("x, y, fragment", [([0.5, 2.0], [0.0, 1.0], "start at (0, 0)"),
                                            ([0.0, 2.0], [0.1, 1.0], "start at (0, 0)"),
                                            ([0.0, 2.0, 1.0], [0.0, 1.0, 1.0], "increase"),
                                            ([0.0, 2.0], [0.0, -1.0], ">= 0")])
def test_bad_tables_are_refused(x, y, fragment):
    with pytest.raises(ValueError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        DampingAmplification(x=x, y=y, x_unit="mm", source="test")
