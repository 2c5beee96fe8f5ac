"""Slack lengths from the model's own kinematics: ligaments from the range of motion, muscles
from a pose.

The paper: "The initial slack in each of the ligament belt elements was selected so that each
ligament would be tensed to a nominal value (30 N to 50 N) when the ankle and subtalar joints were
moved to the limits of the normal range of motion (15 deg dorsiflexion, 25 deg plantarflexion,
10 deg inversion, and 12 deg eversion)." Each ligament's slack L0 solves law(L_max - L0) = target
at the limit that stretches it most. The syndesmosis ligaments (tibia to fibula) do not change
length with foot motion; they hold the fibula, and are set to carry the target at the neutral
pose.

Muscles: the gastrocnemius is slack until 12 deg dorsiflexion with the knee straight (the paper,
Hall 1998), its Maxwell branch with it. The soleus path is taut from 20 deg plantarflexion, where
its Maxwell branch starts to act (assumption: taut through the tested range), and its passive
fibres stiffen from 15 deg dorsiflexion, the end of the normal range (assumption: the paper found
all Achilles tension of both tests in the soleus Maxwell element, none in its belt).

Run ``python -m legsim.calibration.slack [model.toml]`` to rewrite the slack lengths of a
model file (the built-in one by default) in place.
"""

from __future__ import annotations

import math
import re
import sys
import tomllib
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq

from legsim.engine.build import build
from legsim.engine.kinematics import static_pose
from legsim.forces.belt import OUT_LENGTH, BeltTable, belt_forces
from legsim.forces.laws import LawPool
from legsim.model import units
from legsim.model.loader import builtin_model_path, load_model

#: the limits of normal motion: {name: {(joint, dof): angle [deg]}}; plantarflexion and
#: inversion positive (the model's joint signs)
LIMITS = {
    "15 deg dorsiflexion": {("ankle", "rotation"): -15.0},
    "25 deg plantarflexion": {("ankle", "rotation"): 25.0},
    "10 deg inversion": {("subtalar", "rotation"): 10.0},
    "12 deg eversion": {("subtalar", "rotation"): -12.0},
}
NEUTRAL = "the neutral pose"
SYNDESMOSIS_NOTE = " (its length does not change with foot motion: it holds the fibula)"
#: a ligament whose length changes less than this [m] over the limits is set at neutral
FIXED_LENGTH_TOL = 1e-9
#: pose at which each muscle is just taut, and why
MUSCLE_POSES = {
    "gastrocnemius": ({("knee", "rotation"): 0.0, ("ankle", "rotation"): -12.0},
                      ("path length with the knee straight at 12 deg dorsiflexion, slack until "
                       "then (paper: Hall 1998)")),
    "soleus": ({("ankle", "rotation"): -15.0},
               ("path length at 15 deg dorsiflexion, the end of the normal range (assumption: "
                "the paper found all Achilles tension of both tests in the soleus Maxwell "
                "element, none in its belt)")),
}
#: pose from which a muscle's Maxwell branch acts, where it differs from the belt's
MAXWELL_POSES = {
    "soleus": ({("ankle", "rotation"): 20.0},
               ("path length at 20 deg plantarflexion (assumption: the muscle-tendon path taut "
                "through the tested range, so the branch carries the impact tension)")),
}


class SlackCalibration(NamedTuple):
    """One ligament's calibrated slack [m], the pose that sets it and its length there [m]."""

    slack_length: float
    limit: str
    length_at_limit: float


def belt_lengths(model, poses: dict[str, dict]) -> dict[str, dict[str, float]]:
    """Path length [m] of every belt (``ligament_<name>``, ``muscle_<name>``) at each pose.

    ``poses`` maps a pose name to {(joint, dof): angle [deg]}; unnamed coordinates are 0.
    """
    built = build(model)
    pool = LawPool()
    table = BeltTable(built, pool)
    law_x, law_y, law_n = pool.arrays()
    lengths: dict[str, dict[str, float]] = {name: {} for name in table.names}
    for pose, angles in poses.items():
        at = static_pose(built, {key: math.radians(angle) for key, angle in angles.items()})
        xfrc = np.zeros((len(at.xpos), 6))
        status = belt_forces(0.0, 0.0, at.xpos, at.xmat, at.xipos, at.cvel, at.subtree_com,
                             at.rootid, law_x, law_y, law_n, table.i_par, table.f_par,
                             table.points, table.state, table.next_state, table.out, xfrc,
                             table.work, False)
        if status:
            raise ValueError(f"{table.names[status - 1]}: a path segment has zero length at "
                             f"{pose}")
        for name, length in zip(table.names, table.out[:, OUT_LENGTH]):
            lengths[name][pose] = float(length)
    return lengths


def slack_for_force(law, length, target_N):
    """Slack L0 [m] with law(length - L0) = target_N (a strain law acts on (L - L0) / L0)."""
    x_hi = 1e-3
    while float(law.evaluate(x_hi)) < target_N:
        x_hi *= 2.0
    x = brentq(lambda s: float(law.evaluate(s)) - target_N, 0.0, x_hi, xtol=1e-15, rtol=1e-15)
    return length / (1.0 + x) if law.dimensions()[0] == "strain" else length - x


def calibrate(model, target_N: float = 40.0) -> dict[str, SlackCalibration]:
    """Each ligament's slack so that it carries ``target_N`` [N] at the limit stretching it most
    (at the neutral pose for a ligament that foot motion does not stretch: the syndesmosis)."""
    lengths = belt_lengths(model, {NEUTRAL: {}, **LIMITS})
    result = {}
    for name, belt in model.ligaments.items():
        at = lengths[f"ligament_{name}"]
        span = max(at.values()) - min(at.values())
        limit = NEUTRAL if span < FIXED_LENGTH_TOL else max(LIMITS, key=at.get)
        result[name] = SlackCalibration(slack_for_force(belt.law, at[limit], target_N), limit,
                                        at[limit])
    return result


def calibrate_ligament_slack(model, target_N: float = 40.0) -> dict[str, float]:
    """{ligament: slack length [m]} carrying ``target_N`` [N] at its range-of-motion limit."""
    return {name: c.slack_length for name, c in calibrate(model, target_N).items()}


def muscle_slack_lengths(model, poses=MUSCLE_POSES) -> dict[str, tuple[float, str]]:
    """{muscle: (slack length [m], why)}: the path length at the pose of ``poses``
    (``MUSCLE_POSES`` for the belts, ``MAXWELL_POSES`` for Maxwell branches)."""
    known = {name: poses[name] for name in model.muscles if name in poses}
    lengths = belt_lengths(model, {name: pose for name, (pose, _) in known.items()})
    return {name: (lengths[f"muscle_{name}"][name], why) for name, (_, why) in known.items()}


def write_slack_lengths(path, values: dict[str, float], notes: dict[str, str] | None = None,
                        section: str = "ligaments", key: str = "slack_length") -> None:
    """Rewrite the ``key`` lines of ``[<section>.<name>]`` in a model TOML file in place.
    ``key`` is ``slack_length`` (the belt) or ``maxwell.slack_length``.

    Each value [m] is written in the unit the line already uses, with the source
    ``"calibrated by legsim.calibration.slack: <note>"``. Everything else in the file is
    kept byte for byte; nothing is written unless every name was found and the result parses.
    """
    path = Path(path)
    lines = path.read_text().splitlines(keepends=True)
    table, written = None, set()
    for i, line in enumerate(lines):
        header = re.match(r"\s*\[([A-Za-z0-9_.]+)\]\s*(#.*)?$", line)
        if header:
            table = header.group(1)
            continue
        name = table[len(section) + 1:] if table and table.startswith(section + ".") else None
        if name not in values or not re.match(rf"\s*{re.escape(key)}\s*=", line):
            continue
        unit = re.search(r'unit\s*=\s*"([^"]+)"', line)
        if unit is None:
            raise ValueError(f"{path.name}, line {i + 1}: {key} has no unit")
        unit = unit.group(1)
        value = values[name] / units.factor(unit, "length")
        note = f": {notes[name]}" if notes and name in notes else ""
        indent = line[:len(line) - len(line.lstrip())]
        ending = line[len(line.rstrip("\r\n")):]
        lines[i] = (f'{indent}{key} = {{value = {value:.7g}, unit = "{unit}", source = '
                    f'"calibrated by legsim.calibration.slack{note}", '
                    f'confidence = "derived"}}{ending}')
        written.add(name)
    missing = set(values) - written
    if missing:
        tables = ", ".join(f"[{section}.{name}]" for name in sorted(missing))
        raise ValueError(f"{path.name}: no {key} in {tables}")
    text = "".join(lines)
    tomllib.loads(text)  # never leave a file that does not parse
    path.write_text(text)


def main(argv=None) -> None:
    """Calibrate the slack lengths of a model file and write them into it."""
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else builtin_model_path()
    model = load_model(path)
    target = 40.0
    ligaments = calibrate(model, target)
    notes = {n: f"{target:g} N at {c.limit}" + (SYNDESMOSIS_NOTE if c.limit == NEUTRAL else "")
             for n, c in ligaments.items()}
    write_slack_lengths(path, {n: c.slack_length for n, c in ligaments.items()}, notes)
    muscles = muscle_slack_lengths(model)
    write_slack_lengths(path, {n: v for n, (v, _) in muscles.items()},
                        {n: why for n, (_, why) in muscles.items()}, section="muscles")
    branches = muscle_slack_lengths(model, MAXWELL_POSES)
    write_slack_lengths(path, {n: v for n, (v, _) in branches.items()},
                        {n: why for n, (_, why) in branches.items()}, section="muscles",
                        key="maxwell.slack_length")
    for name, c in ligaments.items():
        print(f"{name:6s} slack {c.slack_length * 1e3:7.3f} mm, "
              f"{c.length_at_limit * 1e3:7.3f} mm long at {c.limit}")
    for name, (value, why) in muscles.items():
        print(f"{name:13s} slack {value * 1e3:7.2f} mm: {why}")
    for name, (value, why) in branches.items():
        print(f"{name:13s} Maxwell slack {value * 1e3:7.2f} mm: {why}")


if __name__ == "__main__":
    main()
