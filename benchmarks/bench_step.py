"""Per-step cost of legsim's step loop against the bare MuJoCo model.

Run:  python benchmarks/bench_step.py [--steps N] [--repeat R] [--json]

Prints, from one run on this machine: the bare MuJoCo step (the same MjModel, our forces off),
the full legsim step (mj_step1, the force kernel, mj_step2, state commit), their ratio, and the
force overhead relative to the bare step. Medians of R repeats; the machine is shared, so compare
ratios measured in the same run only.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import mujoco

from legsim.engine.build import build
from legsim.engine.step import Engine
from legsim.model.loader import load_model
from legsim.scenario.run import GRAVITY


def _engine():
    engine = Engine(build(load_model(), gravity=GRAVITY))
    engine.set_coordinate("knee", "rotation", 1.0)
    engine.set_coordinate("hip", "rotation", -2.57)
    engine.forward()
    return engine


def bare_loop(engine, n):
    """The same model stepped by MuJoCo alone, one Python call per step (as legsim steps)."""
    m, d = engine.mj, engine.data
    start = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step1(m, d)
        mujoco.mj_step2(m, d)
    return (time.perf_counter() - start) / n


def bare_native(engine, n):
    """MuJoCo stepping n steps in one call (no Python per step)."""
    m, d = engine.mj, engine.data
    start = time.perf_counter()
    mujoco.mj_step(m, d, nstep=n)
    return (time.perf_counter() - start) / n


def legsim_loop(engine, n):
    start = time.perf_counter()
    engine.advance(n * engine.dt)
    return (time.perf_counter() - start) / n


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args(argv)
    engine = _engine()
    engine.advance(10 * engine.dt)  # JIT from cache, warm-up
    runs = {"bare_mj_step_nstep_us": [], "bare_step1_step2_us": [], "legsim_step_us": []}
    for _ in range(args.repeat):
        runs["bare_mj_step_nstep_us"].append(1e6 * bare_native(_engine(), args.steps))
        runs["bare_step1_step2_us"].append(1e6 * bare_loop(_engine(), args.steps))
        runs["legsim_step_us"].append(1e6 * legsim_loop(_engine(), args.steps))
    med = {k: statistics.median(v) for k, v in runs.items()}
    med["ratio_legsim_to_bare_loop"] = med["legsim_step_us"] / med["bare_step1_step2_us"]
    med["force_overhead_per_bare_step"] = (med["legsim_step_us"] - med["bare_step1_step2_us"]) / \
        med["bare_step1_step2_us"]
    med["families"] = [name for name, _ in _engine().forces.families()]
    if args.json:
        print(json.dumps(med, indent=2))
        return
    print(f"steps per run {args.steps}, median of {args.repeat}; families: {med['families']}")
    for key in ("bare_mj_step_nstep_us", "bare_step1_step2_us", "legsim_step_us"):
        print(f"  {key:<32}{med[key]:8.2f} us/step  ({1e6 / med[key]:9.0f} steps/s)")
    print(f"  legsim / bare loop               {med['ratio_legsim_to_bare_loop']:8.2f}")
    print(f"  force overhead / bare step       {med['force_overhead_per_bare_step']:8.2f}")


if __name__ == "__main__":
    main()
