"""Which uncertain tissue parameters matter: Morris screening and Sobol indices (SALib).

Parameters: every scalar of the model file's tissue sections (joint restraints, ligaments,
muscles, the Achilles tendon, contacts) whose confidence is ``assumption`` or ``from memory,
verify`` (or whose source starts with "assumption"): a quantity's value, or a law's constants
(``k``, ``A``, ``B``, ``A_negative``, ``B_negative``, ``x_switch``). Left out: tabulated laws
(their x, y lists), geometry (vectors), the rig's hip joint and numerical smoothing
(``friction_velocity``, ``damping_ramp``). Each reaches the model as a ``model_overrides`` path.

Ranges: ± one standard deviation, relative, where ``parameters.md`` gives a mean ± SD for the
value (:data:`RANGES`, each with its row); else ± 50 % (:data:`DEFAULT_HALF_WIDTH`, the spread
parameters.md G8 asks for where it has no data). An end the model's validation rejects (the heel
pad's bottoming stiffness may not exceed its unloading slope) is pulled in by bisection to the
last accepted value, and the note says so.

Outputs: ``peak_tibia_compression_N``, ``peak_achilles_tension_N`` and every ``risk_*`` column
of the runs, each only where the results hold it (a note says which were skipped). Morris
elementary effects are in the output's unit per full parameter range, so ``mu_star`` ranks the
parameters by their effect over their uncertainty; Sobol ``ST`` ranks them by the share of the
output's variance they take part in.
"""

from __future__ import annotations

import csv
import fnmatch
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from legsim.model.loader import ModelError, builtin_model_path, model_from_dict, read_toml
from legsim.sweep.design import OVERRIDES, SweepError, make_plan
from legsim.sweep.runner import SweepReport, run_sweep
from legsim.sweep.table import read_rows

TISSUE_SECTIONS = ("joints", "ligaments", "muscles", "achilles", "plane_contacts",
                   "ellipsoid_contacts")
NOT_TISSUE = ("joints.hip.",)  # the rig's centring spring on the cylindrical hip joint
NUMERICAL_KEYS = {"friction_velocity", "damping_ramp"}
LAW_CONSTANTS = ("k", "A", "B", "A_negative", "B_negative", "x_switch")
UNCERTAIN = {"assumption", "from memory, verify"}
DEFAULT_HALF_WIDTH = 0.5
OUTPUTS = ("peak_tibia_compression_N", "peak_achilles_tension_N")
METHODS = {"morris": 10, "sobol": 64}  # method -> default samples (trajectories, base size)

#: model path -> (relative half-width = SD / mean, the parameters.md row it comes from)
RANGES = {
    "ligaments.atfl.failure_force": (100 / 231, "§1 Siegler 1988: ATFL ultimate 231 ± 100 N"),
    "ligaments.ptfl.failure_force": (169 / 418, "§1 Siegler 1988: PTFL ultimate 418 ± 169 N"),
    "ligaments.cfl.failure_force": (145 / 307, "§1 Siegler 1988: CFL ultimate 307 ± 145 N"),
    "ligaments.attl.failure_force": (71 / 714, "§1 Attarian 1985: deep deltoid 714 ± 71 N"),
    "ligaments.pttl.failure_force": (71 / 714, "§1 Attarian 1985: deep deltoid 714 ± 71 N"),
    "achilles.failure_force": (1.1 / 4.6, "§2 Wren 2001: rupture 4.6 ± 1.1 kN"),
    "ligaments.aitfl.law.A": (64 / 162, "§1 Hoefnagels 2007: AITFL 162 ± 64 N/mm (A ∝ k)"),
    "ligaments.pitfl.law.A": (64 / 162, "§1 Hoefnagels 2007 via G1 (PITFL = AITFL; A ∝ k)"),
    "joints.ankle.restraints.rotation.loading.A": (
        9.2 / 40.1, "§4 Parenteau 1998: PF failure moment 40.1 ± 9.2 N m (A scales it)"),
    "joints.ankle.restraints.rotation.loading.A_negative": (
        16.5 / 33.1, "§4 Parenteau 1998: DF failure moment 33.1 ± 16.5 N m (A scales it)"),
    "joints.subtalar.restraints.rotation.loading.A": (
        14.5 / 34.1, "§4 Parenteau 1998: inversion failure moment 34.1 ± 14.5 N m"),
    "joints.subtalar.restraints.rotation.loading.A_negative": (
        12.2 / 48.1, "§4 Parenteau 1998: eversion failure moment 48.1 ± 12.2 N m"),
    "joints.knee.restraints.slide.loading.k": (0.5, "G8: ±50 % of the knee axial compliance"),
}


@dataclass(frozen=True)
class Uncertain:
    """An uncertain model value and the range it is varied over (in the model file's unit)."""

    path: str
    value: float
    low: float
    high: float
    confidence: str
    range_source: str


def _candidates(node, path: str):
    if not isinstance(node, dict):
        return
    sure = node.get("confidence")
    doubtful = sure in UNCERTAIN or (sure is None and str(node.get("source", "")).lower()
                                     .startswith("assumption"))
    if "kind" in node and "x_unit" in node:  # a law: its scalar constants
        for name in LAW_CONSTANTS if doubtful else ():
            if isinstance(node.get(name), (int, float)):
                yield f"{path}.{name}", float(node[name]), sure or "assumption"
        return
    if "value" in node and "unit" in node:  # a quantity: scalars only (vectors are geometry)
        if doubtful and isinstance(node["value"], (int, float)):
            yield path, float(node["value"]), sure or "assumption"
        return
    for key, child in node.items():
        if key not in NUMERICAL_KEYS:
            yield from _candidates(child, f"{path}.{key}" if path else key)


def _accepts(data: dict, path: str, value: float) -> str:
    """'' when the model validates with ``path = value``, else the model's message."""
    try:
        model_from_dict(data, overrides={path: value})
    except ModelError as exc:
        return str(exc)
    return ""


def _clip(data, path, value, end) -> tuple[float, str]:
    reason = _accepts(data, path, end)
    if not reason:
        return end, ""
    good, bad = value, end
    for _ in range(30):  # bisection to 1e-9 of the range: the last value the model accepts
        middle = 0.5 * (good + bad)
        good, bad = (middle, bad) if not _accepts(data, path, middle) else (good, middle)
    return good, f"; clipped at {good:.6g} ({reason.split(': ', 1)[-1]})"


def uncertain_parameters(model: str | Path | None = None,
                         only: list[str] | None = None) -> tuple[list[Uncertain], list[str]]:
    """The uncertain tissue values of a model file with their ranges, and notes.

    Parameters
    ----------
    model : path, optional
        Model file (default: the built-in leg).
    only : list of str, optional
        Shell patterns (``ligaments.*.failure_force``); keep the paths matching any.
    """
    path = builtin_model_path() if model is None else Path(model)
    data = read_toml(path)
    found, notes = [], []
    for section in TISSUE_SECTIONS:
        for key, value, confidence in _candidates(data.get(section), section):
            if key.startswith(NOT_TISSUE):
                continue
            if only and not any(fnmatch.fnmatchcase(key, p) for p in only):
                continue
            if value == 0.0:
                notes.append(f"{key}: value 0, no relative range; left out")
                continue
            half, source = RANGES.get(key, (DEFAULT_HALF_WIDTH, "default ±50 %"))
            low, note_low = _clip(data, key, value, value * (1 - half))
            high, note_high = _clip(data, key, value, value * (1 + half))
            found.append(Uncertain(key, value, low, high, confidence,
                                   source + note_low + note_high))
    if not found:
        raise SweepError(f"no uncertain tissue parameter in {path.name}" +
                         (f" matches {', '.join(only)}" if only else ""))
    return found, notes


def problem(parameters: list[Uncertain]) -> dict:
    """The SALib problem of these parameters."""
    return {"num_vars": len(parameters), "names": [p.path for p in parameters],
            "bounds": [[p.low, p.high] for p in parameters]}


def sample(salib_problem: dict, method: str, samples: int, seed: int = 1) -> np.ndarray:
    """Points to run: Morris trajectories (``samples`` of them, 4 levels) or Sobol's
    Saltelli design (``samples`` a power of 2; ``samples * (k + 2)`` points)."""
    if method == "morris":
        from SALib.sample import morris

        return morris.sample(salib_problem, samples, num_levels=4, seed=seed)
    if method == "sobol":
        from SALib.sample import sobol

        if samples < 2 or samples & (samples - 1):
            raise SweepError(f"--samples {samples}: Sobol needs a power of 2 (e.g. 64)")
        return sobol.sample(salib_problem, samples, calc_second_order=False, seed=seed)
    raise SweepError(f"method: {method!r} is not one of {', '.join(METHODS)}")


def indices(salib_problem: dict, method: str, x: np.ndarray, y: np.ndarray,
            seed: int = 1) -> dict[str, np.ndarray]:
    """Morris ``mu_star, mu_star_conf, mu, sigma`` or Sobol ``ST, ST_conf, S1, S1_conf``."""
    if method == "morris":
        from SALib.analyze import morris

        si = morris.analyze(salib_problem, x, y, num_levels=4, seed=seed)
        keys = ("mu_star", "mu_star_conf", "mu", "sigma")
    else:
        from SALib.analyze import sobol

        si = sobol.analyze(salib_problem, y, calc_second_order=False, seed=seed)
        keys = ("ST", "ST_conf", "S1", "S1_conf")
    return {k: np.asarray(si[k], dtype=float) for k in keys}


def ranking(names: list[str], measures: dict[str, np.ndarray]) -> list[dict]:
    """Rows ``rank, parameter, <measures>`` by the first measure, largest first."""
    first = next(iter(measures))
    order = sorted(range(len(names)), key=lambda i: -measures[first][i])
    return [{"rank": r + 1, "parameter": names[i], **{k: float(v[i]) for k, v in
                                                       measures.items()}}
            for r, i in enumerate(order)]


@dataclass(frozen=True)
class SensitivityReport:
    """Where the files are, the ranking per output, and what was skipped."""

    out_dir: Path
    parameters: list[Uncertain]
    rankings: dict[str, list[dict]]
    notes: list[str]
    runs: SweepReport


def _outputs(x, ids, rows, columns, salib_problem, method, seed, notes) -> dict:
    rankings = {}
    risks = sorted(c for c in columns if c.startswith("risk_"))
    for name in [*OUTPUTS, *risks]:
        if name not in columns:
            notes.append(f"{name}: not in the results (the summary has no such value); skipped")
            continue
        y = np.array([float(rows[i][name]) if rows.get(i, {}).get(name) else math.nan
                      for i in ids])
        failed = int(np.isnan(y).sum())
        if failed:
            notes.append(f"{name}: {failed} of {len(y)} runs gave no value (runs/results.csv "
                         f"says why); {method} needs every run; skipped")
        elif np.ptp(y) == 0.0:
            notes.append(f"{name}: the same in every run ({y[0]:g}); nothing to rank")
        else:
            rankings[name] = ranking(salib_problem["names"],
                                     indices(salib_problem, method, x, y, seed))
    return rankings


def run_sensitivity(scenario: str, out_dir: str | Path, method: str = "morris",
                    samples: int | None = None, seed: int = 1, workers: int | None = None,
                    scheduler: str | None = None, only: list[str] | None = None,
                    model: str | None = None, progress: bool = True) -> SensitivityReport:
    """Rank the uncertain tissue parameters by their effect on the scenario's outputs.

    Writes ``runs/results.csv`` (a resumable sweep), ``parameters.csv`` (paths, baselines,
    ranges and their sources), ``sensitivity.csv`` (the ranking per output) and
    ``sensitivity.png`` (bar plot) into ``out_dir``.

    Raises
    ------
    SweepError
        Bad scenario, model, method, samples or pattern; raised before anything is written.
    """
    if method not in METHODS:
        raise SweepError(f"method: {method!r} is not one of {', '.join(METHODS)}")
    samples = METHODS[method] if samples is None else samples
    if samples < 1:
        raise SweepError(f"--samples {samples}: must be >= 1")
    try:
        params, notes = uncertain_parameters(model, only)
    except ModelError as exc:
        raise SweepError(str(exc)) from None
    salib_problem = problem(params)
    x = sample(salib_problem, method, samples, seed)
    plan = make_plan(scenario, [f"{OVERRIDES}.{p.path}" for p in params], x, model=model,
                     label=f"sensitivity of {scenario}")
    out_dir = Path(out_dir)
    runs = run_sweep(plan, out_dir / "runs", workers=workers, scheduler=scheduler,
                     progress=progress)
    ids = [point.run_id for point in plan]
    rows = read_rows(runs.results)
    columns = set(next(iter(rows.values()), {}))
    rankings = _outputs(x, ids, rows, columns, salib_problem, method, seed, notes)
    _write_csv(out_dir / "parameters.csv", [
        {"parameter": p.path, "value": p.value, "low": p.low, "high": p.high,
         "confidence": p.confidence, "range_source": p.range_source} for p in params])
    _write_csv(out_dir / "sensitivity.csv", [
        {"output": name, **row} for name, table in rankings.items() for row in table])
    if rankings:
        plot_ranking(rankings, out_dir / "sensitivity.png", method)
    return SensitivityReport(out_dir, params, rankings, notes, runs)


def _write_csv(path: Path, rows: list[dict]) -> None:
    columns = list(dict.fromkeys(k for row in rows for k in row)) or ["output"]
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, restval="")
        writer.writeheader()
        writer.writerows(rows)


def plot_ranking(rankings: dict[str, list[dict]], path: str | Path, method: str,
                 top: int = 12) -> Path:
    """Horizontal bars of the ``top`` parameters per output (Morris mu* or Sobol ST and S1)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 1.2 + 0.32 * top * len(rankings)), layout="constrained")
    for ax, (output, table) in zip(np.atleast_1d(fig.subplots(len(rankings), 1)),
                                   rankings.items()):
        shown = table[:top][::-1]
        names = [row["parameter"] for row in shown]
        key, conf = ("mu_star", "mu_star_conf") if method == "morris" else ("ST", "ST_conf")
        ax.barh(names, [row[key] for row in shown], xerr=[row[conf] for row in shown],
                color="tab:blue", label="mu*" if method == "morris" else "ST (total)")
        if method == "sobol":
            ax.barh(names, [row["S1"] for row in shown], height=0.4, color="tab:orange",
                    label="S1 (first order)")
        ax.set_title(output, fontsize=10)
        ax.set_xlabel("mu* (output unit per parameter range)" if method == "morris"
                      else "Sobol index (share of variance)")
        ax.tick_params(axis="y", labelsize=7)
        ax.legend(fontsize=7, loc="lower right")
    fig.savefig(path, dpi=120)
    return Path(path)
