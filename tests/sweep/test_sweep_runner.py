"""Running sweeps: the same rows on every executor, resume, failed runs, killed workers."""

from __future__ import annotations

import csv
import multiprocessing
import os
from concurrent.futures import ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool

import pytest

from legsim import cli
from legsim.sweep import runner, worker
from legsim.sweep.design import load_sweep
from legsim.sweep.runner import run_sweep
from legsim.sweep.table import ResultsTable
from legsim.sweep.worker import Job, run_point

LHS_20 = """
    design = "lhs"
    samples = 20
    seed = 3
    [parameters]
    "knee.initial_flexion_deg" = {min = 30.0, max = 90.0}
    model_overrides."joints.knee.restraints.slide.damping" = {min = 250.0, max = 750.0}
    """


def rows(path):
    with open(path, newline="") as fh:
        return {row["run_id"]: row for row in csv.DictReader(fh)}


@pytest.fixture(scope="module")
def reference(tmp_path_factory, short_base):
    """The 20-run sweep run one by one in this process: (sweep file, rows by run id)."""
    folder = tmp_path_factory.mktemp("reference")
    sweep = folder / "sweep.toml"
    sweep.write_text(f'base = "{short_base}"\n' + LHS_20)
    report = run_sweep(sweep, folder / "out", workers=0, progress=False)
    assert (report.executed, report.ok, report.errors) == (20, 20, 0)
    return sweep, rows(report.results)


def test_reference_rows_hold_inputs_peaks_and_injuries(reference):
    sweep, table = reference
    assert set(table) == {p.run_id for p in load_sweep(sweep)}
    row = next(iter(table.values()))
    assert 30.0 <= float(row["knee.initial_flexion_deg"]) <= 90.0
    assert row["status"] == "ok" and row["error"] == ""
    # the hanging foot's weight: the tibia in tension (the fibula no longer pulls on it)
    assert float(row["peak_tibia_compression_N"]) < 0.0
    assert row["first_injury"] == ""  # no injury module output yet: an empty column
    # the trust signals: without a footplate the residual is against the largest energy term
    # (never NaN), reported but not judged
    assert 0.0 <= float(row["energy_error"]) < 1.0 and row["reliable"] == "True"
    # a knee more flexed or less damped changes the peaks: the points really differ
    assert len({r["peak_tibia_compression_N"] for r in table.values()}) == 20


@pytest.mark.slow  # 21 s in a full run on the shared 2-core machine
def test_process_pool_gives_identical_rows(reference, tmp_path):
    sweep, expected = reference
    report = run_sweep(sweep, tmp_path / "pool", workers=2, progress=False)
    assert report.executed == 20
    assert rows(report.results) == expected  # every cell, as text: bit-identical floats


@pytest.mark.slow  # 12 s in a full run on the shared 2-core machine
def test_dask_cluster_gives_identical_rows(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    sweep, expected = reference
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        report = run_sweep(sweep, tmp_path / "dask", scheduler=cluster.scheduler_address,
                           progress=False)
    assert report.executed == 20
    assert rows(report.results) == expected


@pytest.mark.slow  # 12 s in a full run on the shared 2-core machine
def test_dask_jobs_carry_neither_scenario_nor_model(reference, tmp_path, monkeypatch):
    """On Dask the sweep's scenario and model go to the cluster once (one task the runs take
    as input), not with every run; the rows are the same."""
    distributed = pytest.importorskip("distributed")
    sweep, expected = reference
    sent = []
    submit = distributed.Client.submit

    def spy_submit(self, func, *args, **kwargs):
        sent.append((func.__name__, args))
        return submit(self, func, *args, **kwargs)

    monkeypatch.setattr(distributed.Client, "submit", spy_submit)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        report = run_sweep(sweep, tmp_path / "dask", scheduler=cluster.scheduler_address,
                           progress=False)
    assert report.executed == 20 and rows(report.results) == expected
    shared = [args for name, args in sent if name == "_inputs"]
    runs = [args[0] for name, args in sent if name != "_inputs"]
    assert len(shared) == 1 and shared[0][0] == load_sweep(sweep).scenario
    assert len(runs) == 20 and all(job.scenario == {} and job.model is None for job in runs)


def test_rerun_recomputes_only_the_deleted_rows(reference, tmp_path, monkeypatch):
    sweep, expected = reference
    from legsim.io.folder import write_marker

    out = tmp_path / "resume"
    out.mkdir()
    write_marker(out, ["results.csv"])  # legsim's folder, its table cut by hand
    kept = sorted(expected)[::2]
    with open(out / "results.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(next(iter(expected.values()))))
        writer.writeheader()
        writer.writerows(expected[i] for i in kept)
    calls = []
    simulate = worker.simulate_on
    monkeypatch.setattr(worker, "simulate_on",
                        lambda *a, **k: calls.append(1) or simulate(*a, **k))
    report = run_sweep(sweep, out, workers=0, progress=False)
    assert (len(calls), report.executed, report.skipped) == (10, 10, 10)
    assert rows(out / "results.csv") == expected
    again = run_sweep(sweep, out, workers=0, progress=False)
    assert (len(calls), again.executed, again.skipped) == (10, 0, 20)


def test_points_differing_in_duration_share_one_positioning(sweep_file, tmp_path,
                                                           monkeypatch):
    """A worker reuses a positioned leg for points that differ only in pulse or duration; the
    rows are bit for bit those of a fresh positioning per point."""
    sweep = sweep_file("""
        design = "grid"
        [parameters]
        "knee.initial_flexion_deg" = [40.0, 60.0]
        duration_ms = [11.0, 12.0]
        """)
    prepared = []
    prepare = worker.prepare
    monkeypatch.setattr(worker, "prepare", lambda *a: prepared.append(1) or prepare(*a))
    monkeypatch.setattr(worker, "_positioned", [])
    shared = rows(run_sweep(sweep, tmp_path / "shared", workers=0, progress=False).results)
    assert len(prepared) == 2  # one per knee angle
    monkeypatch.setattr(worker, "POSITIONINGS_KEPT", 0)
    monkeypatch.setattr(worker, "_positioned", [])
    fresh = rows(run_sweep(sweep, tmp_path / "fresh", workers=0, progress=False).results)
    assert len(prepared) == 2 + 4
    assert shared == fresh


def test_invalid_points_are_recorded_and_the_rest_finish(sweep_file, tmp_path):
    sweep = sweep_file("""
        design = "grid"
        [parameters]
        "knee.initial_flexion_deg" = [40.0, nan, 200.0]
        model_overrides."joints.knee.restraints.slide.damping" = [500.0, -1.0]
        """)
    report = run_sweep(sweep, tmp_path / "out", workers=0, progress=False)
    table = rows(report.results)
    assert (report.executed, report.ok, report.errors) == (6, 1, 5)
    by_values = {(r["knee.initial_flexion_deg"], r[
        "model_overrides.joints.knee.restraints.slide.damping"]): r for r in table.values()}
    good = by_values[("40.0", "500.0")]
    assert good["status"] == "ok" and float(good["peak_tibia_compression_N"]) < 0.0
    assert "knee.initial_flexion_deg: Input should be a finite number" in \
        by_values[("nan", "500.0")]["error"]
    assert "knee.initial_flexion_deg: Input should be less than or equal to 150" in \
        by_values[("200.0", "500.0")]["error"]
    negative = by_values[("40.0", "-1.0")]
    assert negative["status"] == "error" and negative["peak_tibia_compression_N"] == ""
    assert "model_overrides: joints.knee.restraints.slide.damping: " in negative["error"]


@pytest.mark.slow  # 42 s in a full run on the shared 2-core machine
def test_a_killed_worker_loses_nothing(reference, tmp_path, monkeypatch):
    """One run kills its worker once (retried: the same row), one every time (marked)."""
    sweep, expected = reference
    dies_once, dies_always = sorted(expected)[3], sorted(expected)[11]
    monkeypatch.setenv(worker.TEST_KILL_ENV, f"{dies_once}:once,{dies_always}")
    monkeypatch.setenv(worker.TEST_KILL_ONCE_ENV, str(tmp_path))
    report = run_sweep(sweep, tmp_path / "killed", workers=2, progress=False)
    table = rows(report.results)
    assert (tmp_path / dies_once).exists()  # it did kill its worker
    assert (report.executed, report.ok, report.errors) == (20, 19, 1)
    assert table[dies_always]["status"] == "error"
    assert table[dies_always]["error"] == (
        f"worker died: its process exited while running it, {1 + runner.RETRIES} times")
    expected = {k: v for k, v in expected.items() if k != dies_always}
    del table[dies_always]
    assert table == expected  # the run retried after its worker died included


class _Refusing:
    """A thread pool that takes ``good`` chains, then refuses every one as a process pool does
    once a worker has died (``BrokenProcessPool`` at submission)."""

    def __init__(self, good: int):
        self.inner, self.good = ThreadPoolExecutor(2), good

    def submit(self, fn, *args):
        if self.good == 0:
            raise BrokenProcessPool("A child process terminated abruptly")
        self.good -= 1
        return self.inner.submit(fn, *args)

    def shutdown(self, wait=True, cancel_futures=False):
        self.inner.shutdown(wait=wait, cancel_futures=cancel_futures)


class _Workers:
    """``runner.Workers`` over refusing pools: the first takes 3 chains, every later one all."""

    count = 2

    def __init__(self):
        self.pools = [_Refusing(3)]

    @property
    def executor(self):
        return self.pools[-1]

    def restart(self):
        self.pools[-1].shutdown()
        self.pools.append(_Refusing(10 ** 6))
        return self.pools[-1]

    def stop(self):
        self.pools[-1].shutdown(cancel_futures=True)


def test_a_pool_broken_between_two_submissions_sends_the_refused_chain_again(monkeypatch):
    """A worker that dies after the parent's last wait leaves a pool that refuses the next
    chain (it never started): the chains in flight are collected, the pool replaced, the refused
    chain sent to the new one, and every run comes back exactly once."""
    monkeypatch.setattr(runner, "run_points",
                        lambda jobs: [{"run_id": job.run_id, "status": "ok"} for job in jobs])
    jobs = [Job(f"r{i:02d}", ("a",), (float(i),), {}, None) for i in range(40)]
    workers, rows = _Workers(), []
    runner._run_pool(iter(jobs), workers, rows.append, len(jobs))
    assert sorted(row["run_id"] for row in rows) == [job.run_id for job in jobs]
    assert len(workers.pools) == 2  # one pool broke, one replaced it


def test_results_table_widens_and_drops_a_half_written_line(tmp_path):
    path = tmp_path / "results.csv"
    table = ResultsTable(path, ["a"])
    table.append({"run_id": "r1", "a": 1.0, "status": "error", "error": "bad, really"})
    table.append({"run_id": "r2", "a": 0.1 + 0.2, "status": "ok", "error": "",
                  "peak_x_N": 3.5, "first_injury": "", "risk_ais2": 0.25})
    table.close()
    written = rows(path)
    assert list(written["r1"]) == ["run_id", "a", "status", "error", "peak_x_N",
                                   "first_injury", "risk_ais2"]
    assert written["r1"]["error"] == "bad, really" and written["r1"]["peak_x_N"] == ""
    with open(path, "a") as fh:
        fh.write("r3,2.0,ok,,4.")  # a sweep killed while writing its last row
    again = ResultsTable(path, ["a"])
    assert again.done == {"r2"} and again.retried == {"r1"}  # the failed run runs again
    again.close()
    written = rows(path)
    assert list(written) == ["r2"]
    assert float(written["r2"]["a"]) == 0.1 + 0.2  # repr: the float comes back bit for bit


def test_parquet_beside_the_csv_when_pyarrow_is_installed(reference, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    sweep, expected = reference
    report = run_sweep(sweep, tmp_path / "pq", workers=0, progress=False)
    table = pq.read_table(report.parquet).to_pydict()
    assert sorted(table["run_id"]) == sorted(expected)
    first = min(expected)
    assert table["peak_tibia_compression_N"][table["run_id"].index(first)] == float(
        expected[first]["peak_tibia_compression_N"])


def test_run_point_records_an_unknown_model_path_as_its_error(short_base):
    from legsim.model.loader import read_toml

    job = Job("x1", ("model_overrides.joints.knee.nothing",), (1.0,), read_toml(short_base),
              None)
    row = run_point(job)
    assert row["status"] == "error" and "joints.knee.nothing" in row["error"]


def test_cli_sweep_bad_input_is_one_line_exit_2_nothing_written(sweep_file, tmp_path, capsys):
    bad = sweep_file('design = "grid"\n[parameters]\n"knee.initial_flexon_deg" = [1.0]\n')
    out = tmp_path / "never"
    assert cli.main(["sweep", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "knee.initial_flexon_deg" in err
    good = sweep_file('design = "grid"\n[parameters]\n"knee.initial_flexion_deg" = [1.0]\n',
                      name="good.toml")
    assert cli.main(["sweep", str(good), "--out", str(out), "--workers", "-2"]) == 2
    assert not out.exists()
    assert cli.main(["sweep", str(good), "--out", str(out), "--workers", "0"]) == 0
    assert "1 runs (0 already done): 1 ok" in capsys.readouterr().out


@pytest.mark.slow  # 31 s in a full run on the shared 2-core machine
def test_a_killed_dask_worker_loses_nothing(reference, tmp_path, monkeypatch):
    """On Dask a run whose worker died is run again; one that always kills its worker is
    marked. Worker processes (processes=True) read the hook's variables when they start.
    allowed-failures 0: the scheduler gives up at the first death, so legsim's own resubmission
    is what retries; worker-saturation 1.0: no run waits on a worker that may die."""
    distributed = pytest.importorskip("distributed")
    import dask

    from legsim.sweep.cluster import RESUBMITS

    sweep, expected = reference
    dies_once, dies_always = sorted(expected)[5], sorted(expected)[17]
    monkeypatch.setenv(worker.TEST_KILL_ENV, f"{dies_once}:once,{dies_always}")
    monkeypatch.setenv(worker.TEST_KILL_ONCE_ENV, str(tmp_path))
    settings = {"distributed.scheduler.allowed-failures": 0,
                "distributed.scheduler.worker-saturation": 1.0}
    with dask.config.set(settings), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=None) as cluster:
        report = run_sweep(sweep, tmp_path / "dask", scheduler=cluster.scheduler_address,
                           progress=False)
    table = rows(report.results)
    assert (tmp_path / dies_once).exists()
    assert (report.executed, report.ok, report.errors) == (20, 19, 1)
    assert table.pop(dies_always)["error"].startswith(
        f"worker died: Dask gave up {1 + RESUBMITS} times")
    assert table == {k: v for k, v in expected.items() if k != dies_always}


@pytest.mark.skipif("forkserver" not in multiprocessing.get_all_start_methods(),
                    reason="no fork server on this platform: workers are spawned")
def test_later_pools_fork_warm_workers_that_see_the_callers_environment(tmp_path, monkeypatch):
    """Every pool's workers are forks of one warm server (not spawned and warmed again), and a
    worker sees the environment and folder of the pool's caller as they are when the pool
    starts, as a spawned worker would: a variable set, or a folder entered, after the server
    started still reaches it."""
    with runner.Workers(1) as first:
        server = first.executor.submit(os.getppid).result()
    monkeypatch.setenv("LEGSIM_TEST_POOL_VARIABLE", "after the server started")
    monkeypatch.chdir(tmp_path)
    with runner.Workers(1) as second:
        pool = second.executor
        assert pool.submit(os.getppid).result() == server != os.getpid()
        assert pool.submit(runner.forked_warm).result()
        assert pool.submit(os.getenv, "LEGSIM_TEST_POOL_VARIABLE").result() == \
            "after the server started"
        assert pool.submit(os.getcwd).result() == str(tmp_path)
    assert not runner.forked_warm()  # the caller itself never warmed for its workers
