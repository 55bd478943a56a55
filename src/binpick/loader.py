"""Strict YAML <-> dataclass loading of scenarios.

Loading rejects unknown keys, wrong types and out-of-range values with a
ScenarioError that names the offending field by its dotted path (for example
``scene.objects.count``). Angles are radians in code; YAML may write
``!Rpy {deg: [r, p, y]}``.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from pathlib import Path
from typing import Any, Literal

import yaml

from binpick.errors import ScenarioError
from binpick.io import write_text
from binpick.spec.checks import short
from binpick.spec.scenario import Scenario
from binpick.yamlfile import DataLoader, load_yaml

MAX_INT = 2**63 - 1
# A number in exponent form without a dot (1e-3, 2E5): PyYAML follows YAML 1.1 and keeps
# it a string; a float field takes it as the number it plainly is.
_YAML11_FLOAT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def _rpy_constructor(loader: yaml.SafeLoader, node: yaml.Node) -> list[float]:
    if not isinstance(node, yaml.MappingNode):
        raise ScenarioError(f"!Rpy needs a mapping with a 'deg' or 'rad' list, got "
                            f"{short(node.value)} (line {node.start_mark.line + 1})")
    data = loader.construct_mapping(node, deep=True)
    key = "deg" if "deg" in data else "rad" if "rad" in data else None
    if key is None:
        raise ScenarioError(f"!Rpy needs a 'deg' or 'rad' list, got keys {short(sorted(data))}")
    values = data[key]
    if not (isinstance(values, list) and len(values) == 3
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)):
        raise ScenarioError(f"!Rpy {key}: {short(values)}; expected a list of 3 numbers")
    return [math.radians(v) if key == "deg" else float(v) for v in values]


class _Loader(DataLoader):
    pass


_Loader.add_constructor("!Rpy", _rpy_constructor)


def from_dict(cls: type, data: Any, path: str = ""):
    """Build dataclass ``cls`` from plain data, strictly.

    Unknown keys and wrong types raise ScenarioError naming the dotted path.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{path or 'scenario'}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{path}." if path else ""
        raise ScenarioError(
            f"unknown key(s) {', '.join(where + k for k in unknown)}; "
            f"allowed: {', '.join(sorted(fields))}"
        )
    kwargs = {}
    for key, value in data.items():
        kwargs[key] = _coerce(hints[key], value, f"{path}.{key}" if path else key)
    return cls(**kwargs)


def _coerce(tp: Any, value: Any, path: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, path)
    if origin is Literal:
        if value not in args:
            raise ScenarioError(f"{path}={short(value)}; expected one of "
                                f"{', '.join(map(repr, args))}")
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(arg, value, path)
            except ScenarioError as e:
                errors.append(str(e))
        raise ScenarioError("; ".join(errors))
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ScenarioError(f"{path}={short(value)}; expected a list")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(f"{path}={short(value)}; expected a list of {len(args)} values")
        return tuple(_coerce(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if origin is dict:
        if not isinstance(value, dict):
            raise ScenarioError(f"{path}={short(value)}; expected a mapping")
        return {
            _coerce(args[0], k, path): _coerce(args[1], v, f"{path}.{k}") for k, v in value.items()
        }
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{path}={short(value)}; expected true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{path}={short(value)}; expected an integer")
        if abs(value) > MAX_INT:  # beyond what numpy and Drake take (no OverflowError later)
            raise ScenarioError(f"{path}={short(value)}; expected an integer of at most "
                                f"{MAX_INT} in size")
        return value
    if tp is float:
        if isinstance(value, str) and _YAML11_FLOAT.fullmatch(value.strip()):
            return float(value)  # YAML 1.1 reads 1e-3 (no dot) as a string
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"{path}={short(value)}; expected a number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{path}={short(value)}; expected a string")
        return value
    raise ScenarioError(f"{path}: unsupported field type {tp}")  # a schema bug, not user input


def to_dict(obj: Any) -> Any:
    """Plain-data form of a dataclass tree (tuples become lists)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple | list):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def load_scenario(source: str | Path | dict) -> Scenario:
    """Load and validate a scenario from a YAML path, a YAML string, or a dict.

    A bare name such as ``"clutter_3d"`` refers to ``scenarios/<name>.yaml``
    shipped with the project.
    """
    if isinstance(source, dict):
        data = source
    else:
        text = _read_scenario_text(source)
        data = load_yaml(text, f"scenario {short(str(source))}", _Loader)
        if data is None:
            data = {}
    return from_dict(Scenario, data).validate()


def scenario_dirs() -> list[Path]:
    """Folders searched for named scenarios: the project's ``scenarios/``."""
    here = Path(__file__).resolve()
    return [p / "scenarios" for p in here.parents[:3] if (p / "scenarios").is_dir()]


def _read_scenario_text(source: str | Path) -> str:
    if isinstance(source, str) and "\n" in source:
        return source  # inline YAML text, never a path
    path = Path(source)
    if path.suffix not in (".yaml", ".yml") and not path.exists():
        for d in scenario_dirs():
            candidate = d / f"{source}.yaml"
            if candidate.exists():
                path = candidate
                break
        else:
            if ":" in str(source):
                return str(source)  # inline one-line YAML text
            names = sorted(p.stem for d in scenario_dirs() for p in d.glob("*.yaml"))
            raise ScenarioError(
                f"scenario {source!r} not found; expected a YAML path or one of: {', '.join(names)}"
            )
    try:
        return path.read_text()
    except OSError as e:
        raise ScenarioError(f"scenario {str(path)!r} cannot be read: {e.strerror}") from None


TUNE_DIR = "tune"  # tuning tasks: scenarios/tune/<name>.yaml


def task_names() -> list[str]:
    """The shipped tuning tasks."""
    return sorted(p.stem for d in scenario_dirs() for p in (d / TUNE_DIR).glob("*.yaml"))


def load_task(source: str | Path):
    """Load and validate a tuning task (``spec.tuning.TuneTask``) from a YAML path or the
    name of a shipped task (``scenarios/tune/<name>.yaml``)."""
    from binpick.spec.tuning import TuneTask

    path = Path(source)
    if path.suffix not in (".yaml", ".yml") and not path.exists():
        found = [d / TUNE_DIR / f"{source}.yaml" for d in scenario_dirs()
                 if (d / TUNE_DIR / f"{source}.yaml").exists()]
        if not found:
            raise ScenarioError(f"tuning task {str(source)!r} not found; expected a YAML path "
                                f"or one of: {', '.join(task_names())}")
        path = found[0]
    try:
        text = path.read_text()
    except OSError as e:
        raise ScenarioError(f"tuning task {str(path)!r} cannot be read: {e.strerror}") from None
    data = load_yaml(text, f"tuning task {short(str(source))}", _Loader)
    if not isinstance(data, dict):
        raise ScenarioError(f"tuning task {str(path)!r}: expected a mapping of the task's "
                            "fields (name, bodies, target, parameters, ...)")
    return from_dict(TuneTask, data).validate()


def dump_scenario(scenario: Scenario, path: str | Path | None = None) -> str:
    """YAML text of ``scenario``; also written to ``path`` when given."""
    text = yaml.safe_dump(to_dict(scenario), sort_keys=False)
    if path is not None:
        write_text(path, text)
    return text


def replace_path(obj, path: str, value):
    """dataclasses.replace along a dotted path, e.g. ('scene.objects.count', 20);
    ``name[*]`` stands for every element of the tuple ``name``, e.g.
    ('perception.rig.cameras[*].width', 320)."""
    head, _, rest = path.partition(".")
    if head.endswith("[*]") and rest:
        name = head[:-3]
        return dataclasses.replace(obj, **{name: tuple(replace_path(x, rest, value)
                                                       for x in getattr(obj, name))})
    if not rest:
        return dataclasses.replace(obj, **{head: value})
    return dataclasses.replace(obj, **{head: replace_path(getattr(obj, head), rest, value)})
