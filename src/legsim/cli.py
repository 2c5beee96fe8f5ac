"""The ``legsim`` command: a thin shell over the public API.

Every expected problem (a bad model or scenario file, a bad value, an unstable run) is printed
as one line on stderr with exit status 2, and nothing is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import legsim
from legsim.model.quantity import Confidence
from legsim.scenario import builtin


def _run(args) -> int:
    model = legsim.load_model(args.model)
    scenario = builtin.load(args.scenario)
    result = legsim.simulate(model, scenario)
    from legsim.io.results import write_outputs

    out = write_outputs(result, args.out or Path("out") / scenario.name)
    rows = [("channel", "peak", "time (ms)")]
    for name in ("tibia_compression_N", "fibula_compression_N", "ankle_dorsiflexion_deg"):
        if name in result:
            i = int(result[name].argmax())
            rows.append((name, f"{result[name][i]:.1f}", f"{1e3 * result.time_s[i]:.2f}"))
    for row in rows:
        print(f"{row[0]:<28}{row[1]:>12}{row[2]:>12}")
    print(f"{result.solver['steps']} steps in {result.solver['wall_s']:.2f} s; wrote {out}")
    return 0


def _model(args) -> int:
    model = legsim.load_model(args.model)
    values = []

    def walk(node):
        if hasattr(node, "confidence") and hasattr(node, "source"):
            values.append(node)
        if hasattr(node, "__pydantic_fields__"):
            for name in type(node).model_fields:
                walk(getattr(node, name))
        elif isinstance(node, dict):
            for v in node.values():
                walk(v)
        elif isinstance(node, (list, tuple)):
            for v in node:
                walk(v)

    walk(model)
    print(f"{model.meta.name}: {len(model.bodies)} bodies, {len(model.joints)} joints")
    counts = {c.value: sum(1 for v in values if v.confidence is c) for c in Confidence}
    counts["unmarked"] = sum(1 for v in values if v.confidence is None)
    print("values by confidence: " + ", ".join(f"{k} {n}" for k, n in counts.items()))
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="legsim", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scenario file and write channels.csv, summary.json")
    run.add_argument("scenario", help="a built-in scenario name (legsim scenarios) or a TOML file")
    run.add_argument("--out", type=Path, help="output folder (default out/<scenario name>)")
    run.add_argument("--model", type=Path, help="model TOML file (default: the built-in leg)")
    run.set_defaults(func=_run)
    names = sub.add_parser("scenarios", help="list the built-in scenarios")
    names.set_defaults(func=lambda args: print("\n".join(builtin.names())) or 0)
    model = sub.add_parser("model", help="check a model file and count its values by confidence")
    model.add_argument("model", nargs="?", type=Path, help="model TOML file (default: built-in)")
    model.set_defaults(func=_model)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except (legsim.ModelError, legsim.ScenarioError, legsim.SimulationError) as exc:
        print(f"legsim: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
