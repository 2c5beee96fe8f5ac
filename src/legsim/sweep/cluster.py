"""Running a sweep's points on a Dask distributed cluster (``--scheduler tcp://HOST:PORT``).

A run whose worker dies is rerun by the scheduler on another worker, up to
``distributed.scheduler.allowed-failures`` times; when the scheduler gives up (KilledWorker) the
run is submitted once more (:data:`RESUBMITS`), since Dask also counts a death against runs that
merely waited on that worker; after that it is recorded as ``worker died`` and the sweep goes
on. At most one run per worker thread is in flight, and with
``distributed.scheduler.worker-saturation = 1.0`` on the scheduler no run waits on a worker
at all, so a killed worker then takes only its own run with it.

``distributed`` is imported only here: the local pool and the rest of legsim never pay for it.
"""

from __future__ import annotations

import itertools
from collections import Counter

from legsim.sweep.design import SweepError
from legsim.sweep.worker import error_row, one_line, run_point

#: submissions of a run after Dask gave up on it (KilledWorker) before it is marked
RESUBMITS = 1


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

    # one run per worker thread and no more: a worker that dies holds only its own run (and
    # with worker-saturation 1.0 nothing else), so Dask counts the death against that run only
    limit = max(1, sum(client.nthreads().values()))
    owner, tries, pending = {}, Counter(), as_completed()

    def submit(job):
        future = client.submit(run_point, job, pure=False)
        owner[future.key] = job
        tries[job.run_id] += 1
        pending.add(future)

    for job in itertools.islice(jobs, limit):
        submit(job)
    for future in pending:
        job = owner.pop(future.key)
        try:
            emit(future.result())
            del tries[job.run_id]
        except KilledWorker as exc:
            if tries[job.run_id] <= RESUBMITS:
                submit(job)
                continue
            emit(error_row(job, f"worker died: Dask gave up {tries.pop(job.run_id)} times "
                                f"({one_line(exc)})"))
        except Exception as exc:  # noqa: BLE001 - pickling or scheduler trouble: recorded
            tries.pop(job.run_id, None)
            emit(error_row(job, one_line(exc)))
        finally:
            future.release()
        nxt = next(jobs, None)
        if nxt is not None:
            submit(nxt)
