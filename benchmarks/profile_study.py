"""Where a study's runs spend their time: the points of a study run one after another in this
process, as one worker runs them (its caches and reuse included), timed and optionally profiled.

Run:  python benchmarks/profile_study.py pulse [--runs 16] [--profile]
      python benchmarks/profile_study.py morris [--runs 111] [--profile]

* ``pulse``: the 16-point pulse sweep of ``run.py``'s study costs (``low-force-dorsiflexed``,
  footplate speeds 1.1-1.6 m/s); the first point positions the leg and is left out of the timing,
  the others are impact-only runs on that positioning;
* ``morris``: the first ``--runs`` points of the default Morris study of
  ``low-force-dorsiflexed`` (one trajectory is 111 points), in chains of 8 as a worker takes them.

Prints the time per run; with ``--profile``, cProfile's 40 costliest functions (cumulative).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import run  # benchmarks/ is not a package: found through sys.path above

from legsim.sweep import worker
from legsim.sweep.design import load_sweep, make_plan
from legsim.sweep.runner import CHAIN


def pulse_jobs(runs: int) -> list:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "pulse.toml"
        path.write_text(run.study_sweeps(runs)["pulse"])
        plan = load_sweep(path)
    return [worker.Job(p.run_id, plan.parameters, p.values, plan.scenario, None) for p in plan]


def morris_jobs(runs: int) -> list:
    from legsim.sweep import sensitivity

    params, _ = sensitivity.uncertain_parameters(None, None)
    x = sensitivity.sample(sensitivity.problem(params), "morris",
                           sensitivity.METHODS["morris"], 1)
    plan = make_plan("low-force-dorsiflexed",
                     [f"{sensitivity.OVERRIDES}.{p.path}" for p in params], x, label="profile")
    return [worker.Job(p.run_id, plan.parameters, p.values, plan.scenario, None)
            for p in list(plan)[:runs]]


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("study", choices=("pulse", "morris"))
    p.add_argument("--runs", type=int, default=None, help="points (pulse 16, morris 111)")
    p.add_argument("--profile", action="store_true", help="print cProfile's costliest calls")
    args = p.parse_args(argv)
    if args.study == "pulse":
        jobs = pulse_jobs(args.runs or 16)
    else:
        jobs = morris_jobs(args.runs or 111)
    worker.warm()
    if args.study == "pulse":  # the positioning every later point reuses
        worker.run_points(jobs[:1])
        jobs = jobs[1:]
    profile = cProfile.Profile()
    start = time.perf_counter()
    if args.profile:
        profile.enable()
    rows = []
    for i in range(0, len(jobs), CHAIN):
        rows += worker.run_points(jobs[i:i + CHAIN])
    profile.disable()
    wall = time.perf_counter() - start
    statuses = sorted({row["status"] for row in rows})
    print(f"{args.study}: {len(jobs)} runs in {wall:.3f} s, {wall / len(jobs) * 1e3:.1f} ms a run "
          f"(status {', '.join(statuses)})")
    if args.profile:
        pstats.Stats(profile).sort_stats("cumulative").print_stats(40)


if __name__ == "__main__":
    main()
