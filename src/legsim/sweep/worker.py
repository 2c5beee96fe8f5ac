"""What runs in a worker: one point of a sweep in, one flat row of the results table out.

A worker process keeps caches, so a sweep pays for each only once per worker:

* the model, parsed and validated (one per model content);
* the last few positioned legs (:func:`legsim.scenario.run.prepare`): points that differ only
  in pulse, duration and name start from the same positioning, which is most of a built-in
  run's cost (0.7 s simulated before t = 0). The result is bit for bit that of a full run;
* reuse where a point's model differs from a kept one's only in values its run never used
  (:mod:`legsim.scenario.reuse`: a failure force no belt reached, a bottoming no pad reached, a
  contact's damping where it never touched, the law, damping and Maxwell element of a belt that
  stayed slack, the positive side of a restraint's law it never reached): the kept
  positioning, retargeted to the new values, or, when the whole earlier run never used them,
  that run's channels, judged again on the new model. Bit for bit what a fresh run gives. A
  study's consecutive points (a Morris trajectory changes one value at a time) come to one
  worker together (:func:`run_points`).

A point that fails (a value the schema rejects, an unstable run) is returned as an error row,
never raised, so the sweep goes on.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path

from legsim.io.results import changes, peaks
from legsim.model.loader import load_model, model_from_dict
from legsim.scenario import reuse
from legsim.scenario.run import Prepared, apply_overrides, prepare, simulate_on, trusted_on
from legsim.scenario.schema import scenario_from_dict
from legsim.sweep.paths import apply_point

#: positioned legs kept per worker (each holds one engine and its record, about 35 MB on the
#: built-in leg; a retargeted copy shares most of its record)
POSITIONINGS_KEPT = 4
#: finished runs kept per worker for reuse (their channels, about 20 MB each)
RUNS_KEPT = 2

#: TEST ONLY: comma-separated run ids whose worker exits with os._exit(1) after simulating, to
#: test that a killed worker loses nothing. An id written ``<run_id>:once`` dies only on its
#: first try; a marker file in the folder named by TEST_KILL_ONCE_ENV remembers it.
TEST_KILL_ENV = "LEGSIM_TEST_KILL_RUN_IDS"
TEST_KILL_ONCE_ENV = "LEGSIM_TEST_KILL_ONCE_DIR"

_positioned: list[Kept] = []  # most recent first
_finished: list[Kept] = []  # most recent first


@dataclass(frozen=True)
class Job:
    """What a worker needs for one run (small and picklable)."""

    run_id: str
    parameters: tuple
    values: tuple
    scenario: dict
    #: the model file's content (TOML text; None: the built-in leg), not its path, so a
    #: worker on a node without the user's files builds the same model
    model: str | None
    model_label: str = "model"


@functools.lru_cache(maxsize=4)
def _model(text: str | None, label: str = "model"):
    if text is None:
        return load_model()
    return model_from_dict(tomllib.loads(text), label=label)


@dataclass
class Kept:
    """A positioning (``what``: a Prepared) or a finished run (a Result) kept for reuse:
    the base model and scenario it belongs to, ``rest`` what of the scenario must match
    beside the model overrides, ``judged`` the model with the overrides (and ``data``, its
    content as nested dicts), ``reached`` what its run reached (:func:`reuse.reach`)."""

    model: object
    rest: dict
    key: dict
    judged: object
    data: dict
    what: object
    reached: reuse.Reach


def _judged(model, scenario):
    judged = apply_overrides(model, scenario)
    return judged, judged.model_dump(mode="json", exclude_none=True)


def _unused(kept: Kept, model, rest: dict, judged, data: dict):
    """The settings that turn ``kept`` into a run on ``judged`` (None: not provably). Not for
    a footplate pitch solved by several positionings (only the last one's reach is known)."""
    if kept.model is not model or kept.rest != rest:
        return None
    if (rest.get("footplate") or {"rotation_y_deg": 0.0}).get("rotation_y_deg") is None:
        return None
    return reuse.unused_differences(kept.reached, kept.judged, judged, kept.data, data)


def _keep(kept_list: list, kept: Kept, limit: int) -> None:
    kept_list.insert(0, kept)
    del kept_list[limit:]


def _positioning(model, scenario, judged=None, data=None):
    """A kept positioning this scenario can start from (retargeted to values the positioning
    never used, when that is all that differs), or a new one; kept either way. ``judged`` and
    ``data``: the scenario's model (:func:`_judged`), when the caller has it."""
    if judged is None:
        judged, data = _judged(model, scenario)
    key = Prepared.key(scenario)
    for kept in _positioned:
        if kept.model is model and kept.key == key:
            return kept.what
    rest = {k: v for k, v in key.items() if k != "model_overrides"}
    for kept in _positioned:
        settings = _unused(kept, model, rest, judged, data)
        if settings is not None:
            engine = reuse.retarget(kept.what.engine, settings, judged)
            prepared = Prepared(model, scenario, engine, kept.what.events)
            _keep(_positioned, Kept(model, rest, key, judged, data, prepared, kept.reached),
                  POSITIONINGS_KEPT)
            return prepared
    prepared = prepare(model, scenario)
    _keep(_positioned, Kept(model, rest, key, judged, data, prepared,
                            reuse.reach(prepared.engine)), POSITIONINGS_KEPT)
    return prepared


def _result(model, scenario):
    """The run's channels: a kept run's, when the models differ only in values that run never
    used; else simulated (from a kept or new positioning) and kept."""
    judged, data = _judged(model, scenario)
    rest = scenario.model_dump(exclude={"model_overrides"})
    for kept in _finished:
        if _unused(kept, model, rest, judged, data) is not None:
            result = trusted_on(kept.what, judged)
            _keep(_finished, Kept(model, rest, None, judged, data, result, kept.reached),
                  RUNS_KEPT)
            return result
    result, engine = simulate_on(model, scenario,
                                 prepared=_positioning(model, scenario, judged, data))
    _keep(_finished, Kept(model, rest, None, judged, data, result, reuse.reach(engine)),
          RUNS_KEPT)
    return result


def one_line(exc: BaseException) -> str:
    """An exception as one line: its message, with the type unless it is an expected one."""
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
    """The table columns of a run summary: peaks, angle changes, the first injury and the risks.

    ``injuries`` and ``risk`` are read with ``get``, so a summary without them gives an empty
    ``first_injury`` and no risk columns. ``first_injury`` is the structure of the failed
    criterion with the earliest first exceedance (``first_injury_time_s``, s).
    """
    row = {f"peak_{name}": peak["value"] for name, peak in run_summary["peaks"].items()}
    row.update({f"change_{name}": change["value"]
                for name, change in (run_summary.get("changes") or {}).items()})
    injuries = [i for i in run_summary.get("injuries") or [] if i.get("time_s") is not None]
    first = min(injuries, key=lambda i: i["time_s"], default=None)
    row["first_injury"] = "" if first is None else (first.get("structure")
                                                    or first.get("criterion") or "")
    row["first_injury_time_s"] = None if first is None else first["time_s"]
    for name, risk in (run_summary.get("risk") or {}).items():
        if isinstance(risk, dict):
            row.update({f"risk_{name}_{k}": v for k, v in risk.items()})
        else:
            row[f"risk_{name}"] = risk
    solver = run_summary.get("solver") or {}
    row["energy_error"] = solver.get("energy_error")
    row["reliable"] = solver.get("reliable")
    return row


def error_row(job: Job, message: str) -> dict:
    """The row of a run that produced no result."""
    return {"run_id": job.run_id, **dict(zip(job.parameters, job.values, strict=True)),
            "status": "error", "error": message}


def run_summary(model, scenario) -> dict:
    """Simulate and evaluate injuries as ``legsim run`` does; of its ``summary.json`` the parts
    a row holds (:func:`outputs`): ``peaks``, ``changes``, ``injuries``, ``risk``, ``solver``
    (the minima, maxima and events a row leaves out are not computed)."""
    from legsim.injury import injury_summary, judge

    result = _result(model, scenario)
    report = injury_summary(*judge(model, result, scenario))  # thresholds may be swept too
    return {"peaks": peaks(result), "changes": changes(result), "injuries": report["injuries"],
            "risk": report["risk"], "solver": dict(result.solver)}


#: the warm-up's run: 12 ms of the seated leg, no positioning (steps, filters, injuries);
#: longer than the CFC 600 filter's padding
WARM_UP = {"name": "warm-up", "duration_ms": 12.0}


def warm() -> None:
    """Import and load what every run needs (the built-in model, the compiled kernels from
    numba's cache, the filters and injury criteria) by running 12 ms of the seated leg, so the
    first point a worker gets costs what the others do. A failure here is left for the first
    point to report."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run_summary(_model(None), scenario_from_dict(dict(WARM_UP), label="warm-up"))
    except Exception:  # noqa: BLE001, S110 - the point that meets it reports it
        pass
    finally:
        _positioned.clear()
        _finished.clear()


def run_scattered(job: Job, scenario: dict, model: str | None) -> dict:
    """:func:`run_point` for a job sent without its scenario and model, which reach the cluster
    once instead (a Dask task the jobs depend on: :mod:`legsim.sweep.cluster`)."""
    return run_point(dataclasses.replace(job, scenario=scenario, model=model))


def run_points(jobs: list[Job]) -> list[dict]:
    """:func:`run_point` of each job, in order, in this worker: consecutive points of a study
    (a Morris trajectory) together, so that each can reuse what its predecessor computed."""
    return [run_point(job) for job in jobs]


def run_point(job: Job) -> dict:
    """Run one point and return its row (never raises for a bad value or an unstable run: an
    unstable run is a row with ``status = unstable`` and its message)."""
    try:
        data = apply_point(job.scenario, job.parameters, job.values)
        model = _model(job.model, job.model_label)
        row = outputs(run_summary(model, scenario_from_dict(data, label="scenario")))
    except Exception as exc:  # noqa: BLE001 - a failed run is a row; the sweep goes on
        row = error_row(job, one_line(exc))
        if type(exc).__name__ == "SimulationError":
            row.update(status="unstable", reliable=False)
        return row
    _test_kill_hook(job.run_id)
    return {**error_row(job, ""), "status": "ok", **row}
