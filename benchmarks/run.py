"""legsim's benchmark: step cost, built-in scenarios, cold start, sweep throughput, in one run.

Run:  python benchmarks/run.py [--repeat R] [--steps N] [--sweep-runs K] [--no-sweep] [--json]

1. step cost (``bench_step.py``): bare MuJoCo step of the same model, legsim step with every
   force family, their ratio and the force overhead;
2. every built-in scenario (``legsim.scenario.builtin.names()``): wall time of a full run
   (``prepare`` = positioning, then ``simulate`` = impact and channels), and the impact phase's
   stepping per simulated millisecond and per 100 ms;
3. cold start of ``legsim run`` in a fresh process with a warm numba cache: the import, the
   time to the first step (import, model, build, JIT from the cache), and the whole command on a
   1 ms scenario (outputs and plots included); and the first step with an EMPTY numba cache
   (``NUMBA_CACHE_DIR`` a new folder): the first run after an install, every kernel compiled
   (``--no-compile`` skips it: a minute or more);
4. sweep throughput (runs/s) of ``legsim.sweep.run_sweep`` with 1 and 2 local workers, on a
   grid of footplate rolls (every run positions its own leg: full runs);
5. study costs: a 16-run roll sweep against a 16-run pulse sweep (one positioning per worker)
   on 2 workers, each starting its own workers: in this process, once its first pool has
   started (workers are forks of a warm fork server: ``legsim.sweep.warm_server``), and as
   ``legsim sweep`` commands (a new process each, paying its whole start-up); and the start-up
   of a process's first pool, in a fresh process;
6. ``--morris N``: ``legsim sensitivity`` (Morris, N trajectories, ``--morris-only`` patterns)
   on ``low-force-dorsiflexed`` with 2 workers, and from its wall time per run the default
   study's (10 trajectories of every uncertain parameter) estimated: runs x (wall / runs); the
   start-up paid once is counted in every run, so the estimate errs high. Vary every parameter
   (no ``--morris-only``) for an estimate: a run that differs from its neighbour only in a
   value that run never used is reused (``legsim.scenario.reuse``), so the share of such
   parameters sets the cost a run;
7. memory: the peak resident memory of a long run (10 s at 10 kHz by default: the seated leg
   swinging free, simulated, judged and written) above the process before it, in a fresh
   process.

Medians of ``--repeat`` repeats; ratios from the same run only (the machine is shared).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_step  # benchmarks/ is not a package: found through sys.path above

#: a scenario of 100 steps with no positioning, for the cold start of ``legsim run``
COLD_SCENARIO = """name = "cold-start"
duration_ms = 1.0
output_rate_hz = 10000
"""
FIRST_STEP = """
import time
start = time.perf_counter()
import legsim
from legsim.engine.step import Engine
from legsim.model.loader import load_model
engine = Engine(legsim.build(load_model()))
engine.relax_maxwell()  # what placing the leg does before a scenario's first step
engine.advance(engine.dt, 1)
print(time.perf_counter() - start)
"""
#: a long run in a fresh process: the seated leg swinging free (no positioning) for DURATION at
#: RATE, simulated, judged and written (channels.csv, channels.json, summary.json; no figures);
#: prints the resident memory before the run and its peak during it, in MB
LONG_RUN = """
import re, sys, tempfile, warnings
from pathlib import Path
from legsim.injury import injury_summary, judge
from legsim.io.results import write_outputs
from legsim.model.loader import load_model
from legsim.scenario import builtin
from legsim.scenario.run import simulate
from legsim.scenario.schema import load_scenario


def status(key):
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return float(line.split()[1]) / 1024.0


def scenario(folder, ms, rate):
    text = builtin.path("free-swing").read_text()
    text = re.sub(r"(?m)^duration_ms\\s*=.*$", f"duration_ms = {ms}", text)
    text = re.sub(r"(?m)^output_rate_hz\\s*=.*$", f"output_rate_hz = {rate}", text)
    path = Path(folder) / "long.toml"
    path.write_text(text)
    return load_scenario(path)


model = load_model()
with tempfile.TemporaryDirectory() as folder, warnings.catch_warnings():
    warnings.simplefilter("ignore")
    simulate(model, scenario(folder, 12.0, 10000))  # imports and kernels, before the baseline
    long = scenario(folder, float(sys.argv[1]) * 1e3, int(sys.argv[2]))
    base = status("VmRSS")
    Path("/proc/self/clear_refs").write_text("5")  # the peak (VmHWM) from here on
    result = simulate(model, long)
    write_outputs(result, Path(folder) / "out", injury_report=injury_summary(*judge(model, result)))
    print(base, status("VmHWM"), len(result.time_s), len(result.channels))
"""
#: every point rolls the footplate differently: each run positions its own leg (a full run)
SWEEP = """base = "low-force-dorsiflexed"
design = "grid"
[parameters]
"footplate.rotation_x_deg" = {rolls}
"""
#: every point changes only the pulse: a worker positions the leg once, then reuses it
PULSE_SWEEP = """base = "low-force-dorsiflexed"
design = "grid"
[parameters]
"footplate.pulse.velocity_m_s" = {values}
"""


def study_sweeps(runs: int) -> dict[str, str]:
    """The sweep files of ``study_costs`` (and ``profile_study.py``): ``runs`` footplate rolls
    over +-3 deg (every run positions its leg), ``runs`` pulse speeds over 1.1-1.6 m/s (a worker
    positions once)."""
    rolls = [round(-3.0 + 6.0 * i / max(runs - 1, 1), 3) for i in range(runs)]
    speeds = [round(1.1 + 0.5 * i / max(runs - 1, 1), 4) for i in range(runs)]
    return {"roll": SWEEP.format(rolls=rolls), "pulse": PULSE_SWEEP.format(values=speeds)}


def scenario_times(repeat: int) -> dict:
    """Per built-in scenario: medians of full, positioning and impact wall times [s]."""
    from legsim.model.loader import load_model
    from legsim.scenario import builtin
    from legsim.scenario.run import prepare, simulate

    model, out = load_model(), {}
    for name in builtin.names():
        scenario = builtin.load(name)
        runs = []
        for _ in range(repeat):
            start = time.perf_counter()
            prepared = prepare(model, scenario)
            positioned = time.perf_counter()
            result = simulate(model, scenario, prepared)
            end = time.perf_counter()
            stepping = result.solver["wall_s"] - prepared.engine.wall_s  # the copy's own steps
            runs.append((end - start, positioned - start, end - positioned, stepping))
        full, positioning, impact, stepping = (statistics.median(v) for v in zip(*runs))
        ms = scenario.duration_ms
        out[name] = {"full_s": full, "positioning_s": positioning, "impact_s": impact,
                     "impact_stepping_s": stepping, "simulated_ms": ms,
                     "impact_stepping_s_per_ms": stepping / ms,
                     "impact_stepping_s_per_100ms": 100.0 * stepping / ms,
                     "footplate": scenario.footplate is not None}
    return out


def _wall(command: list[str], env=None) -> tuple[float, str]:
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env, check=True)
    return time.perf_counter() - start, done.stdout


def cold_start(repeat: int) -> dict:
    """Fresh-process times [s]: import, first step, and ``legsim run`` on a 1 ms scenario."""
    python = sys.executable
    legsim_cli = [python, "-c", "import sys; from legsim.cli import main; sys.exit(main())"]
    with tempfile.TemporaryDirectory() as folder:
        scenario = Path(folder) / "cold-start.toml"
        scenario.write_text(COLD_SCENARIO)
        run = legsim_cli + ["run", str(scenario), "--out", str(Path(folder) / "out")]
        _wall(run)  # fills the numba cache if it was cold
        imports, first, whole = [], [], []
        for _ in range(repeat):
            imports.append(_wall([python, "-c", "import legsim.cli"])[0])
            first.append(float(_wall([python, "-c", FIRST_STEP])[1].split()[-1]))
            whole.append(_wall(run)[0])
    return {"import_s": statistics.median(imports), "first_step_s": statistics.median(first),
            "legsim_run_s": statistics.median(whole)}


def cold_compile(repeat: int) -> dict:
    """Fresh-process time [s] to the first step with an empty numba cache (the first run after
    an install: import, model, build, every kernel compiled): wall, and the user CPU time of the
    process and the second compile process it starts (steadier than wall on a shared machine);
    and the whole first ``legsim run`` of a 1 ms scenario with an empty cache (figures and
    report included)."""
    first, cpu, run = [], [], []
    legsim_cli = [sys.executable, "-c", "import sys; from legsim.cli import main; sys.exit(main())"]
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
            first.append(float(_wall([sys.executable, "-c", FIRST_STEP], env=env)[1].split()[-1]))
            cpu.append(resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - before)
        with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as folder:
            scenario = Path(folder) / "cold-start.toml"
            scenario.write_text(COLD_SCENARIO)
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            out = str(Path(folder) / "out")
            run.append(_wall(legsim_cli + ["run", str(scenario), "--out", out], env=env)[0])
    return {"first_step_empty_cache_s": statistics.median(first),
            "first_step_empty_cache_user_cpu_s": statistics.median(cpu),
            "first_legsim_run_empty_cache_s": statistics.median(run), "repeats": repeat}


def long_run_memory(duration_s: float, rate_hz: int) -> dict:
    """Peak resident memory of a long run [MB] above the process before it (imports, model,
    kernels), and per output sample [bytes], from a fresh process (``LONG_RUN``)."""
    start = time.perf_counter()
    out = _wall([sys.executable, "-c", LONG_RUN, str(duration_s), str(rate_hz)])[1].split()
    base, peak, samples, channels = float(out[0]), float(out[1]), int(out[2]), int(out[3])
    return {"duration_s": duration_s, "output_rate_hz": rate_hz, "samples": samples,
            "channels": channels, "base_MB": base, "peak_MB": peak, "run_MB": peak - base,
            "bytes_per_sample": (peak - base) * 2**20 / samples,
            "wall_s": time.perf_counter() - start}


def sweep_throughput(runs: int, workers=(1, 2)) -> dict:
    """Runs/s of ``run_sweep`` on a grid of ``runs`` points per worker count."""
    try:
        from legsim.sweep import run_sweep
    except ImportError as exc:
        return {"skipped": f"legsim.sweep is not available ({exc})"}
    out = {"runs": runs}
    with tempfile.TemporaryDirectory() as folder:
        sweep = Path(folder) / "sweep.toml"
        sweep.write_text(study_sweeps(runs)["roll"])
        for count in workers:
            report = run_sweep(sweep, Path(folder) / f"out{count}", workers=count,
                               progress=False)
            out[f"workers_{count}"] = {"runs_per_s": report.runs_per_s, "wall_s": report.wall_s,
                                       "ok": report.ok, "errors": report.errors}
    return out


#: the start-up of a process's first local pool: its fork server warms (spawned workers, on a
#: tree before the fork server: each worker warms itself)
FIRST_POOL = """
import os, time
from concurrent.futures import wait
if __name__ == "__main__":
    from legsim.sweep.runner import Workers
    start = time.perf_counter()
    with Workers({workers}) as pool:
        wait([pool.executor.submit(os.getpid) for _ in range({workers})])
        print(time.perf_counter() - start)
"""


def study_costs(runs: int = 16, workers: int = 2) -> dict:
    """Wall times [s] of a ``runs``-point roll sweep (every run positions) and pulse sweep
    (positioned once per worker) on ``workers`` workers: each starting its own workers, in
    this process once its first pool has started (a script or notebook running several studies),
    and as ``legsim sweep`` commands, each a new process that pays its whole start-up; and the
    start-up of a process's first pool (in a fresh process: until every worker is warm)."""
    from concurrent.futures import wait

    from legsim.sweep.runner import Workers, run_sweep

    out = {"runs": runs, "workers": workers}
    first = subprocess.run([sys.executable, "-c", FIRST_POOL.format(workers=workers)],
                           capture_output=True, text=True, check=True)
    out["startup_s"] = float(first.stdout.split()[-1])
    with Workers(workers) as pool:  # this process's first pool: its start-up is paid here
        wait([pool.executor.submit(os.getpid) for _ in range(workers)])
    legsim = [sys.executable, "-m", "legsim.cli"]
    with tempfile.TemporaryDirectory() as folder:
        files = {}
        for name, text in study_sweeps(runs).items():
            files[name] = Path(folder) / f"{name}.toml"
            files[name].write_text(text)
        for name, path in files.items():  # each sweep starts (forks) its own workers
            start = time.perf_counter()
            done = run_sweep(path, Path(folder) / f"{name}-own", workers=workers, progress=False)
            out[f"{name}_s"] = time.perf_counter() - start
            out[f"{name}_ok"] = done.ok
        for name, path in files.items():  # the command line: a new process each
            start = time.perf_counter()
            subprocess.run([*legsim, "sweep", str(path), "--out", str(Path(folder) / f"{name}-cli"),
                            "--workers", str(workers)], capture_output=True, check=True)
            out[f"{name}_command_s"] = time.perf_counter() - start
    out["roll_over_pulse"] = out["roll_s"] / out["pulse_s"]
    out["roll_over_pulse_command"] = out["roll_command_s"] / out["pulse_command_s"]
    return out


def morris_cost(trajectories: int, only=None, workers: int = 2,
                scenario: str = "low-force-dorsiflexed") -> dict:
    """Wall time [s] of a Morris study of ``trajectories`` on ``workers`` workers, and the
    default design's estimated from it (see the module's docstring, item 6)."""
    from legsim.sweep.sensitivity import METHODS, run_sensitivity, uncertain_parameters

    varied = len(uncertain_parameters(None, only)[0])
    default_runs = METHODS["morris"] * (len(uncertain_parameters(None, None)[0]) + 1)
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        run_sensitivity(scenario, Path(folder) / "study", samples=trajectories,
                        workers=workers, only=only, progress=False)
        wall = time.perf_counter() - start
    runs = trajectories * (varied + 1)
    return {"scenario": scenario, "workers": workers, "trajectories": trajectories,
            "parameters": varied, "runs": runs, "wall_s": wall, "per_run_s": wall / runs,
            "default_runs": default_runs,
            "default_estimate_s": default_runs * wall / runs}


def report(results: dict) -> str:
    lines = [bench_step.report(results["step"], results["impact_step"]),
             "built-in scenarios (median wall, s):"]
    for name, r in results["scenarios"].items():
        lines.append(f"  {name:<26} full {r['full_s']:6.2f}  positioning {r['positioning_s']:6.2f}"
                     f"  impact {r['impact_s']:5.2f} (stepping {r['impact_stepping_s']:5.3f} for "
                     f"{r['simulated_ms']:g} ms: {r['impact_stepping_s_per_100ms']:5.3f} s per "
                     f"100 ms)")
    c = results["cold_start"]
    lines.append(f"cold start (fresh process, warm cache): import {c['import_s']:.2f} s, first "
                 f"step {c['first_step_s']:.2f} s, legsim run (1 ms) {c['legsim_run_s']:.2f} s")
    k = results["cold_compile"]
    if "skipped" in k:
        lines.append(f"first run after an install: skipped, {k['skipped']}")
    else:
        lines.append(f"first run after an install (empty numba cache): first step "
                     f"{k['first_step_empty_cache_s']:.1f} s wall, "
                     f"{k['first_step_empty_cache_user_cpu_s']:.1f} s user CPU; the first "
                     f"legsim run (1 ms) {k['first_legsim_run_empty_cache_s']:.1f} s wall "
                     f"(median of {k['repeats']})")
    full = [r["full_s"] for r in results["scenarios"].values() if r["footplate"]]
    swing = [r for name, r in results["scenarios"].items() if not r["footplate"]]
    if full and swing:
        lines.append(f"full built-in run / free-swing full run: {max(full):.2f} / "
                     f"{swing[0]['full_s']:.2f} s = {max(full) / swing[0]['full_s']:.1f}")
        solver = swing[0]["impact_stepping_s"]  # free-swing: no positioning, all stepping
        lines.append(f"full built-in run / free-swing solver time: {max(full):.2f} / "
                     f"{solver:.2f} s = {max(full) / solver:.1f} (issue 17's target: <= 2)")
    mo = results.get("morris")
    if mo and "skipped" not in mo:
        lines.append(f"legsim sensitivity (Morris, {mo['trajectories']} trajectories of "
                     f"{mo['parameters']} parameters, {mo['runs']} runs, {mo['workers']} workers, "
                     f"{mo['scenario']}): {mo['wall_s']:.1f} s, {mo['per_run_s']:.2f} s a run; "
                     f"the default study ({mo['default_runs']} runs) estimated "
                     f"{mo['default_estimate_s'] / 60:.1f} min")
    m = results.get("memory")
    if m and "skipped" not in m:
        lines.append(f"memory: {m['duration_s']:g} s at {m['output_rate_hz'] / 1e3:g} kHz "
                     f"({m['samples']:,} samples, {m['channels']} channels): peak "
                     f"{m['run_MB']:.0f} MB above the process before the run ({m['base_MB']:.0f} "
                     f"MB), {m['bytes_per_sample']:.0f} B a sample")
    st = results.get("studies")
    if st and "skipped" not in st and "startup_s" in st:
        lines.append(f"studies of {st['runs']} runs on {st['workers']} workers, each starting its "
                     f"workers: roll sweep {st['roll_s']:.2f} s, pulse sweep {st['pulse_s']:.2f} s "
                     f"(x{st['roll_over_pulse']:.1f}); as legsim sweep commands "
                     f"{st['roll_command_s']:.2f} s and {st['pulse_command_s']:.2f} s "
                     f"(x{st['roll_over_pulse_command']:.1f}); a process's first pool starts in "
                     f"{st['startup_s']:.2f} s")
    s = results["sweep"]
    if "skipped" in s:
        lines.append(f"sweep: skipped, {s['skipped']}")
    else:
        lines.append(f"sweep of {s['runs']} runs: " + ", ".join(
            f"{k.replace('_', ' ')} {v['runs_per_s']:.2f} runs/s ({v['ok']} ok)"
            for k, v in s.items() if k.startswith("workers")))
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3, help="repeats of every timing (median)")
    p.add_argument("--steps", type=int, default=20000, help="steps per step-cost timing")
    p.add_argument("--sweep-runs", type=int, default=8, help="runs of the sweep timing")
    p.add_argument("--no-compile", action="store_true",
                   help="skip the first step with an empty numba cache (a minute or more each)")
    p.add_argument("--no-sweep", action="store_true",
                   help="skip the sweep throughput and the study costs")
    p.add_argument("--memory-s", type=float, default=10.0,
                   help="simulated seconds of the long run whose memory is measured (0: skip)")
    p.add_argument("--memory-rate", type=int, default=10000, help="its output rate [Hz]")
    p.add_argument("--morris", type=int, default=0, metavar="N",
                   help="time legsim sensitivity with N Morris trajectories on 2 workers and "
                   "estimate the default study from it (0: skip; 10 is the default study)")
    p.add_argument("--morris-only", action="append", metavar="PATTERN",
                   help="vary only the uncertain parameters matching it (repeatable)")
    p.add_argument("--only", choices=["scenarios", "studies", "morris"], action="append",
                   help="run only these sections (repeatable; default: all)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args(argv)
    if args.only:
        return _sections(args)
    results = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]},
               "step": bench_step.step_costs(args.steps, max(args.repeat, 5)),
               "impact_step": bench_step.impact_step_costs(repeat=max(args.repeat, 5)),
               "scenarios": scenario_times(args.repeat),
               "cold_start": cold_start(args.repeat),
               "cold_compile": ({"skipped": "--no-compile"} if args.no_compile
                                else cold_compile(1)),
               "sweep": ({"skipped": "--no-sweep"} if args.no_sweep
                         else sweep_throughput(args.sweep_runs)),
               "studies": {"skipped": "--no-sweep"} if args.no_sweep else study_costs(),
               "memory": ({"skipped": "--memory-s 0"} if args.memory_s <= 0
                          else long_run_memory(args.memory_s, args.memory_rate))}
    results["morris"] = ({"skipped": "--morris 0"} if args.morris <= 0
                         else morris_cost(args.morris, args.morris_only))
    print(json.dumps(results, indent=2) if args.json else report(results))


def _sections(args) -> None:
    """``--only``: the sections asked for, printed as JSON."""
    results = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]}}
    if "scenarios" in args.only:
        results["scenarios"] = scenario_times(args.repeat)
        full = [r["full_s"] for r in results["scenarios"].values() if r["footplate"]]
        swing = [r for r in results["scenarios"].values() if not r["footplate"]]
        if full and swing:
            results["full_over_free_swing_solver"] = max(full) / swing[0]["impact_stepping_s"]
    if "studies" in args.only:
        results["studies"] = study_costs()
    if "morris" in args.only:
        results["morris"] = morris_cost(max(args.morris, 1), args.morris_only)
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
