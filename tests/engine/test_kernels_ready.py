"""The Maxwell relaxation that places a leg readies the compiled loop's kernels first.

On the first run after an install the kernels are compiled in two processes at once when the
compiled loop asks for them (``forces/compile_ahead.py``); the relaxation's Python calls of the
family kernels, which come earlier in every scenario (``scenario.run.place_leg``), would have
compiled them one after another in this process. So ``Engine.relax_maxwell`` first takes an
advance of no steps, which must leave the leg exactly as it was.
"""

from __future__ import annotations

import numpy as np

import legsim
import legsim.engine.step as step
from legsim.engine.step import Engine
from legsim.model.loader import load_model


def _state(engine):
    return (engine.time, engine.steps, len(engine.snapshots), engine.qpos.copy(),
            engine.data.qvel.copy(), [t.state.copy() for _, t in engine.forces.families()],
            [t.out.copy() for _, t in engine.forces.families()])


def test_an_advance_of_no_steps_changes_nothing():
    engine = Engine(legsim.build(load_model()))
    engine.advance(20 * engine.dt, 5)  # a leg in motion, some samples recorded
    before = _state(engine)
    assert engine.compiled
    step.advance_compiled(engine, 0, 0, None)
    after = _state(engine)
    assert before[:3] == after[:3]
    for a, b in zip(before[3:5], after[3:5], strict=True):
        assert np.array_equal(a, b)
    for family_a, family_b in zip(before[5:], after[5:], strict=True):
        for a, b in zip(family_a, family_b, strict=True):
            assert np.array_equal(a, b)


def test_the_relaxation_readies_the_compiled_kernels_first(monkeypatch):
    engine = Engine(legsim.build(load_model()))
    calls = []
    compiled = step.advance_compiled
    monkeypatch.setattr(step, "advance_compiled",
                        lambda *args: calls.append(("loop", args[1])) or compiled(*args))
    relax = engine.forces.relax_maxwell
    monkeypatch.setattr(engine.forces, "relax_maxwell",
                        lambda *args: calls.append(("relax", None)) or relax(*args))
    engine.relax_maxwell()
    assert calls == [("loop", 0), ("relax", None)]
    engine.compiled = False  # the plain loop's engine has no compiled kernels to ready
    calls.clear()
    engine.relax_maxwell()
    assert calls == [("relax", None)]
