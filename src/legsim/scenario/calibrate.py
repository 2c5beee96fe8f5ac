"""Calibrate the built-in validation scenarios: plate pitch, harness preload, intrusion pulse.

Run:  python -m legsim.scenario.calibrate [NAME ...] [--write]

Per condition, with the model's one tissue set and one rig (nothing of the model is changed):

1. **positioning**: the footplate pitch ``rotation_y_deg`` so that the ankle sits at the
   condition's flexion at t = 0 after the preload has settled (validation.md: a plate normal to
   the tibia leaves a flexed foot on heel or ball alone), and ``preload.harness_N`` so that the
   tibia carries 350 N over -10...0 ms (the paper: the ankle compressed to half body weight);
2. **pulse**: velocity and stroke of the parametric pulse (rise time fixed per condition) so
   that the footplate force shows the condition's nominal peak and onset rate.

``--write`` stores the values in the scenario files, with the residuals in a comment.
"""

from __future__ import annotations

import argparse
import copy
import math
import re

import numpy as np
from scipy.optimize import least_squares

from legsim.channels import metrics
from legsim.model.loader import load_model, read_toml
from legsim.scenario import builtin
from legsim.scenario.run import prepare, simulate
from legsim.scenario.schema import scenario_from_dict

#: (peak footplate force [N], onset rate [N/s], ankle flexion at t = 0 [deg], pulse rise [ms])
TARGETS = {
    "low-force-dorsiflexed": (3000.0, 750e3, 10.0, 1.0),
    "high-force-plantarflexed": (6000.0, 600e3, -10.0, 3.0),
}
TIBIA_PRELOAD_N = 350.0


def _with(base: dict, **changes) -> dict:
    data = copy.deepcopy(base)
    for path, value in changes.items():
        node = data
        *head, last = path.split("__")
        for key in head:
            node = node.setdefault(key, {})
        node[last] = value
    return data


def position(model, base: dict, flexion_deg: float, iterations: int = 5):
    """Pitch and harness force for the ankle angle and the tibia preload at t = 0."""
    pitch = base["footplate"]["rotation_y_deg"]
    harness = base["preload"]["harness_N"]
    slope = -1.5  # d(ankle dorsiflexion)/d(pitch), refined by secant steps
    previous = None
    for _ in range(iterations):
        harness_used = harness
        data = _with(base, footplate__rotation_y_deg=pitch, preload__harness_N=harness,
                     duration_ms=0.2)
        r = simulate(model, scenario_from_dict(data))
        ankle = metrics.preload_level(r.time_s, r["ankle_dorsiflexion_deg"])
        tibia = metrics.preload_level(r.time_s, r["tibia_compression_N"])
        if previous is not None and abs(pitch - previous[0]) > 1e-6:
            slope = (ankle - previous[1]) / (pitch - previous[0])
        previous = (pitch, ankle)
        if abs(ankle - flexion_deg) < 0.05 and abs(tibia - TIBIA_PRELOAD_N) < 2.0:
            break
        pitch -= (ankle - flexion_deg) / slope  # + pitch conforms a plantarflexed foot
        harness *= TIBIA_PRELOAD_N / tibia
    return round(previous[0], 3), round(harness_used, 1), ankle, tibia


def plate_measures(result):
    """(peak, onset rate [N/s]) of the footplate force, from the preload level."""
    t, f = result.time_s, result["footplate_force_N"]
    preload = metrics.preload_level(t, f)
    rate, _, _ = metrics.onset_rate(t, f, preload)
    return metrics.peak(t, f)[0], rate


def fit_pulse(model, base: dict, peak_n: float, rate: float, rise_ms: float):
    """Velocity and stroke of the pulse for the peak force and onset rate."""
    prepared = prepare(model, scenario_from_dict(base))

    def stroke_of(x):  # the stroke is the two ramps (V x rise) plus a free hold distance
        return math.exp(x[0]) * rise_ms + math.exp(x[1])

    def measure(x):
        v = math.exp(x[0])
        pulse = {"velocity_m_s": v, "rise_ms": rise_ms, "stroke_mm": stroke_of(x)}
        data = _with(base, footplate__pulse=pulse)
        return plate_measures(simulate(model, scenario_from_dict(data), prepared))

    def residual(x):
        got_peak, got_rate = measure(x)
        return [got_peak / peak_n - 1.0, got_rate / rate - 1.0]

    # a coarse scan first: the response is not smooth everywhere (contact onset, bottoming)
    grid = [(math.log(v), math.log(hold)) for v in (0.8, 1.2, 1.6, 2.0, 2.5)
            for hold in (1.0, 2.5, 5.0, 8.0)]
    scores = [np.sum(np.square(residual(x))) for x in grid]
    x0 = grid[int(np.argmin(scores))]
    fit = least_squares(residual, x0, bounds=([math.log(0.2), math.log(0.01)],
                                              [math.log(8.0), math.log(70.0)]),
                        diff_step=0.02, xtol=1e-4, ftol=1e-4, max_nfev=40)
    v, stroke = math.exp(fit.x[0]), stroke_of(fit.x)
    v = round(v, 4)
    stroke = math.ceil(max(stroke, v * rise_ms) * 1e3) / 1e3  # rounded up: the ramps must fit
    return v, stroke, fit.fun


def calibrate(name: str):
    """Calibrated values and residuals of one built-in condition."""
    peak_n, rate, flexion, rise_ms = TARGETS[name]
    model = load_model()
    base = read_toml(builtin.path(name))
    pitch, harness, ankle, tibia = position(model, base, flexion)
    base = _with(base, footplate__rotation_y_deg=pitch, preload__harness_N=harness)
    v, stroke, res = fit_pulse(model, base, peak_n, rate, rise_ms)
    return {"rotation_y_deg": pitch, "harness_N": harness, "velocity_m_s": v,
            "rise_ms": rise_ms, "stroke_mm": stroke, "ankle_at_0_deg": ankle,
            "tibia_preload_N": tibia, "peak_residual": res[0], "rate_residual": res[1]}


def write(name: str, values: dict) -> None:
    """Store calibrated values in the built-in scenario file (value lines only)."""
    path = builtin.path(name)
    text = path.read_text()
    for key in ("rotation_y_deg", "harness_N", "velocity_m_s", "rise_ms", "stroke_mm"):
        text, count = re.subn(rf"^({key} = )[-0-9.eE+]+", rf"\g<1>{values[key]}", text,
                              flags=re.MULTILINE)
        if count != 1:
            raise ValueError(f"{path.name}: expected one {key} line, found {count}")
    note = (f"# calibrated by python -m legsim.scenario.calibrate: peak residual "
            f"{100 * values['peak_residual']:+.2f} %, onset-rate residual "
            f"{100 * values['rate_residual']:+.2f} %, ankle at t = 0 "
            f"{values['ankle_at_0_deg']:.2f} deg, tibia preload {values['tibia_preload_N']:.1f} N")
    text = re.sub(r"^# calibrated by python -m legsim.scenario.calibrate.*\n", "", text, flags=re.MULTILINE)
    text = text.replace("[footplate.pulse]", note + "\n[footplate.pulse]", 1)
    path.write_text(text)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", default=list(TARGETS), choices=list(TARGETS) + [[]])
    p.add_argument("--write", action="store_true", help="store the result in the scenario files")
    args = p.parse_args(argv)
    for name in args.names or list(TARGETS):
        values = calibrate(name)
        print(name, {k: (round(v, 4) if isinstance(v, float) else v) for k, v in values.items()},
              flush=True)
        if args.write:
            write(name, values)


if __name__ == "__main__":
    main()
