"""Running a sweep: every point of a plan, on a process pool or a Dask cluster, into one table.

Each point runs in a worker (:func:`legsim.sweep.worker.run_point`), which returns one flat
row; the parent appends rows to ``DIR/results.csv`` (:mod:`legsim.sweep.table`) as they
complete, so memory stays flat with the number of runs. On the local pool a worker takes up to
``CHAIN`` consecutive points at once, so that a study's neighbouring points can reuse each
other's runs there; a design of up to ``LANE_RUNS`` runs is cut into one lane of consecutive
points per worker (:class:`Lanes`), so that a worker's next chain continues its last one.

Failure handling:

* a run that fails (a value the schema rejects, an unstable simulation) is a row with
  ``status = error`` (``unstable`` for a run that went unstable) and the one-line message; the
  sweep goes on;
* a worker process that dies loses nothing. On the local pool, the runs that were in the broken
  pool are run again one at a time, so the one that kills its worker is known; it is retried
  until it has died ``RETRIES`` times on its own, then recorded as ``worker died``. A chain the
  broken pool refused before it started (the worker died after the parent last looked) goes to
  the new pool as it was. On Dask, the
  scheduler reruns the run on another worker (``distributed.scheduler.allowed-failures`` times)
  before it is recorded as ``worker died``;
* a rerun into the same folder skips every run id whose row in ``results.csv`` is ``ok``
  (resume); failed rows, and those whose worker died, are run again (by default: a failure may
  be a worker lost to its node, and a deterministic one costs one run to confirm);
* the output folder is claimed (:func:`legsim.io.folder.claim_folder`: new, empty, or
  legsim's) and locked while the sweep runs, so a second sweep into it is refused;
* local workers are forks of one fork server per process, which imports legsim and loads the
  kernels once (:mod:`legsim.sweep.warm_server`; spawned workers where the platform has no
  fork server), so only a process's first pool pays that start-up;
* worker processes exit when the sweep's process dies, however it dies (the kernel's parent
  death signal on the server and on each worker, and a watchdog in each worker); Ctrl-C or
  SIGTERM stops the workers and raises :class:`SweepInterrupted`, every row the parent has
  received kept (the chains still in the workers are run again on resume);
* when every run is done the rows are put in design order.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import Counter, deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from itertools import islice
from pathlib import Path
from typing import Self

from legsim.io.folder import OutputError, check_output_folder, claimed
from legsim.sweep.design import Plan, SweepError, load_sweep
from legsim.sweep.progress import Progress
from legsim.sweep.table import ResultsTable, write_parquet
from legsim.sweep.worker import Job, error_row, one_line, run_point, run_points, warm

#: isolated deaths after which a run is recorded as "worker died" (it has then run 1 + RETRIES
#: times: once in the pool that broke, RETRIES times alone)
RETRIES = 2
_PR_SET_PDEATHSIG = 1  # linux/prctl.h
#: the most runs one sweep may hold (its table and the set of finished ids stay in memory)
MAX_RUNS = 1_000_000
#: the most consecutive points sent to one worker at once: a study's neighbouring points reuse
#: each other's runs there (:mod:`legsim.sweep.worker`; a Morris trajectory changes one value
#: at a time); an interrupted sweep loses the rows of the chains in flight
CHAIN = 8
#: designs of at most this many runs to send go out in lanes (:class:`Lanes`: every point held)
LANE_RUNS = 100_000


class SweepInterrupted(Exception):
    """Ctrl-C or SIGTERM during a sweep: ``kept`` finished rows are in ``results``."""

    def __init__(self, results: Path, kept: int):
        super().__init__(f"interrupted; {kept} runs kept in {results}")
        self.results, self.kept = results, kept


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


#: the module the fork server imports first (:mod:`legsim.sweep.warm_server`: it warms it)
WARM_SERVER = "legsim.sweep.warm_server"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: it exists
        return True
    return True


def _watch_parent(sweep: int, parent: int) -> None:
    """In a worker: exit as soon as the sweep's process or this worker's parent (the fork
    server, or the sweep itself for a spawned worker) is gone, instead of waiting forever for
    work that will not come."""
    while True:
        time.sleep(0.5)
        if os.getppid() != parent or not _alive(sweep):
            os._exit(1)


def _worker_start(sweep: int, environment: dict, folder: str) -> None:
    # Ctrl-C reaches the whole process group: the parent alone decides what stops
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):  # the kernel kills the worker with its parent, even
        try:                              # inside a compiled step loop holding the GIL
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass
    # a fork of a server started earlier: the sweep's environment and folder as they are now,
    # as a spawned worker would have them
    if dict(os.environ) != environment:
        os.environ.clear()
        os.environ.update(environment)
    if os.getcwd() != folder:
        os.chdir(folder)
    threading.Thread(target=_watch_parent, args=(sweep, os.getppid()), daemon=True).start()


def forked_warm() -> bool:
    """Whether this process is a fork of the warm server (or the server itself)."""
    return getattr(sys.modules.get(WARM_SERVER), "WARMED", False)


def _worker_start_warm(sweep: int, environment: dict, folder: str) -> None:
    _worker_start(sweep, environment, folder)
    if not forked_warm():  # spawned, or forked from a fork server that is not ours
        warm()  # imports, the model, the compiled kernels: before the first point arrives


def _context():
    """Forks of a warm fork server (:mod:`legsim.sweep.warm_server`) where the platform has
    them, else spawned workers: either way a worker starts clean, whatever threads the parent
    runs (Dask, progress bars)."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([WARM_SERVER])  # read when the server starts, once
    return context


def _start_server(context) -> None:
    """Start the fork server now, if it is not running: it warms while the caller goes on."""
    if context.get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


def _pool(workers: int, context) -> ProcessPoolExecutor:
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                               initializer=_worker_start_warm,
                               initargs=(os.getpid(), dict(os.environ), os.getcwd()))
    for _ in range(workers):  # every worker starts (and warms) now, not at its first point
        pool.submit(os.getpid)
    return pool


class Workers:
    """Local worker processes for one study, started (and warmed) when this is made.

    Where the platform has it (Linux, macOS) the workers are forks of one fork server per
    process, which imports legsim and loads the compiled kernels once, when the first pool of
    the process is made (about 2-3 s on the benchmark machine), while the study prepares its
    design; the workers themselves are forked when the study first asks for them
    (:attr:`executor`), warm, in milliseconds, and so are those of every later pool of the
    process. Elsewhere each worker is spawned and warms itself. Several sweeps may share one
    pool (``run_sweep(..., pool=workers)``). A pool broken by a dying worker is replaced by
    :meth:`restart`; :meth:`stop` ends the workers at once (an interrupted study), :meth:`close`
    when they are idle.
    """

    def __init__(self, count: int):
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise SweepError(f"workers: must be a whole number >= 1, not {count!r}")
        self.count = count
        self._context = _context()
        self._executor: ProcessPoolExecutor | None = None
        _start_server(self._context)
        if self._context.get_start_method() != "forkserver":
            self._executor = _pool(count, self._context)  # spawned: they warm from now on

    @property
    def executor(self) -> ProcessPoolExecutor:
        """The pool (its workers forked from the warm server at the first use)."""
        if self._executor is None:
            self._executor = _pool(self.count, self._context)
        return self._executor

    def restart(self) -> ProcessPoolExecutor:
        """A new pool of as many (warm) workers, after this one broke."""
        if self._executor is not None:
            self._executor.shutdown(wait=True)
        self._executor = _pool(self.count, self._context)
        return self._executor

    def stop(self) -> None:
        """End the workers now, whatever they run."""
        if self._executor is not None:
            _stop(self._executor)

    def close(self) -> None:
        """Let idle workers exit."""
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is None:
            self.close()
        else:
            self.stop()


def _stop(pool: ProcessPoolExecutor) -> None:
    """End the workers now (an interrupted sweep does not wait for their runs)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(5)
    # then let the pool's manager thread see its workers gone and end, while its pipes are
    # still open (left to the interpreter's exit, it may fail on closed descriptors)
    with contextlib.suppress(OSError):
        pool.shutdown(wait=True, cancel_futures=True)


def chain_length(left: int, workers: int) -> int:
    """Consecutive points one worker takes at once when ``left`` are still to be sent: up to
    ``CHAIN``, fewer near the end so that the workers finish together."""
    return max(1, min(CHAIN, left // (2 * workers)))


def _emit_chain(chain: list[Job], future, emit) -> None:
    if future.exception():
        for job in chain:
            emit(error_row(job, one_line(future.exception())))
    else:
        for row in future.result():
            emit(row)


class Lanes:
    """The points still to send, in one contiguous lane of the design per worker.

    A lane's chains go out one at a time, the next when the last comes back, so the worker that
    ran a chain is the one idle for the lane's next: a chain's first point then meets its
    predecessor in that worker and may reuse it (:mod:`legsim.sweep.worker`); with one queue
    the next chain went to whichever worker came free. A lane that runs dry takes the back half
    of the longest other lane, so the workers finish together. (A race may swap two lanes'
    workers when both come free at once: a reuse missed, never a wrong row.)
    """

    def __init__(self, jobs, count: int):
        jobs = list(jobs)
        size, extra = divmod(len(jobs), count)
        self.lanes, start = [], 0
        for lane in range(count):
            end = start + size + (lane < extra)
            self.lanes.append(deque(jobs[start:end]))
            start = end

    def take(self, lane: int) -> list[Job]:
        """The next chain of ``lane``: up to ``CHAIN`` points, at most half of what the lane
        still holds (rows keep coming near its end), empty when nothing is left."""
        pending = self.lanes[lane]
        if not pending:
            donor = max(self.lanes, key=len)
            if len(donor) > 1:
                back = [donor.pop() for _ in range(len(donor) // 2)]
                pending.extend(reversed(back))
        count = min(CHAIN, max(1, len(pending) // 2)) if pending else 0
        return [pending.popleft() for _ in range(count)]


def _run_pool(jobs, workers: Workers, emit, left: int) -> None:
    # lanes hold every point to send (Job objects): a longer design goes through one queue
    lanes = Lanes(jobs, workers.count) if left <= LANE_RUNS else None
    limit = workers.count if lanes else 2 * workers.count  # enough queued to keep workers busy
    suspects: deque[Job] = deque()
    deaths: Counter[str] = Counter()
    inflight: dict = {}  # future -> (the chain of jobs it runs, its lane or None)
    unsent: deque = deque()  # (chain, lane) a broken pool refused: sent first, once it is new
    idle = deque(range(workers.count))  # lanes with no chain in flight
    isolated = False
    pool = workers.executor
    finished = False

    def next_chain():
        nonlocal left
        if unsent:
            return unsent.popleft()
        if lanes is None:
            chain = list(islice(jobs, chain_length(left, workers.count)))
            left -= len(chain)
            return chain, None
        while idle:
            lane = idle.popleft()
            chain = lanes.take(lane)
            if chain:
                return chain, lane
        return [], None

    def send(chain, lane) -> bool:
        """Submit a chain; False when the pool refuses it (a worker died after the last wait:
        the chain has not started, and the pool is mended below)."""
        try:
            inflight[pool.submit(run_points, chain)] = (chain, lane)
        except BrokenProcessPool:
            return False
        return True

    try:
        while True:
            refused = False
            if suspects and not inflight:
                job = suspects.popleft()
                isolated = send([job], None)
                if not isolated:
                    suspects.appendleft(job)
                    refused = True
            elif not suspects:
                isolated = False
                while len(inflight) < limit:
                    chain, lane = next_chain()
                    if not chain:
                        break
                    if not send(chain, lane):
                        unsent.appendleft((chain, lane))
                        refused = True
                        break
            if not refused:
                if not inflight:
                    finished = True
                    return
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                if not any(isinstance(f.exception(), BrokenProcessPool) for f in done):
                    for f in done:
                        chain, lane = inflight.pop(f)
                        _emit_chain(chain, f, emit)
                        if lane is not None:
                            idle.append(lane)
                    continue
            wait(inflight)  # a broken pool fails all its futures; collect what finished
            lost = []
            for f, (chain, lane) in inflight.items():
                if lane is not None:
                    idle.append(lane)
                if isinstance(f.exception(), BrokenProcessPool):
                    lost.extend(chain)  # each run alone from now on, to find the one that kills
                else:
                    _emit_chain(chain, f, emit)
            inflight.clear()
            pool = workers.restart()
            if isolated and lost:  # it ran alone: it is the one that kills its worker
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
        if not finished:
            workers.stop()


def run_sweep(sweep: Plan | str | Path, out_dir: str | Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True,
              pool: Workers | None = None) -> SweepReport:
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
    pool : Workers, optional
        Local workers already started (and warm), e.g. shared by the sweeps of one study;
        ``workers`` is then ignored and the pool is left running. Without it, the local
        workers start here, before the sweep file is read, and warm while it is.

    Raises
    ------
    SweepError
        Bad sweep file, worker count or scheduler; raised before anything is written.
    """
    workers = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise SweepError(f"workers: must be a whole number >= 0, not {workers!r}")
    if pool is not None or scheduler or workers == 0:
        return _run_sweep(sweep, out_dir, workers, scheduler, progress, pool)
    with Workers(workers) as started:  # they warm while the plan, folder and table are read
        return _run_sweep(sweep, out_dir, workers, scheduler, progress, started)


def _run_sweep(sweep, out_dir, workers, scheduler, progress, pool) -> SweepReport:
    plan = sweep if isinstance(sweep, Plan) else load_sweep(sweep)
    if len(plan) > MAX_RUNS:
        raise SweepError(f"{plan.label}: {len(plan)} runs, more than the {MAX_RUNS} one sweep "
                         f"may hold; split it into several sweeps")
    try:
        check_output_folder(out_dir)  # before connecting or writing anything
    except OutputError as exc:
        raise SweepError(str(exc)) from None
    # the model's content travels with each run: workers need not share the file system
    model_text = plan.model_text
    model_label = "model" if plan.model is None else Path(plan.model).name
    client = None
    if scheduler:  # connect before writing anything: an unreachable scheduler is bad input
        from legsim.sweep.cluster import connect

        client = connect(scheduler)
    start = time.perf_counter()
    try:
        with claimed(out_dir, ("results.csv", "results.parquet")) as out_dir:
            report = _run_locked(plan, out_dir, pool, client, progress, model_text,
                                 model_label, start)
    except OutputError as exc:
        raise SweepError(str(exc)) from None
    finally:
        if client is not None:
            client.close()
    return report


def _run_locked(plan, out_dir, pool, client, progress, model_text, model_label, start):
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
                          model_text, model_label)

    bar, counts = Progress(todo, progress), Counter()

    def emit(row):
        table.append(row)
        counts[row["status"]] += 1
        bar.update(row)

    try:
        if client is not None:
            from legsim.sweep.cluster import run_on_cluster

            run_on_cluster(fresh(), client, emit)
        elif pool is None:
            for job in fresh():
                emit(run_point(job))
        else:
            _run_pool(fresh(), pool, emit, todo)
        order = {}
        for point in plan:
            order.setdefault(point.run_id, len(order))
        table.reorder(lambda run_id: order.get(run_id, len(order)))
    except KeyboardInterrupt:
        raise SweepInterrupted(table.path, len(table.done)) from None
    finally:
        bar.close()
        table.close()
    wall = time.perf_counter() - start
    return SweepReport(results=table.path, parquet=write_parquet(table.path), total=len(plan),
                       skipped=skipped,
                       executed=counts["ok"] + counts["error"] + counts["unstable"],
                       ok=counts["ok"],
                       errors=counts["error"] + counts["unstable"], wall_s=wall)
