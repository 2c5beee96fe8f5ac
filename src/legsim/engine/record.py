"""Engine snapshots to raw channels: coordinates, load cells, element outputs, energies.

Names are the engine's (``knee_rotation_rad``, ``tibia_mid_force_z_N``,
``restraint_ankle_rotation_Nm``); the contract names of ``validation.md`` are derived from these
in :mod:`legsim.channels.leg`.

Load cells: force of the proximal part on the distal subtree and moment about the bracket, in the
bracket's site frame (z along the bone toward proximal, x anterior). A compressed bone reads a
negative Fz (the proximal part pushes the distal part distally), the same sign as a SAE J211
tibia load cell; the contract channels report compression positive.
"""

from __future__ import annotations

import numpy as np

from legsim.channels.result import Result
from legsim.engine.step import Engine
from legsim.forces import restraint as rst


def raw_result(engine: Engine, scenario: str, output_rate_hz: float) -> Result:
    """A :class:`Result` of the engine's snapshots with its raw channels."""
    if not engine.snapshots:
        raise ValueError("the engine recorded no samples")
    built = engine.built
    result = Result(scenario, engine.stacked("time"), output_rate_hz)
    qpos = engine.stacked("qpos")
    for dof in built.dofs.values():
        unit = "m" if dof.linear else "rad"
        result.add(f"{dof.mj_name}_{unit}", unit, qpos[:, dof.qpos],
                   f"coordinate of joint {dof.joint}, {dof.name}")
    sensor = engine.stacked("sensor")
    for cell in built.load_cells:
        for i, axis in enumerate("xyz"):
            result.add(f"{cell.channel}_force_{axis}_N", "N", sensor[:, cell.force_adr + i],
                       f"section force {axis} at the {cell.channel} bracket, on the distal part, "
                       "site frame (z proximal, x anterior)")
            result.add(f"{cell.channel}_moment_{axis}_Nm", "N m", sensor[:, cell.torque_adr + i],
                       f"section moment {axis} at the {cell.channel} bracket, site frame")
    out = engine.stacked("restraint")
    for row, name in enumerate(engine.forces.restraints.names):
        linear = name.endswith("_slide")
        unit = "N" if linear else "Nm"
        result.add(f"restraint_{name}_{unit}", "N" if linear else "N m",
                   out[:, row, rst.OUT_MOMENT],
                   "restraint force (elastic + damping), positive when it resists positive motion")
        if "cardan" in name:
            result.add(f"{name}_rad", "rad", out[:, row, rst.OUT_Q], "Cardan angle X-Y'-Z''")
    energy = engine.stacked("energy")
    result.add("kinetic_energy_J", "J", energy[:, 1], "kinetic energy of every body")
    result.add("gravity_potential_energy_J", "J", energy[:, 0], "gravity potential energy")
    stored = np.zeros(len(result.time_s))
    dissipated = np.zeros(len(result.time_s))
    for family, table in engine.forces.families():
        fam = engine.stacked(family)
        stored += fam[:, :, table.OUT_STORED_COLUMN].sum(axis=1)
        dissipated += fam[:, :, table.OUT_DISSIPATED_COLUMN].sum(axis=1)
    result.add("element_stored_energy_J", "J", stored, "elastic energy stored in all elements")
    result.add("element_dissipated_energy_J", "J", dissipated,
               "energy dissipated so far by all elements (damping, hysteresis, friction)")
    result.solver.update(time_step_s=engine.dt, steps=engine.steps, wall_s=engine.wall_s)
    return result
