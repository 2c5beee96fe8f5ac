"""Dotted paths into a scenario: checking that they name a key, and setting them.

``knee.initial_flexion_deg`` is a key of the scenario as its schema accepts it; the path may
name a table the base scenario lacks (``solver.time_step_s``), which is then created.
``model_overrides.<model path>`` reaches the model file: the rest of the path is one key of the
scenario's ``[model_overrides]`` table and must name a value of the model file.
"""

from __future__ import annotations

import copy
import types
import typing
from collections.abc import Sequence

from pydantic import BaseModel

from legsim.scenario.schema import Scenario, ScenarioError

#: first key of a path that reaches the model file
OVERRIDES = "model_overrides"


def apply_point(scenario: dict, parameters: Sequence[str], values: Sequence) -> dict:
    """The scenario dict with each dotted path set to its value (a new dict)."""
    data = copy.deepcopy(scenario)
    for path, value in zip(parameters, values, strict=True):
        if path.startswith(OVERRIDES + "."):
            data.setdefault(OVERRIDES, {})[path[len(OVERRIDES) + 1:]] = value
            continue
        node = data
        *tables, last = path.split(".")
        for key in tables:
            node = node.setdefault(key, {})
            if not isinstance(node, dict):
                raise ScenarioError(f"{path}: {key} is a value, not a table")
        node[last] = value
    return data


def _field_models(annotation) -> list[type[BaseModel]]:
    """The pydantic models a field's annotation can hold (through unions and Annotated)."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType, typing.Annotated):
        args = typing.get_args(annotation)
        return [m for a in (args[:1] if origin is typing.Annotated else args)
                for m in _field_models(a)]
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return []


def _schema_has(cls: type[BaseModel], keys: list[str]) -> bool:
    field = cls.model_fields.get(keys[0])
    if field is None:
        return False
    if len(keys) == 1:
        return True
    if typing.get_origin(field.annotation) is dict:
        return True  # a free-form table: its keys are checked when the point is validated
    return any(_schema_has(m, keys[1:]) for m in _field_models(field.annotation))


def check_path(path: str, model_data: dict) -> None:
    """Raise ValueError unless ``path`` names a scenario key or a value of the model file.

    ``model_data`` is the model file's content (parsed TOML).
    """
    keys = path.split(".")
    if not all(keys):
        raise ValueError(f'parameters."{path}": empty key in the dotted path')
    if keys[0] == OVERRIDES:
        if len(keys) == 1:
            raise ValueError(f'parameters."{path}": name a model value after {OVERRIDES}.')
        node = model_data
        for i, key in enumerate(keys[1:]):
            if not isinstance(node, dict) or key not in node:
                raise ValueError(f'parameters."{path}": the model file has no key '
                                 f"{'.'.join(keys[1:i + 2])!r}")
            node = node[key]
        if isinstance(node, dict) and "value" not in node:
            raise ValueError(f'parameters."{path}": is a table of the model file; name one of '
                             f"its keys ({', '.join(node)})")
    elif not _schema_has(Scenario, keys):
        raise ValueError(f'parameters."{path}": the scenario has no key {path!r} '
                         "(check its spelling against the scenario file's documentation)")


def flatten(table: dict, prefix: str = "") -> dict:
    """A ``[parameters]`` table with TOML's dotted keys joined back into one path each.

    A table holding ``min`` or ``max`` is a range (a leaf); any other table is descended.
    """
    out = {}
    for key, spec in table.items():
        path = f"{prefix}{key}"
        if isinstance(spec, dict) and not ({"min", "max"} & set(spec)):
            out.update(flatten(spec, path + "."))
        else:
            out[path] = spec
    return out
