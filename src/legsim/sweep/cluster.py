"""Running a sweep's points on a Dask distributed cluster (``--scheduler tcp://HOST:PORT``).

The scheduler reruns a run whose worker died on another worker, up to
``distributed.scheduler.allowed-failures`` times; after that the run is recorded as ``worker
died`` and the sweep goes on. ``distributed`` is imported only here, so the local pool and the
rest of legsim never pay for it.
"""

from __future__ import annotations

import itertools

from legsim.sweep.design import SweepError
from legsim.sweep.worker import error_row, one_line, run_point


def connect(scheduler: str):
    """A Dask client for ``tcp://host:port``; SweepError when it cannot be reached."""
    try:
        from distributed import Client

        return Client(scheduler, timeout="10s")
    except Exception as exc:  # noqa: BLE001 - any failure to connect is bad input
        raise SweepError(f"--scheduler {scheduler}: cannot connect ({one_line(exc)})") from None


def run_on_cluster(jobs, client, emit) -> None:
    """Submit ``jobs`` (an iterator) to ``client``, ``emit`` each row as it completes."""
    from distributed import KilledWorker, as_completed

    # one run per worker thread and no more: a worker that dies then holds only its own run,
    # so Dask does not count the deaths against innocent runs queued beside it
    limit = max(1, sum(client.nthreads().values()))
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
            emit(error_row(job, f"worker died: Dask gave up ({one_line(exc)})"))
        except Exception as exc:  # noqa: BLE001 - pickling or scheduler trouble: recorded
            emit(error_row(job, one_line(exc)))
        future.release()
        nxt = next(jobs, None)
        if nxt is not None:
            submit(nxt)


