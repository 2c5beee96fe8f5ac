"""What runs in a worker: one point of a sweep in, one flat row of the results table out.

The model file is loaded once per worker process (a cache), so a worker pays for parsing and
validating it on its first run only. A point that fails (a value the schema rejects, an
unstable run) is returned as an error row, never raised, so the sweep goes on.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path

from legsim.io.results import summary
from legsim.model.loader import load_model
from legsim.scenario.run import simulate
from legsim.scenario.schema import scenario_from_dict
from legsim.sweep.paths import apply_point

#: TEST ONLY: comma-separated run ids whose worker exits with os._exit(1) after simulating, to
#: test that a killed worker loses nothing. An id written ``<run_id>:once`` dies only on its
#: first try; a marker file in the folder named by TEST_KILL_ONCE_ENV remembers it.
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



@functools.lru_cache(maxsize=4)
def _model(path: str | None):
    return load_model(path)


def one_line(exc: BaseException) -> str:
    known = isinstance(exc, ValueError) or type(exc).__name__ == "SimulationError"
    text = str(exc) if known else f"{type(exc).__name__}: {exc}"
    return " ".join(text.split()) or type(exc).__name__


def _test_kill_hook(run_id: str) -> None:
    entries = os.environ.get(TEST_KILL_ENV, "").split(",")
    if run_id in entries:
        os._exit(1)
    if f"{run_id}:once" in entries:
        marker = Path(os.environ[TEST_KILL_ONCE_ENV]) / run_id
        if not marker.exists():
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
    return {"run_id": job.run_id, **dict(zip(job.parameters, job.values, strict=True)),
            "status": "error", "error": message}


def run_point(job: Job) -> dict:
    """Run one point and return its row (never raises for a bad value or an unstable run)."""
    try:
        data = apply_point(job.scenario, job.parameters, job.values)
        scenario = scenario_from_dict(data, label="scenario")
        result = simulate(_model(job.model), scenario)
        row = outputs(summary(result))
    except Exception as exc:  # noqa: BLE001 - a failed run is a row; the sweep goes on
        return error_row(job, one_line(exc))
    _test_kill_hook(job.run_id)
    return {**error_row(job, ""), "status": "ok", **row}
