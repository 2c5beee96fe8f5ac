"""Running a sweep: every point of a plan, on a process pool or a Dask cluster, into one table.

Each point runs in a worker (:func:`run_point`), which loads the model file once per process
and returns one flat row; the parent appends rows to ``DIR/results.csv`` as they complete.

Failure handling:

* a run that fails (a value the schema rejects, an unstable simulation) is a row with
  ``status = error`` and the one-line message; the sweep goes on;
* a worker process that dies loses nothing. On the local pool, the runs that were in the broken
  pool are run again one at a time, so the one that kills its worker is known; it is retried
  until it has died ``RETRIES`` times on its own, then recorded as ``worker died``. On Dask, the
  scheduler reruns the run on another worker (``distributed.scheduler.allowed-failures`` times)
  before it is recorded as ``worker died``;
* a rerun into the same folder skips every run id already in ``results.csv`` (resume).
"""

from __future__ import annotations

import functools
import itertools
import multiprocessing
import os
import sys
import time
from collections import Counter, deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

from legsim.io.results import summary
from legsim.model.loader import load_model
from legsim.scenario.run import simulate
from legsim.scenario.schema import scenario_from_dict
from legsim.sweep.design import Plan, SweepError, apply_point, load_sweep
from legsim.sweep.table import ResultsTable, write_parquet

#: isolated deaths after which a run is recorded as "worker died" (it has then run 1 + RETRIES
#: times: once in the pool that broke, RETRIES times alone)
RETRIES = 2

#: TEST ONLY: comma-separated run ids whose worker exits with os._exit(1) after simulating, to
#: test that a killed worker loses nothing. With TEST_KILL_ONCE_ENV naming a folder, each of
#: them dies only on its first try (a marker file there remembers it).
TEST_KILL_ENV = "LEGSIM_TEST_KILL_RUN_IDS"
TEST_KILL_ONCE_ENV = "LEGSIM_TEST_KILL_ONCE_DIR"


@dataclass(frozen=True)
class Job:
    """What a worker needs for one run (small and picklable)."""

    run_id: str
    parameters: tuple
    values: tuple
    scenario: dict
    model: str | None


@dataclass(frozen=True)
class SweepReport:
    """What a sweep did: ``executed`` runs now (``ok`` + ``errors``), ``skipped`` from before."""

    results: Path
    parquet: Path | None
    total: int
    skipped: int
    executed: int
    ok: int
    errors: int
    wall_s: float

    @property
    def runs_per_s(self) -> float:
        return self.executed / self.wall_s if self.wall_s > 0 else 0.0


@functools.lru_cache(maxsize=4)
def _model(path: str | None):
    return load_model(path)


def _one_line(exc: BaseException) -> str:
    known = isinstance(exc, ValueError) or type(exc).__name__ == "SimulationError"
    text = str(exc) if known else f"{type(exc).__name__}: {exc}"
    return " ".join(text.split()) or type(exc).__name__


def _test_kill_hook(run_id: str) -> None:
    ids = os.environ.get(TEST_KILL_ENV, "")
    if not ids or run_id not in ids.split(","):
        return
    once = os.environ.get(TEST_KILL_ONCE_ENV)
    if once:
        marker = Path(once) / run_id
        if marker.exists():
            return
        marker.touch()
    os._exit(1)


def outputs(run_summary: dict) -> dict:
    """The table columns of a run summary: peaks, the first injury and the risks.

    ``injuries`` and ``risk`` are read with ``get`` so that summaries without them (before the
    injury module) give an empty ``first_injury`` and no risk columns.
    """
    row = {f"peak_{name}": peak["value"] for name, peak in run_summary["peaks"].items()}
    injuries = run_summary.get("injuries") or []
    first = min(injuries, key=lambda i: i.get("time_s", float("inf")), default=None)
    row["first_injury"] = "" if first is None else (first.get("structure")
                                                    or first.get("criterion") or "")
    row["first_injury_time_s"] = None if first is None else first.get("time_s")
    for name, risk in (run_summary.get("risk") or {}).items():
        if isinstance(risk, dict):
            row.update({f"risk_{name}_{k}": v for k, v in risk.items()})
        else:
            row[f"risk_{name}"] = risk
    return row


def error_row(job: Job, message: str) -> dict:
    """The row of a run that produced no result."""
    return {"run_id": job.run_id, **dict(zip(job.parameters, job.values)),
            "status": "error", "error": message}


def run_point(job: Job) -> dict:
    """Run one point and return its row (never raises for a bad value or an unstable run)."""
    try:
        data = apply_point(job.scenario, job.parameters, job.values)
        result = simulate(_model(job.model), scenario_from_dict(data, label="scenario"))
        row = outputs(summary(result))
    except Exception as exc:  # a failed run is a row of the table; the sweep goes on
        return error_row(job, _one_line(exc))
    _test_kill_hook(job.run_id)
    return {**error_row(job, ""), "status": "ok", **row}


def _pool(workers: int) -> ProcessPoolExecutor:
    # spawn: a worker starts clean, whatever threads the parent runs (Dask, progress bars)
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


def _run_pool(jobs, workers: int, emit) -> None:
    limit = 2 * workers  # enough queued to keep workers busy, few enough to lose little
    suspects: deque[Job] = deque()
    deaths: Counter[str] = Counter()
    inflight: dict = {}
    isolated = False
    pool = _pool(workers)
    try:
        while True:
            if suspects and not inflight:
                job = suspects.popleft()
                inflight[pool.submit(run_point, job)] = job
                isolated = True
            elif not suspects:
                isolated = False
                for job in itertools.islice(jobs, limit - len(inflight)):
                    inflight[pool.submit(run_point, job)] = job
            if not inflight:
                return
            done, _ = wait(inflight, return_when=FIRST_COMPLETED)
            if not any(isinstance(f.exception(), BrokenProcessPool) for f in done):
                for f in done:
                    job = inflight.pop(f)
                    emit(error_row(job, _one_line(f.exception())) if f.exception() else f.result())
                continue
            wait(inflight)  # a broken pool fails all its futures; collect what finished
            lost = []
            for f, job in inflight.items():
                if isinstance(f.exception(), BrokenProcessPool):
                    lost.append(job)
                else:
                    emit(error_row(job, _one_line(f.exception())) if f.exception() else f.result())
            inflight.clear()
            pool.shutdown(wait=True)
            pool = _pool(workers)
            if isolated:  # it ran alone: it is the one that kills its worker
                job = lost[0]
                deaths[job.run_id] += 1
                if deaths[job.run_id] >= RETRIES:
                    emit(error_row(job, f"worker died: its process exited while running it, "
                                        f"{1 + RETRIES} times"))
                else:
                    suspects.appendleft(job)
            else:
                suspects.extend(lost)
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def _connect(scheduler: str):
    try:
        from distributed import Client

        return Client(scheduler, timeout="10s")
    except Exception as exc:  # a bad address or no scheduler: bad input, nothing written
        raise SweepError(f"--scheduler {scheduler}: cannot connect ({_one_line(exc)})") from None


def _run_dask(jobs, client, emit) -> None:
    from distributed import KilledWorker, as_completed

    limit = 2 * max(1, sum(client.nthreads().values()))
    owner, pending = {}, as_completed()

    def submit(job):
        future = client.submit(run_point, job, pure=False)
        owner[future.key] = job
        pending.add(future)

    for job in itertools.islice(jobs, limit):
        submit(job)
    for future in pending:
        job = owner.pop(future.key)
        try:
            emit(future.result())
        except KilledWorker as exc:
            emit(error_row(job, f"worker died: Dask gave up ({_one_line(exc)})"))
        except Exception as exc:  # pickling or scheduler trouble: recorded, the sweep goes on
            emit(error_row(job, _one_line(exc)))
        future.release()
        nxt = next(jobs, None)
        if nxt is not None:
            submit(nxt)


class _Progress:
    """tqdm when installed, else a counter on stderr (at most twice a second)."""

    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled, self.n, self.errors, self.last = total, enabled, 0, 0, 0.0
        try:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="run", disable=not enabled)
        except ImportError:
            self.bar = None

    def update(self, row: dict) -> None:
        self.n += 1
        self.errors += row["status"] != "ok"
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(errors=self.errors, refresh=False)
        elif self.enabled and (time.monotonic() - self.last > 0.5 or self.n == self.total):
            self.last = time.monotonic()
            print(f"\rsweep: {self.n}/{self.total} runs, {self.errors} errors", end="",
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.enabled and self.n:
            print(file=sys.stderr)


def run_sweep(sweep: Plan | str | Path, out_dir: str | Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True) -> SweepReport:
    """Run every point of a sweep not yet in ``out_dir/results.csv``.

    Parameters
    ----------
    sweep : Plan or path
        A plan (:func:`legsim.sweep.design.make_plan`) or a sweep TOML file.
    out_dir : path
        Output folder: ``results.csv`` (and ``results.parquet`` when pyarrow is installed).
    workers : int, optional
        Local worker processes (default: all cores); 0 runs the points one by one in this
        process. Ignored with ``scheduler``.
    scheduler : str, optional
        A Dask distributed scheduler address, ``tcp://host:port``; runs there instead.
    progress : bool
        Show a progress bar on stderr.

    Raises
    ------
    SweepError
        Bad sweep file, worker count or scheduler; raised before anything is written.
    """
    plan = sweep if isinstance(sweep, Plan) else load_sweep(sweep)
    workers = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise SweepError(f"workers: must be a whole number >= 0, not {workers!r}")
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise SweepError(f"--out {out_dir}: is a file, not a folder")
    client = _connect(scheduler) if scheduler else None
    start = time.perf_counter()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        try:
            table = ResultsTable(out_dir / "results.csv", plan.parameters)
        except ValueError as exc:
            raise SweepError(str(exc)) from None
        todo, skipped, queued = 0, 0, set()
        for point in plan:  # count first: the progress bar's total, duplicates run once
            if point.run_id in table.done:
                skipped += 1
            elif point.run_id not in queued:
                queued.add(point.run_id)
                todo += 1
        queued.clear()

        def fresh():
            for point in plan:
                if point.run_id not in table.done and point.run_id not in queued:
                    queued.add(point.run_id)
                    yield Job(point.run_id, plan.parameters, point.values, plan.scenario,
                              plan.model)

        bar, counts = _Progress(todo, progress), Counter()

        def emit(row):
            table.append(row)
            counts[row["status"]] += 1
            bar.update(row)

        try:
            if client is not None:
                _run_dask(fresh(), client, emit)
            elif workers == 0:
                for job in fresh():
                    emit(run_point(job))
            else:
                _run_pool(fresh(), workers, emit)
        finally:
            bar.close()
            table.close()
    finally:
        if client is not None:
            client.close()
    wall = time.perf_counter() - start
    return SweepReport(results=table.path, parquet=write_parquet(table.path), total=len(plan),
                       skipped=skipped, executed=counts["ok"] + counts["error"], ok=counts["ok"],
                       errors=counts["error"], wall_s=wall)
