"""Where a legsim step's time goes: MuJoCo, each force family, dispatch, Python, copies.

Run:  python benchmarks/profile_step.py [--steps N] [--repeat R] [--json]

On the seated leg of ``bench_step.py`` (and, with ``--impact``, 5 ms into the impact of
low-force-dorsiflexed), each part is timed alone [us per step, median of R]:

* MuJoCo: ``mj_step`` bare, and with the forces of one kernel evaluation held in
  ``xfrc_applied``/``qfrc_applied`` (what applying our loads costs MuJoCo itself);
* the force kernel in a compiled loop (no dispatch), with and without the energy outputs, and
  each family alone; the kernel called from Python (the plain loop's call: each family's
  kernel in turn);
* the plain Python loop's other parts: ``ForceSystem.commit``, a snapshot's copies (per step at
  one snapshot every 10 steps), the scenario's per-step footplate callback;
* both whole loops (plain and compiled).

Compiles its own harness (not cached): the first run takes a few seconds more.
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numba

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_step

from legsim.engine.native import borrowed
from legsim.forces import kernel
from legsim.forces.belt import belt_forces
from legsim.forces.contact_ellipsoid import ellipsoid_contact_forces
from legsim.forces.contact_plane import plane_contact_forces
from legsim.forces.restraint import restraint_forces
from legsim.forces.rig_loads import rig_forces

FAMILY_NAMES = ("restraint", "belt", "plane_contact", "ellipsoid_contact", "rig")


@numba.njit
def _kernel_loop(n, time, dt, with_energy, packed):
    block, arguments, entries = packed
    total = 0
    for _ in range(n):
        total += kernel.evaluate_step(time, dt, with_energy, block, arguments, entries)
    return total


@numba.njit
def _family_loop(n, family, dt, with_energy, arguments):
    (qpos, qvel, xpos, xmat, xipos, cvel, com, root, lx, ly, ln, r_i, r_f, r_s, r_n, r_o, r_w,
     b_i, b_f, b_p, b_s, b_n, b_o, b_w, plate, p_i, p_f, p_sh, p_s, p_n, p_o, p_w,
     e_i, e_f, e_sh, e_s, e_n, e_o, e_w, g_i, g_f, g_s, g_n, g_o, g_w,
     qfrc, xfrc) = borrowed(arguments)
    total = 0
    for _ in range(n):
        if family == 0:
            total += restraint_forces(dt, qpos, qvel, lx, ly, ln, r_i, r_f, r_s, r_n, r_o, qfrc,
                                      r_w, with_energy)
        elif family == 1:
            total += belt_forces(0.0, dt, xpos, xmat, xipos, cvel, com, root, lx, ly, ln, b_i,
                                 b_f, b_p, b_s, b_n, b_o, xfrc, b_w, with_energy)
        elif family == 2:
            total += plane_contact_forces(dt, xpos, xmat, xipos, cvel, com, root, lx, ly, ln,
                                          plate, p_i, p_f, p_sh, p_s, p_n, p_o, xfrc, p_w,
                                          with_energy)
        elif family == 3:
            total += ellipsoid_contact_forces(dt, xpos, xmat, xipos, cvel, com, root, lx, ly,
                                              ln, e_i, e_f, e_sh, e_s, e_n, e_o, xfrc, e_w,
                                              with_energy)
        else:
            total += rig_forces(dt, xpos, xmat, xipos, cvel, com, root, g_i, g_f, g_s, g_n, g_o,
                                xfrc, g_w)
    return total


def _per_step(run, n, repeat) -> float:
    values = []
    for _ in range(repeat):
        start = time.perf_counter()
        run(n)
        values.append(1e6 * (time.perf_counter() - start) / n)
    return statistics.median(values)


def breakdown(engine, steps: int, repeat: int) -> dict:
    """Per-step costs [us] of the parts of a step, on copies of ``engine``."""
    m, d, forces, dt = engine.mj, engine.data, engine.forces, engine.dt
    mujoco.mj_step1(m, d)
    args = forces.arguments(d)
    forces.evaluate(d, dt, False)
    out = {}

    def fresh():
        return copy.deepcopy(engine)

    out["mujoco_bare"] = _per_step(lambda n: mujoco.mj_step(m, fresh().data, nstep=n), steps,
                                   repeat)

    def with_loads(n):  # the loads of one evaluation, held: MuJoCo's work with them applied
        e = fresh()
        e.data.xfrc_applied[:], e.data.qfrc_applied[:] = d.xfrc_applied, d.qfrc_applied
        mujoco.mj_step(e.mj, e.data, nstep=n)

    out["mujoco_with_loads"] = _per_step(with_loads, steps, repeat)
    packed = forces.packed(d)
    for energy in (False, True):
        _kernel_loop(1, d.time, dt, energy, packed)
        out[f"kernel_energy_{energy}"] = _per_step(
            lambda n, energy=energy: _kernel_loop(n, d.time, dt, energy, packed), steps, repeat)
    for k, name in enumerate(FAMILY_NAMES):
        _family_loop(1, k, dt, False, args)
        out[f"family_{name}"] = _per_step(
            lambda n, k=k: _family_loop(n, k, dt, False, args), steps, repeat)

    def dispatched(n):
        for _ in range(n):
            kernel.evaluate_forces(d.time, dt, False, *args)

    out["kernel_from_python"] = _per_step(dispatched, steps // 5, repeat)
    out["dispatch"] = out["kernel_from_python"] - out["kernel_energy_False"]
    out["python_commit"] = _per_step(lambda n: [forces.commit() for _ in range(n)], steps // 5,
                                     repeat)
    recording, layout = fresh(), None
    from legsim.engine.recording import row_layout

    layout = row_layout(recording.data, recording.forces)

    def snapshots(n):
        for _ in range(n // bench_step.RECORD_EVERY):
            segment = recording.snapshots.room(layout, 1)
            recording._state_snapshot(segment, segment.used)
            segment.arrays["sensor"][segment.used] = recording.data.sensordata
            segment.used += 1

    out["snapshot_copies"] = _per_step(snapshots, steps, repeat)
    if engine.on_step is not None and callable(engine.on_step):
        callback = fresh()
        out["scenario_on_step"] = _per_step(
            lambda n: [callback.on_step(callback) for _ in range(n)], steps // 5, repeat)
    for compiled in (False, True):
        key = "loop_compiled" if compiled else "loop_plain"
        if compiled and engine.on_step is not None and not hasattr(engine.on_step, "prescribe"):
            continue  # a per-step Python callback: the compiled loop does not take it

        def whole(n, compiled=compiled):
            e = fresh()
            e.compiled = compiled
            e.advance(n * dt, bench_step.RECORD_EVERY)

        out[key] = _per_step(whole, steps if compiled else steps // 5, repeat)
    return out


def impact_engine():
    """low-force-dorsiflexed 5 ms into the impact (positioning in the plain loop: slow)."""
    from legsim.model.loader import load_model
    from legsim.scenario import builtin
    from legsim.scenario.run import prepare

    model, scenario = load_model(), builtin.load("low-force-dorsiflexed")
    engine = copy.deepcopy(prepare(model, scenario).engine)
    engine.on_step.pulse = scenario.footplate.pulse.build()
    engine.advance(5e-3)
    return engine


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=10000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--impact", action="store_true", help="also profile an impact state")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    engine = bench_step.fresh_engine()
    engine.advance(10 * engine.dt, bench_step.RECORD_EVERY)  # JIT from the cache
    results = {"seated": breakdown(engine, args.steps, args.repeat)}
    if args.impact:
        results["impact"] = breakdown(impact_engine(), args.steps, args.repeat)
    if args.json:
        print(json.dumps(results, indent=2))
        return
    for state, parts in results.items():
        print(f"{state} (us per step, median of {args.repeat})")
        for key, value in parts.items():
            print(f"  {key:<28}{value:8.2f}")


if __name__ == "__main__":
    main()
