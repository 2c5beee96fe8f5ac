"""The energy balance of a run, from its channels.

From t = 0 on::

    kinetic + gravity potential + stored elastic + dissipated
        = its value at t = 0 + work of the footplate + work of the rig loads (harness, bracing)

The footplate's work is the integral of the contact forces on the foot times the plate velocity
(trapezoids at the output rate). ``energy_error`` is the largest residual relative to the total
footplate work.
"""

from __future__ import annotations

import numpy as np

from legsim.channels.result import Result

PLANTAR = ("heel", "mt1", "mt5")


def _integral(t, y):
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


def energy_balance(result: Result) -> dict:
    """Residual history and ``energy_error`` (nan when there is no footplate work)."""
    t = result.time_s
    after = t >= -1e-12
    if not np.any(after) or "footplate_velocity_x_m_s" not in result:
        return {"energy_error": float("nan")}
    power = np.zeros_like(t)
    for name in PLANTAR:
        if f"contact_{name}_plate_load_x_N" in result:
            for axis in "xyz":
                power -= (result[f"contact_{name}_plate_load_{axis}_N"]
                          * result[f"footplate_velocity_{axis}_m_s"])
    plate_work = _integral(t, np.where(after, power, 0.0))
    rig_work = sum((result[n] for n in result.names() if n.startswith("rig_")
                    and n.endswith("_work_J")), np.zeros_like(t))
    total = (result["kinetic_energy_J"] + result["gravity_potential_energy_J"]
             + result["element_stored_energy_J"] + result["element_dissipated_energy_J"])
    i0 = int(np.argmax(after))
    residual = (total - total[i0]) - (plate_work - plate_work[i0]) - (rig_work - rig_work[i0])
    scale = float(np.max(np.abs(plate_work[after])))
    error = float(np.max(np.abs(residual[after])) / scale) if scale > 0 else float("nan")
    return {"energy_error": error, "residual_J": residual, "footplate_work_J": plate_work}
