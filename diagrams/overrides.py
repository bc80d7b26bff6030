"""Overrides laid over a loaded scenario: ``--set KEY.PATH=VALUE``, ``--scenario-text
YAML`` and every script's flags, which are sugar for them.

An override is a YAML overlay, read with Drake's ``yaml_load_typed(..., defaults=...)``
over the scenario so far, as the scenario files' ``base:`` overlays are: a field given
replaces the scenario's, a mapping merges field by field, a tagged kind of the same tag
merges and one of another tag starts from that kind's defaults. ``--set`` builds the
overlay from a dotted path: it walks the scenario's fields (a tagged kind keeps its tag,
so ``--set robot.base_yaw=0.1`` changes the arm, not the robot's kind) and names the
field it cannot find.

    Override.set("servo.gain=0.1")            # --set servo.gain=0.1
    Override.set("robot=!Gantry {}")          # --set 'robot=!Gantry {}': another kind
    Override.text("servo: {gain: 0.1}")       # --scenario-text 'servo: {gain: 0.1}'
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from dataclasses import dataclass

from pydrake.common.yaml import yaml_load, yaml_load_typed

_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")
#: The most YAML one scenario file or override may hold (the built-in files are a few kB;
#: PyYAML takes seconds per 100 kB of numbers, minutes for megabytes): refused unread.
MAX_YAML_BYTES = 64 * 1024
#: What Drake's YAML reader raises (or lets through from Python) on a value of the wrong
#: shape, e.g. a list where a mapping belongs.
YAML_SHAPE_ERRORS = (AssertionError, AttributeError, IndexError, KeyError, RuntimeError,
                     TypeError, ValueError)


def shape_error_text(error: Exception) -> str:
    """One line for what Drake's YAML reader raised on a value of the wrong shape."""
    detail = " ".join(str(error).split())
    if isinstance(error, AttributeError | IndexError | KeyError):  # Python's, not Drake's
        return "a value has the wrong shape for its field (e.g. a list or a number where a " \
               "mapping belongs)"
    if " " not in detail:  # Drake's reader can say as little as the bad value
        return f"{detail or 'a value'} has the wrong type or shape for that field"
    return detail


def yaml_size_problem(text: str, what: str) -> str | None:
    """Why ``text`` is too large to read as a scenario's YAML (None: it is not)."""
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_YAML_BYTES:
        return f"{what} has {size} bytes, more than a scenario holds ({MAX_YAML_BYTES})"
    return None


@dataclass(frozen=True)
class Override:
    """One overlay: YAML ``text``, or a ``key`` (dotted path) set to a YAML ``value``.
    ``origin`` names it in messages and in a run's record (what the user wrote)."""

    origin: str
    text_: str = ""
    key: str = ""
    value: str = ""

    @staticmethod
    def set(assignment: str, origin: str | None = None) -> Override:
        """``KEY.PATH=VALUE`` (VALUE is YAML: 0.1, [1, 2, 3], paper, !Gantry {})."""
        problem = yaml_size_problem(assignment, "--set")
        if problem:
            raise ValueError(problem)
        key, equals, value = assignment.partition("=")
        key = key.strip()
        if not equals or not _KEY.fullmatch(key) or not value.strip():
            raise ValueError(f"--set {assignment[:80]!r}: expected KEY.PATH=VALUE, e.g. "
                             "servo.gain=0.1")
        if any(ord(character) < 32 and character != "\t" for character in value):
            raise ValueError(f"--set {key}: the value must be one line (a second line "
                             "would set another key; a mapping goes in --scenario-text)")
        return Override(origin or f"--set {assignment}", key=key, value=value.strip())

    @staticmethod
    def text(text: str, origin: str = "--scenario-text") -> Override:
        """A YAML mapping laid over the scenario."""
        problem = yaml_size_problem(text, origin)
        if problem:
            raise ValueError(problem)
        return Override(origin, text_=text)

    def overlay(self, scenario) -> str:
        """The YAML overlay of this override on ``scenario`` (its kinds' tags kept)."""
        if not self.key:
            return self.text_
        lines, node, node_hint = [], scenario, None
        names = self.key.split(".")
        for depth, name in enumerate(names):
            hint = _field_hint(node, name)
            if hint is _MISSING:
                raise ValueError(f"{self.origin}: {_missing(names[:depth], node, node_hint, name)}")
            indent = "  " * depth
            if depth == len(names) - 1:
                lines.append(f"{indent}{name}: {self.value}")
                break
            child = getattr(node, name) if not isinstance(node, dict) else node.get(name)
            tag = _tag_of(child) if _is_union(hint) else ""
            lines.append(f"{indent}{name}:{' ' + tag if tag else ''}")
            node, node_hint = child, hint
        return "\n".join(lines) + "\n"


_MISSING = object()


def _field_hint(node, name: str):
    """The type of field ``name`` of ``node`` (None when unknown, e.g. a dict's key);
    ``_MISSING`` when ``node`` has no such field."""
    if isinstance(node, dict):
        return None
    if dataclasses.is_dataclass(node):
        hints = typing.get_type_hints(type(node))
        return hints.get(name, _MISSING) if name in {f.name for f in dataclasses.fields(
            node)} else _MISSING
    fields = getattr(type(node), "__fields__", None)  # Drake's C++ config structs
    if fields is not None:
        return next((field.type for field in fields if field.name == name), _MISSING)
    return _MISSING


def _missing(path: list[str], node, hint, name: str) -> str:
    """Why ``name`` is not a field of ``node`` (at ``path``), and which other kind of a
    tagged union has it."""
    where = ".".join(path) or "the scenario"
    if node is None:
        return f"{where} is null (not set in this scenario)"
    message = f"{where} is {_tag_of(node) or type(node).__name__}, which has no field {name!r}"
    if _is_union(hint):
        others = [f"!{kind.__name__}" for kind in typing.get_args(hint)
                  if kind is not type(None) and dataclasses.is_dataclass(kind)
                  and name in {f.name for f in dataclasses.fields(kind)}]
        if others:
            message += f" ({' and '.join(others)} has it: set {where} to that kind first)"
    return message


def _is_union(hint) -> bool:
    """A tagged union (two kinds or more): an overlay must name the current kind's tag."""
    if typing.get_origin(hint) not in (typing.Union, types.UnionType):
        return False
    return len([arg for arg in typing.get_args(hint) if arg is not type(None)]) > 1


def _tag_of(value) -> str:
    return "" if value is None or isinstance(value, dict) else f"!{type(value).__name__}"


def apply_overrides(scenario, overrides, schema: type):
    """``scenario`` with each override laid over it in order (not validated: the loader
    validates once, after all of them). A ValueError names the override that failed."""
    for override in overrides:
        text = override.overlay(scenario)
        try:
            overlay = yaml_load(data=text)
        except Exception as error:  # PyYAML's messages span several lines
            raise ValueError(f"{override.origin}: not valid YAML "
                             f"({' '.join(str(error).split())})") from None
        if not isinstance(overlay, dict):
            raise ValueError(f"{override.origin}: must be a YAML mapping (e.g. servo: "
                             "{gain: 0.1})")
        try:
            scenario = yaml_load_typed(schema=schema, data=text, defaults=scenario)
        except YAML_SHAPE_ERRORS as error:
            raise ValueError(f"{override.origin}: {shape_error_text(error)}") from None
    return scenario
