"""What every command shares: the exit status of an unstable run, progress on stderr, one
judged run, the output folder and the provenance of a run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import legsim
from legsim.scenario import builtin

#: exit status of a run that went unstable (its partial outputs written, marked incomplete)
EXIT_UNSTABLE = 3


class Progress:
    """A one-line progress bar on stderr over simulated time."""

    def __init__(self, label: str, start_s: float, end_s: float, width: int = 30):
        self.label, self.start, self.end, self.width = label, start_s, end_s, width
        self.shown = -1

    notice = None  # a CompileNotice to stop at the first sample

    def __call__(self, t: float):
        if self.notice is not None:
            self.notice.stop()
        filled = int(self.width * min(max((t - self.start) / (self.end - self.start), 0), 1))
        if filled != self.shown and sys.stderr.isatty():
            self.shown = filled
            bar = "#" * filled + "." * (self.width - filled)
            print(f"\r{self.label} [{bar}] t = {1e3 * t:7.1f} ms", end="", file=sys.stderr,
                  flush=True)

    def done(self):
        if sys.stderr.isatty():
            print(file=sys.stderr)


class CompileNotice:
    """Says on stderr that the first run compiles the kernels, with the seconds spent, until
    the run reports its first sample (:class:`Progress` calls :meth:`stop`)."""

    def __init__(self):
        import threading
        import time

        from legsim.forces.compile_cache import kernels_compiled

        self.active = not kernels_compiled()
        self._stop = threading.Event()
        if not self.active:
            return
        self._start = time.monotonic()
        tty = sys.stderr.isatty()
        print("compiling kernels (first run only, 15 s to a minute)" + ("" if tty else "..."),
              end="" if tty else "\n", file=sys.stderr, flush=True)
        if tty:
            def tick():
                while not self._stop.wait(1.0):
                    print(f"\rcompiling kernels (first run only, 15 s to a minute): "
                          f"{time.monotonic() - self._start:4.0f} s", end="", file=sys.stderr,
                          flush=True)

            threading.Thread(target=tick, daemon=True).start()

    def stop(self):
        if self.active and not self._stop.is_set():
            self._stop.set()
            if sys.stderr.isatty():
                print(" done", file=sys.stderr, flush=True)


def warn_unreliable(result) -> None:
    """One line on stderr when the solver does not vouch for the run."""
    if not result.solver.get("reliable", True) and result.solver.get("complete", True):
        print(f"legsim: warning: {result.scenario}: results not reliable: "
              f"{'; '.join(result.solver.get('unreliable', []))}", file=sys.stderr)


def simulate_judged(model, scenario, stop_after_ms=None):
    """The run, its injuries and risks, and the model it ran (the scenario's overrides
    applied: its tissues and injury thresholds). A run that went unstable comes back as its
    partial result (``solver["complete"]`` False); one with nothing to show raises."""
    from legsim.injury import judge, stop_after_first_failure
    from legsim.scenario.run import apply_overrides

    start = scenario.positioning.start_s if scenario.footplate is not None else 0.0
    bar = Progress(scenario.name, start, scenario.duration_ms * 1e-3)
    bar.notice = CompileNotice()
    judged = apply_overrides(model, scenario)
    after = scenario.stop_after_failure_ms if stop_after_ms is None else stop_after_ms
    stop = None if after is None else stop_after_first_failure(judged, after * 1e-3)
    try:
        result = legsim.simulate(model, scenario, progress=bar, stop=stop)
    except legsim.SimulationError as exc:
        if exc.result is None:
            raise
        result = exc.result
    finally:
        bar.notice.stop()
        bar.done()
    warn_unreliable(result)
    injuries, risk = judge(judged, result)
    return result, injuries, risk, judged


def out_folder(args, default_name: str):
    """``--out`` as given (an empty one is refused by the folder check), or out/<name>."""
    return Path("out") / default_name if args.out is None else args.out


def run_provenance(model_file, scenario, scenario_arg):
    """The summary's provenance of a run of ``scenario_arg`` (a built-in name or a file)."""
    from legsim.io.provenance import provenance
    from legsim.model.loader import builtin_model_path

    return provenance(model_file or builtin_model_path(), scenario,
                      builtin.resolve(scenario_arg))


def milliseconds(text: str) -> float:
    """An argparse type: a time in ms from 0 to 1000."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value <= 1000.0:
        raise argparse.ArgumentTypeError(f"{text!r}: give a time in ms from 0 to 1000")
    return value
