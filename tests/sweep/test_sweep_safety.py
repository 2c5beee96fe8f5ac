"""A sweep never loses a row nor touches a file it did not write (issue 11): foreign folders,
two sweeps into one folder, killed and interrupted sweeps and their workers, failed runs on
resume, design order, exit statuses, bounds on counts, custom models away from their file."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from legsim import cli
from legsim.io import folder as output
from legsim.sweep.design import load_sweep
from legsim.sweep.runner import run_sweep
from tests.test_output_safety import listing

GRID = """
    design = "grid"
    [parameters]
    "knee.initial_flexion_deg" = [30.0, 40.0, 50.0, 60.0, 70.0, 80.0]
    """


def one_line(capsys, *words):
    err = capsys.readouterr().err.strip()
    assert err.startswith("legsim: ") and "\n" not in err and "Traceback" not in err, err
    for w in words:
        assert w in err, err
    return err


# --- 4. a folder of someone else's files is refused untouched -------------------------------

@pytest.mark.parametrize("content", [
    "a,b\n1,2\n3,4",                        # no run_id, no trailing newline: was cut
    "run_id,status\nmine1,ok\nmine2,ok",    # a CSV with a run_id column: rows were mixed in
])
def test_a_foreign_results_csv_is_refused_untouched(tmp_path, capsys, sweep_file, content):
    sweep = sweep_file(GRID)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "results.csv").write_text(content)
    before = listing(tmp_path)
    assert cli.main(["sweep", str(sweep), "--out", str(mine), "--workers", "0"]) == 2
    one_line(capsys, str(mine), ".legsim-output")
    assert listing(tmp_path) == before


def test_a_users_sensitivity_csv_is_not_overwritten(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "sensitivity.csv").write_text("my ranking\n")
    before = listing(tmp_path)
    assert cli.main(["sensitivity", "free-swing", "--out", str(mine), "--samples", "1",
                     "--only", "ligaments.atfl.*", "--workers", "0"]) == 2
    one_line(capsys, str(mine))
    assert listing(tmp_path) == before


def test_a_users_file_in_a_sweep_folder_is_kept_and_a_clash_refused(tmp_path, sweep_file,
                                                                   capsys):
    sweep = sweep_file(GRID)
    out = tmp_path / "out"
    assert cli.main(["sweep", str(sweep), "--out", str(out), "--workers", "0"]) == 0
    (out / "notes.txt").write_text("mine")
    assert cli.main(["sweep", str(sweep), "--out", str(out), "--workers", "0"]) == 0
    assert (out / "notes.txt").read_text() == "mine"
    capsys.readouterr()
    study = tmp_path / "study"
    study.mkdir()
    output.write_marker(study, ["runs"])  # legsim's, but sensitivity.csv is now the user's
    (study / "sensitivity.csv").write_text("mine")
    assert cli.main(["sensitivity", "free-swing", "--out", str(study), "--samples", "1",
                     "--only", "ligaments.atfl.*", "--workers", "0"]) == 2
    one_line(capsys, "sensitivity.csv")
    assert (study / "sensitivity.csv").read_text() == "mine"


# --- 5. two sweeps into one folder --------------------------------------------------------

def test_a_second_sweep_into_a_locked_folder_is_refused(tmp_path, sweep_file, capsys):
    sweep = sweep_file(GRID)
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import sys, time
        from legsim.io.folder import claimed
        with claimed({str(out)!r}, ["results.csv"]):
            print("locked", flush=True)
            time.sleep(60)
    """)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        before = listing(tmp_path)
        assert cli.main(["sweep", str(sweep), "--out", str(out), "--workers", "0"]) == 2
        one_line(capsys, "another legsim process", f"pid {holder.pid}")
        assert listing(tmp_path) == before
    finally:
        holder.kill()
        holder.wait()
    # the holder died: the lock went with it
    assert cli.main(["sweep", str(sweep), "--out", str(out), "--workers", "0"]) == 0


# --- 6. killed, SIGTERMed and interrupted sweeps -------------------------------------------

def _parents() -> dict[int, int]:
    found = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            found[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    return found


def _descendants(pid: int) -> set[int]:
    """Every process started under ``pid`` (the fork server, the resource tracker, workers)."""
    parents, found, grown = _parents(), {pid}, True
    while grown:
        more = {child for child, parent in parents.items() if parent in found} - found
        found |= more
        grown = bool(more)
    return found - {pid}


def _command(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def _workers(pid: int) -> set[int]:
    """The sweep's workers: its descendants that started none themselves, but the resource
    tracker (a fork server that has forked its workers is their parent, not one of them)."""
    below = _descendants(pid)
    parents = _parents()
    tracker = {p for p in below if b"resource_tracker" in _command(p)}
    return {p for p in below - tracker if not any(parents.get(q) == p for q in below)}


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _slow_sweep(tmp_path, short_base, runs=4):
    """A sweep whose runs take about 1 s each (0.8 s of simulated swing)."""
    base = tmp_path / "slow.toml"
    base.write_text(short_base.read_text().replace("duration_ms = 12.0", "duration_ms = 800.0"))
    sweep = tmp_path / "slow_sweep.toml"
    values = ", ".join(f"{30.0 + i}" for i in range(runs))
    sweep.write_text(f'base = "{base}"\ndesign = "grid"\n[parameters]\n'
                     f'"knee.initial_flexion_deg" = [{values}]\n')
    return sweep


def _start(sweep, out):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(Path(cli.__file__).parents[2]), str(Path(__file__).parents[2])])}
    process = subprocess.Popen([sys.executable, "-m", "legsim.cli", "sweep", str(sweep),
                                "--out", str(out), "--workers", "2"], env=env,
                               stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while len(_workers(process.pid)) < 2:  # both workers started
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.2)
    return process, _descendants(process.pid)


def _gone(pids, within_s=60.0) -> bool:
    deadline = time.monotonic() + within_s
    while any(_alive(p) for p in pids):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.2)
    return True


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
@pytest.mark.slow  # 33 s in a full run on the shared 2-core machine
def test_workers_exit_when_the_sweep_is_killed(tmp_path, short_base):
    out = tmp_path / "out"
    process, workers = _start(_slow_sweep(tmp_path, short_base), out)
    try:
        deadline = time.monotonic() + 120
        while not _rows(out):  # mid-sweep: the workers are running their next points
            assert time.monotonic() < deadline and process.poll() is None
            time.sleep(0.2)
        process.kill()  # SIGKILL: no cleanup in the parent at all
        process.wait()
        assert _gone(workers, within_s=10.0), "workers outlived their sweep"
    finally:
        for pid in workers:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
@pytest.mark.parametrize("sig, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
@pytest.mark.slow  # 27 s in a full run on the shared 2-core machine
def test_sigterm_or_ctrl_c_stops_the_workers_and_keeps_the_rows(tmp_path, short_base, sig,
                                                               status):
    sweep = _slow_sweep(tmp_path, short_base)
    out = tmp_path / "out"
    process, workers = _start(sweep, out)
    try:
        deadline = time.monotonic() + 120
        while not _rows(out):  # at least one finished row
            assert time.monotonic() < deadline and process.poll() is None
            time.sleep(0.2)
        process.send_signal(sig)
        _, err = process.communicate(timeout=60)
        assert process.returncode == status, err
        lines = err.strip().splitlines()
        assert "Traceback" not in err, err
        kept = len(_rows(out))
        assert lines[-1] == (f"legsim: interrupted; {kept} runs kept in {out / 'results.csv'}; "
                             f"resume with: legsim sweep {sweep} --out {out}")
        assert "Traceback" not in err
        assert _gone(workers)
    finally:
        for pid in workers:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


def _rows(out):
    path = out / "results.csv"
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        return [r for r in csv.DictReader(fh) if r["status"] == "ok"]


# --- failed runs: exit status, retry on resume, design order --------------------------------

def test_failed_runs_exit_1_with_the_count_and_are_retried_on_resume(tmp_path, sweep_file,
                                                                     capsys):
    sweep = sweep_file("""
        design = "grid"
        [parameters]
        "knee.initial_flexion_deg" = [40.0, 200.0, 50.0, 300.0]
        """)
    out = tmp_path / "out"
    assert cli.main(["sweep", str(sweep), "--out", str(out), "--workers", "0"]) == 1
    captured = capsys.readouterr()
    assert "4 runs (0 already done): 2 ok, 2 failed" in captured.out
    last = captured.err.strip().splitlines()[-1]  # after the progress lines
    assert last.startswith("legsim: 2 of 4 runs failed") and "Traceback" not in captured.err
    assert cli.main(["sweep", str(sweep), "--out", str(out), "--workers", "0"]) == 1
    assert "2 runs (2 already done): 0 ok, 2 failed" in capsys.readouterr().out
    with open(out / "results.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    # one row per run (the failed ones replaced, not repeated), in design order
    assert [r["knee.initial_flexion_deg"] for r in table] == ["40.0", "200.0", "50.0", "300.0"]
    assert [r["status"] for r in table] == ["ok", "error", "ok", "error"]


def test_rows_keep_design_order_on_a_pool(tmp_path, sweep_file):
    sweep = sweep_file(GRID)
    report = run_sweep(sweep, tmp_path / "out", workers=2, progress=False)
    with open(report.results, newline="") as fh:
        ids = [r["run_id"] for r in csv.DictReader(fh)]
    assert ids == [p.run_id for p in load_sweep(sweep)]


# --- a custom model travels with the job ---------------------------------------------------

def test_a_custom_model_runs_where_its_file_is_not(tmp_path, short_base):
    """The job carries the model's content: a worker that cannot see the file (a Dask node
    without the user's file system; here, the file removed after planning) runs it."""
    from legsim.model.loader import builtin_model_path
    from legsim.sweep.design import make_plan

    custom = tmp_path / "my_leg.toml"
    text = builtin_model_path().read_text()
    custom.write_text(text.replace('name = "', 'name = "custom ', 1))
    plan = make_plan(str(short_base), ["knee.initial_flexion_deg"], [[40.0]], model=str(custom))
    custom.unlink()
    report = run_sweep(plan, tmp_path / "out", workers=1, progress=False)
    assert (report.ok, report.errors) == (1, 0)


# --- bounds on counts --------------------------------------------------------------------

@pytest.mark.parametrize("argv, words", [
    (["sensitivity", "free-swing", "--samples", "100000000"], ["--samples 100000000",
                                                                "100000"]),
    (["injury-curve", "low-force-dorsiflexed", "--scale", "1:2:1000000000"],
     ["count 1000000000", "200"]),
])
def test_huge_counts_are_refused_with_the_bound(tmp_path, capsys, argv, words):
    before = listing(tmp_path)
    assert cli.main([*argv, "--out", str(tmp_path / "out")]) == 2
    one_line(capsys, *words)
    assert listing(tmp_path) == before


def test_a_huge_sweep_is_refused_with_the_bound(tmp_path, sweep_file, capsys):
    values = ", ".join(str(float(i)) for i in range(101))
    sweep = sweep_file(f"""
        design = "grid"
        [parameters]
        "knee.initial_flexion_deg" = [{values}]
        "ankle.initial_flexion_deg" = [{values}]
        "footplate.friction" = [{values}]
        """)
    before = listing(tmp_path)
    assert cli.main(["sweep", str(sweep), "--out", str(tmp_path / "out")]) == 2
    one_line(capsys, "1030301 runs", "1000000")
    assert listing(tmp_path) == before
