"""Runs that need not be computed again: a model that differs from an earlier run's only in values
that run never used gives that run's numbers bit for bit.

A value counts as never used where the force kernels read it only behind a condition the earlier
run never met, and the engine's state at the run's end (or at t = 0, for a positioning) proves
it for every step, not only for the recorded samples:

* a belt's failure force (``ligaments.<name>.failure_force``, ``muscles.<name>.failure_force``;
  ``achilles.failure_force`` for its tendon group) is read only in ``tension > failure`` at each
  step (the group's resultant, for the group's). The belt state ``HIGHEST`` is the highest
  tension of every step (``GROUP_HIGHEST`` the group's resultant): a belt that did not rupture
  is the same with any failure force at least that;
* a contact's bottoming (``tissue_thickness`` t_b, ``bone_stiffness`` k_b) is read only where
  ``k_b > 0`` and the penetration exceeds t_b. The contact's committed hysteresis peak (state
  ``PEAK_X``) is its deepest penetration over every step so far: a contact whose peak did not
  pass t_b (or had no bone spring) is the same with any bottoming whose t_b is at least the peak;
* a contact's ``damping`` is read only while it penetrates: one whose peak is 0 never did;
* a belt that stayed slack: its law (``law.*``), its ``damping``, its Maxwell spring
  (``maxwell.spring.*``), damper (``maxwell.damping``) and the branch's ``maxwell.slack_length``
  are read only where e = L - L0 > 0 or e+ = max(L - L0m, 0) exceeds the damper's e_d, and
  e_d starts at the e+ of the pose the leg was placed in and, with e+ = 0, stays exactly 0
  (``_damper_step`` returns 0 + 0 exp(...)). The belt state ``LONGEST`` is the longest L of
  every step and of that pose: where it is at most L0 and L0m, of the earlier model and of the
  new one, the belt never acted (tension 0, nothing stored or dissipated) and the run is the
  same. Its slack L0 itself is not among these: the elongation L - L0 is a channel;
* the positive side of a restraint's exponential law with a negative side of its own (``A``,
  ``B`` beside ``A_negative``, ``B_negative``), where the restraint's peak positive excursion
  (state ``POS_X``) is 0: the law is tabulated on a fixed grid with a node at 0 (value 0 for any
  A, B); a negative excursion reads only nodes at or below 0, and the energy's node integrals
  are sums from the table's negative end, so theirs hold only the negative side. The negative
  side's values are not reusable the other way round: the positive side's energies read sums
  that run through the negative side, and they would change in their last bits.

Any other difference, or one of these without its proof, means the run is computed again.
:func:`reach` reads what a run reached; :func:`unused_differences` says whether two models
differ only in such values, and :func:`retarget` sets them in a copy of an engine. A
positioning whose footplate pitch is solved (:func:`legsim.scenario.run.prepare`) is the last of
several; what the others reached is not kept, so such a run is never reused (the worker's
check).
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass

import numpy as np

from legsim.forces import belt as blt
from legsim.forces import contact as cnt
from legsim.forces import restraint as rst
from legsim.model.laws import LawKind

#: the model's contact sections and the force tables (``ForceSystem`` attributes) they fill
CONTACT_TABLES = {"plane_contacts": "plane_contacts", "ellipsoid_contacts": "ellipsoid_contacts"}
_MISSING = object()


@dataclass(frozen=True)
class Reach:
    """What a run reached, read from its engine (see the module docstring).

    ``failure`` [N]: per belt row, the failure force the run was computed with;
    ``group_failure`` [N] that of the tendon group (inf: none); ``highest`` and
    ``group_highest`` [N]: the highest tension and group resultant of any step (the proof holds
    for failure forces at least these); ``ruptured``: belt rows that ruptured (a member's
    rupture covers its group);
    ``peak`` [m]: per contact table, each row's deepest penetration; ``bottomed``: rows whose
    bone spring acted; ``rows``: the row of each ``(table attribute, element name)``;
    ``longest`` [m] and ``damper`` [m]: per belt row, the longest path length (state
    ``LONGEST``) and the Maxwell damper's elongation now; ``positive`` [rad or m]: per
    restraint row, its peak positive excursion (state ``POS_X``).
    """

    rows: dict
    failure: np.ndarray
    group_failure: np.ndarray
    highest: np.ndarray
    group_highest: np.ndarray
    ruptured: np.ndarray
    peak: dict
    bottomed: dict
    longest: np.ndarray
    damper: np.ndarray
    positive: np.ndarray


def reach(engine) -> Reach:
    """What the engine's run has reached so far (its committed state and parameters)."""
    belts = engine.forces.belts
    rows = {(attribute, name): row for attribute in ("belts", "restraints",
                                                     *CONTACT_TABLES.values())
            for row, name in enumerate(getattr(engine.forces, attribute).names)}
    peak, bottomed = {}, {}
    for table_name in CONTACT_TABLES.values():
        table = getattr(engine.forces, table_name)
        peak[table_name] = table.state[:, cnt.PEAK_X].copy()
        bottomed[table_name] = ((table.f_par[:, cnt.BONE_STIFFNESS] > 0.0)
                                & (table.state[:, cnt.PEAK_X]
                                   > table.f_par[:, cnt.TISSUE_THICKNESS]))
    return Reach(rows=rows, failure=belts.f_par[:, blt.FAILURE].copy(),
                 group_failure=belts.f_par[:, blt.GROUP_FAILURE].copy(),
                 highest=belts.state[:, blt.HIGHEST].copy(),
                 group_highest=belts.state[:, blt.GROUP_HIGHEST].copy(),
                 ruptured=belts.state[:, blt.RUPTURED] != 0.0, peak=peak, bottomed=bottomed,
                 longest=belts.state[:, blt.LONGEST].copy(),
                 damper=belts.state[:, blt.E_D].copy(),
                 positive=engine.forces.restraints.state[:, rst.POS_X].copy())


def differences(old, new, path=()):
    """The paths (key tuples) at which two nested dicts differ (a whole subtree where one side
    lacks it or it is not a dict)."""
    if old == new:
        return
    if isinstance(old, dict) and isinstance(new, dict):
        for key in old.keys() | new.keys():
            yield from differences(old.get(key, _MISSING), new.get(key, _MISSING),
                                   (*path, key))
    else:
        yield path


def unused_differences(run: Reach, old, new, old_data: dict, new_data: dict):
    """The settings ``(table attribute, array, row, column, value)`` (array ``"f_par"``,
    ``"i_par"``, or ``"law"``: the law table ``value`` for the law row ``i_par[row, column]``)
    that turn an engine of model
    ``old`` into one of model ``new`` (both validated, with ``old_data`` and ``new_data`` their
    content as nested dicts) for a run that reached ``run``, when the two differ only in values
    that run never used; None otherwise (the run is to be computed again)."""
    settings = []
    for path in differences(old_data, new_data):
        found = _unused(run, path, old, new)
        if found is None:
            return None
        settings.extend(found)
    return settings


def _unused(run: Reach, path: tuple, old, new):
    section = path[0] if path else None
    if section in ("ligaments", "muscles") and len(path) >= 3 and path[2] == "failure_force":
        name = path[1]
        row = run.rows.get(("belts", blt.belt_name(section, name)))
        belt = getattr(new, section).get(name)
        if row is None or belt is None or name not in getattr(old, section):
            return None
        force = getattr(belt.failure_force, "si", np.inf)
        if run.ruptured[row] or not force >= run.highest[row]:
            return None
        return [("belts", "f_par", row, blt.FAILURE, force)]
    if section in ("ligaments", "muscles") and len(path) >= 3:
        return _unused_belt(run, section, path[1], path[2:], old, new)
    if section == "achilles" and len(path) >= 2 and path[1] == "failure_force":
        if old.achilles is None or new.achilles is None:
            return None
        rows = [run.rows.get(("belts", f"muscle_{m}")) for m in new.achilles.members]
        if old.achilles.members != new.achilles.members or None in rows:
            return None
        force = new.achilles.failure_force.si
        if any(run.ruptured[r] or not force >= run.group_highest[r] for r in rows):
            return None
        return [("belts", "f_par", r, blt.GROUP_FAILURE, force) for r in rows]
    if section == "joints" and len(path) == 6 and path[2] == "restraints" \
            and path[4] == "loading" and path[5] in ("A", "B"):
        return _unused_restraint_side(run, path[1], path[3], old, new)
    if section in CONTACT_TABLES and len(path) >= 4 and path[2] == "characteristic":
        return _unused_contact(run, CONTACT_TABLES[section], path[1], path[3],
                               getattr(old, section), getattr(new, section))
    return None


def _unused_contact(run: Reach, table: str, name: str, key: str, old, new):
    if name not in old or name not in new:
        return None
    row = run.rows.get((table, name))
    if row is None:
        return None
    values = cnt.characteristic_row(new[name].characteristic, new[name].force_point)
    peak = run.peak[table][row]
    if key == "bottoming":
        thickness, bone = values[cnt.TISSUE_THICKNESS], values[cnt.BONE_STIFFNESS]
        if run.bottomed[table][row] or (bone > 0.0 and not peak <= thickness):
            return None
        return [(table, "f_par", row, cnt.TISSUE_THICKNESS, thickness),
                (table, "f_par", row, cnt.BONE_STIFFNESS, bone)]
    if key == "damping" and peak == 0.0:
        return [(table, "f_par", row, cnt.DAMPING, values[cnt.DAMPING])]
    return None


#: what of a belt a run never read while the belt stayed slack (paths below the belt's key)
BELT_UNUSED = (("law",), ("damping",), ("maxwell", "spring"), ("maxwell", "damping"),
               ("maxwell", "slack_length"))


def _slacks(belt) -> tuple[float, float]:
    """(L0, L0m) [m] of a belt of the model file."""
    slack = float(belt.slack_length.si)
    branch = belt.maxwell.slack_length if belt.maxwell is not None else None
    return slack, (slack if branch is None else float(branch.si))


def _unused_belt(run: Reach, section: str, name: str, rest: tuple, old, new):
    if not any(rest[:len(p)] == p for p in BELT_UNUSED):
        return None
    row = run.rows.get(("belts", blt.belt_name(section, name)))
    before, after = getattr(old, section).get(name), getattr(new, section).get(name)
    if row is None or before is None or after is None or run.ruptured[row]:
        return None
    if (before.maxwell is None) != (after.maxwell is None) or run.damper[row] != 0.0:
        return None
    longest = run.longest[row]
    if not all(longest <= slack for belt in (before, after) for slack in _slacks(belt)):
        return None
    law, spring, values = blt.belt_parameters(after)
    settings = [("belts", "f_par", row, c, values[c])
                for c in (blt.DAMPING, blt.MAXWELL_DAMPING, blt.MAXWELL_K, blt.MAXWELL_SLACK)]
    settings.append(("belts", "law", row, blt.LAW, law))
    if spring is not None:
        linear = int(after.maxwell.spring.kind.value == "linear")
        settings += [("belts", "i_par", row, blt.SPRING_LINEAR, linear),
                     ("belts", "law", row, blt.SPRING_LAW, spring)]
    return settings


def _unused_restraint_side(run: Reach, joint: str, dof: str, old, new):
    row = run.rows.get(("restraints", rst.restraint_name(joint, dof)))
    if row is None or joint not in old.joints or joint not in new.joints:
        return None
    before = old.joints[joint].restraints.get(dof)
    after = new.joints[joint].restraints.get(dof)
    if before is None or after is None or run.positive[row] != 0.0:
        return None
    for law in (before.loading, after.loading):
        if law.kind is not LawKind.EXPONENTIAL or law.A_negative is None or law.B_negative is None:
            return None
    return [("restraints", "law", row, rst.LAW,
             rst.loading_table(new.joints[joint], dof, after))]


def retarget(engine, settings, model):
    """A copy of ``engine`` with ``settings`` (from :func:`unused_differences`) applied and
    ``model`` as its built model's (the model whose values it now holds); ``engine`` is left as
    it was."""
    twin = copy.deepcopy(engine)
    forces = twin.forces
    for attribute, array, row, column, value in settings:
        table = getattr(forces, attribute)
        if array == "law":
            forces.pool.replace(int(table.i_par[row, column]), *value,
                                (forces.law_x, forces.law_y, forces.law_n))
        elif array == "i_par":
            table.i_par[row, column] = value
        else:
            forces.set_parameter(attribute, row, column, value)
    twin.built = dataclasses.replace(twin.built, model=model)
    return twin
