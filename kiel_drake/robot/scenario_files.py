"""Layered, typed scenario files: the shipped defaults, the user's file, ``--set`` overrides.

As in the manipulation course's station (``manipulation/station.py``), a scenario is a
dataclass read with Drake's ``yaml_load_typed``; each layer overrides only the fields it
names (nested dataclasses merge field by field, lists are replaced whole)::

    scenario = load_layered(ArrangeScenario, defaults=ArrangeScenario(),
                            files=[models/scenarios/arrange.yaml, "mine.yaml"],
                            overrides=["relations[0].relative=[0.1, 0.0, 1.57]"])

Before Drake sees a file, its YAML is walked against the schema so that an unknown field
or a value of the wrong type is reported with the file and the field's full path, in one
line (:class:`~kiel_drake.robot.station.ScenarioError`, a ``ValueError``). Finally the
schema's own ``validate(where)`` (if it has one) checks ranges and consistency before any
simulation starts.

Overrides are ``path=value``; ``path`` is dotted field names with ``[i]`` list indices
(``objects[1].pose``), ``value`` is YAML (``0.3``, ``[0.6, 0.0, 1.2]``, ``true``, ``name``).
"""

from __future__ import annotations

import copy
import dataclasses
import re
import types
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydrake.common.yaml import yaml_load_typed

from kiel_drake.robot.station import ScenarioError

__all__ = ["load_layered", "read_scenario_text", "apply_override", "parse_override",
           "validate_tree"]

T = TypeVar("T")

_OVERRIDE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*(?:\[\d+\])*(?:\.[A-Za-z_][A-Za-z0-9_]*"
                       r"(?:\[\d+\])*)*)\s*=(.*)$", re.S)
_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


class _AnyTagLoader(yaml.SafeLoader):
    """A YAML loader that accepts Drake's tags (``!FocalLength`` …) as plain values."""


def _any_tag(loader: yaml.SafeLoader, suffix: str, node: yaml.Node) -> Any:
    if isinstance(node, yaml.MappingNode):
        return loader.construct_mapping(node, deep=True)
    if isinstance(node, yaml.SequenceNode):
        return loader.construct_sequence(node, deep=True)
    return loader.construct_scalar(node)


_AnyTagLoader.add_multi_constructor("!", _any_tag)


def read_scenario_text(path: str | Path) -> str:
    """The text of scenario file ``path``; :class:`ScenarioError` if it is missing, a
    folder, unreadable or empty."""
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(f"scenario file {path} is a directory, not a file")
    if not path.is_file():
        raise ScenarioError(f"scenario file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(f"cannot read scenario file {path}: {err}") from None
    if not text.strip():
        raise ScenarioError(f"{path}: the scenario file is empty")
    return text


def _is_record(hint: Any) -> bool:
    """A dataclass, or one of Drake's bound schema classes (they list ``__fields__``)."""
    return dataclasses.is_dataclass(hint) or (isinstance(hint, type)
                                              and hasattr(hint, "__fields__"))


def _hints(cls: type) -> dict[str, Any]:
    if not dataclasses.is_dataclass(cls):
        return {f.name: f.type for f in getattr(cls, "__fields__", ())}
    try:
        return typing.get_type_hints(cls)
    except Exception:  # unresolved forward references: fall back to raw annotations
        return {f.name: f.type for f in dataclasses.fields(cls)}


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _check(value: Any, hint: Any, where: str, field: str) -> None:
    """Walk parsed YAML ``value`` against type ``hint``; raise naming ``field``."""
    origin = typing.get_origin(hint)
    if hint is Any or hint is None:
        return
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(hint)
        if value is None and type(None) in options:
            return
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                _check(value, option, where, field)
                return
            except ScenarioError as err:
                errors.append(err)
        raise errors[0]
    if _is_record(hint):
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: field '{field}': expected a mapping of "
                                f"{hint.__name__} fields, got {_describe(value)}")
        hints = _hints(hint)
        for key, sub in value.items():
            if key not in hints:
                known = ", ".join(hints)
                raise ScenarioError(f"{where}: field '{field + '.' if field else ''}{key}' is "
                                    f"unknown (known here: {known})")
            _check(sub, hints[key], where, f"{field + '.' if field else ''}{key}")
        return
    if origin in (list, Sequence, tuple):
        if not isinstance(value, list):
            raise ScenarioError(f"{where}: field '{field}': expected a list, got "
                                f"{_describe(value)}")
        args = typing.get_args(hint)
        if args:
            item = args[0]
            for k, sub in enumerate(value):
                _check(sub, item, where, f"{field}[{k}]")
        return
    if origin is dict:
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: field '{field}': expected a mapping, got "
                                f"{_describe(value)}")
        args = typing.get_args(hint)
        if len(args) == 2:
            for key, sub in value.items():
                _check(sub, args[1], where, f"{field}.{key}")
        return
    if hint is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: field '{field}': expected true or false, got "
                                f"{_describe(value)}")
        return
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: field '{field}': expected an integer, got "
                                f"{_describe(value)}")
        return
    if hint is float:
        if isinstance(value, str):
            try:  # PyYAML reads 1e-3 as a string; Drake's parser reads it as a number
                float(value)
                return
            except ValueError:
                pass
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{where}: field '{field}': expected a number, got "
                                f"{_describe(value)}")
        return
    if hint is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: field '{field}': expected a string, got "
                                f"{_describe(value)}")
        return
    # Anything else (Drake's numpy-valued fields, ...): Drake checks it.


def _first_line(err: Exception) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def _load_text(schema: type[T], text: str, defaults: T, where: str) -> T:
    try:
        data = yaml.load(text, Loader=_AnyTagLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        at = f" (line {mark.line + 1})" if mark is not None else ""
        problem = getattr(err, "problem", None) or _first_line(err)
        raise ScenarioError(f"{where}: malformed YAML{at}: {problem}") from None
    if data is None:
        raise ScenarioError(f"{where}: the scenario is empty")
    _check(data, schema, where, "")
    try:
        return yaml_load_typed(schema=schema, data=text, defaults=defaults)
    except Exception as err:  # Drake's RuntimeError carries a long, multi-line message
        raise ScenarioError(f"{where}: malformed scenario: {_first_line(err)}") from None


def parse_override(text: str) -> tuple[list[str | int], Any]:
    """``"objects[1].pose=[0.6, 0, 0]"`` → (``["objects", 1, "pose"]``, ``[0.6, 0, 0]``)."""
    match = _OVERRIDE.match(text or "")
    if match is None:
        raise ScenarioError(f"--set {text!r}: expected key=value, e.g. time_step=0.001 or "
                            "objects[0].pose=[0.6,0,0]")
    path = [name if name else int(index) for name, index in _STEP.findall(match.group(1))]
    try:
        value = yaml.safe_load(match.group(2)) if match.group(2).strip() else ""
    except yaml.YAMLError:
        raise ScenarioError(f"--set {text!r}: the value is not valid YAML") from None
    return path, value


def _hint_of(obj: Any, name: str) -> Any:
    if not _is_record(type(obj)):
        return Any
    return _hints(type(obj)).get(name, Any)


def apply_override(scenario: T, text: str) -> T:
    """A copy of ``scenario`` with one ``path=value`` override applied (type-checked)."""
    path, value = parse_override(text)
    scenario = copy.deepcopy(scenario)
    where = f"--set {text.split('=', 1)[0].strip()}"
    parent: Any = None
    node: Any = scenario
    hint: Any = type(scenario)
    for k, step in enumerate(path):
        parent = node
        shown = "".join(f"[{s}]" if isinstance(s, int) else f".{s}" for s in path[:k + 1])
        shown = shown.lstrip(".")
        if isinstance(step, int):
            if not isinstance(node, list) or not -len(node) <= step < len(node):
                size = len(node) if isinstance(node, list) else 0
                raise ScenarioError(f"{where}: '{shown}' is out of range (the list has {size} "
                                    "items)")
            args = typing.get_args(hint)
            hint = args[0] if args else Any
            node = node[step]
        else:
            if not _is_record(type(node)) or step not in _hints(type(node)):
                known = ", ".join(_hints(type(node))) if _is_record(type(node)) else ""
                raise ScenarioError(f"{where}: field '{shown}' is unknown"
                                    + (f" (known here: {known})" if known else ""))
            hint = _hint_of(node, step)
            node = getattr(node, step)
    last = path[-1]
    if _is_record(type(node)) and isinstance(value, dict):
        text_value = yaml.safe_dump(value, default_flow_style=False)
        _check(value, type(node), where, "")
        try:
            new = yaml_load_typed(schema=type(node), data=text_value, defaults=node)
        except Exception as err:
            raise ScenarioError(f"{where}: {_first_line(err)}") from None
    else:
        _check(value, hint, "--set", ".".join(str(s) for s in path))
        new = float(value) if hint is float and isinstance(value, (int, str)) else value
        if hint is not Any and typing.get_origin(hint) in (list,) and value is not None:
            item = (typing.get_args(hint) or (Any,))[0]
            if item is float:
                new = [float(v) for v in value]
            elif typing.get_origin(item) is list and (typing.get_args(item) or (Any,))[0] is float:
                new = [[float(v) for v in row] for row in value]
    if isinstance(last, int):
        parent[last] = new
    elif parent is None:
        raise ScenarioError(f"{where}: nothing to set")
    else:
        setattr(parent, last, new)
    return scenario


def load_layered(schema: type[T], *, defaults: T, files: Sequence[str | Path] = (),
                 overrides: Sequence[str] = ()) -> T:
    """``defaults``, then each of ``files`` (later ones win), then ``overrides``; then the
    schema's ``validate(where)`` when it has one. Raises :class:`ScenarioError`."""
    scenario = copy.deepcopy(defaults)
    where = "scenario defaults"
    for path in files:
        text = read_scenario_text(path)
        where = str(path)
        scenario = _load_text(schema, text, scenario, where)
    for text in overrides:
        scenario = apply_override(scenario, text)
        where = f"{where} with --set {', '.join(overrides)}"
    where = str(files[-1]) if files else "scenario"
    if overrides:
        where += f" (with --set {', '.join(overrides)})"
    validate_tree(scenario, where)
    return scenario


def validate_tree(scenario: Any, where: str) -> None:
    """Call ``validate(where, prefix=...)`` on every nested record of ``scenario`` that has
    one (depth first, e.g. the station inside a behaviour's scenario), then the scenario's
    own ``validate(where)``."""

    def visit(node: Any, path: str) -> None:
        if isinstance(node, list):
            for k, item in enumerate(node):
                visit(item, f"{path}[{k}]")
            return
        if not dataclasses.is_dataclass(node):
            return
        for f in dataclasses.fields(node):
            visit(getattr(node, f.name), f"{path}.{f.name}" if path else f.name)
        validate = getattr(node, "validate", None)
        if path and callable(validate):
            validate(where, prefix=f"{path}.")

    visit(scenario, "")
    validate = getattr(scenario, "validate", None)
    if callable(validate):
        validate(where)
