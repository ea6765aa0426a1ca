"""Option values checked in one place.

Settings are frozen dataclasses whose fields carry the types and the defaults (each defined once);
string options are ``Literal`` types. :func:`conform` checks a value against such a type (the
case-file reader checks every key with it), :func:`check_choices` checks an instance's
``Literal`` fields, and :func:`fields_of` lists the fields a case file may set.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path

from .errors import DlccError, brief

IN_FILES = "case_file"  # field metadata key: False keeps a field out of case files


@functools.cache
def type_hints(obj) -> dict:
    """``typing.get_type_hints`` of a class or function, evaluated once (settings are built per
    run and per study point; evaluating string annotations costs about 0.1 ms each time)."""
    return typing.get_type_hints(obj)


def literal_choices(hint) -> tuple | None:
    """The values of a ``Literal`` type (also inside ``X | None``), else None."""
    if typing.get_origin(hint) is typing.Literal:
        return typing.get_args(hint)
    if _is_union(hint):
        for arg in typing.get_args(hint):
            if (choices := literal_choices(arg)) is not None:
                return choices
    return None


def check_choices(instance, error: type[DlccError]) -> None:
    """Raise ``error`` naming the field and the valid values when a ``Literal`` field is off."""
    hints = type_hints(type(instance))
    for f in dataclasses.fields(instance):
        choices = literal_choices(hints[f.name])
        value = getattr(instance, f.name)
        if choices is not None and value is not None and value not in choices:
            raise error(f"{f.name} = {value!r} is not an option; choose one of "
                        f"{', '.join(map(str, choices))}")


def check_types(instance, error: type[DlccError], skip=()) -> None:
    """Raise ``error`` naming the field when a field's value is not of its annotated type
    (numbers finite, bools not numbers, ``Literal`` choices); ``skip``: fields not to check."""
    hints = type_hints(type(instance))
    for f in dataclasses.fields(instance):
        if f.name in skip:
            continue
        try:
            conform(getattr(instance, f.name), hints[f.name])
        except Mismatch as exc:
            raise error(f"{f.name}{exc.path and '.' + exc.path.lstrip('.')} must be "
                        f"{exc.expected}, got {brief(exc.value)}") from None


def fields_of(cls) -> dict:
    """{name: type} of a dataclass's fields that case files may set."""
    hints = type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.metadata.get(IN_FILES, True)}


def parameters_of(function, skip: Sequence[str] = ()) -> dict:
    """{name: type} of a function's keyword parameters (those with a default)."""
    import inspect

    hints = type_hints(function)
    return {name: hints[name] for name, p in inspect.signature(function).parameters.items()
            if p.default is not inspect.Parameter.empty and name not in skip}


def _is_union(hint) -> bool:
    return typing.get_origin(hint) in (typing.Union, types.UnionType)


def describe(hint) -> str:
    """A type as a user reads it: 'a number', 'a list of numbers', 'one of a, b'."""
    if dataclasses.is_dataclass(hint):
        return "a table"
    if hint is typing.Any:
        return "any value"
    if hint is float:
        return "a finite number"
    if hint is int:
        return "a whole number"
    if hint is bool:
        return "true or false"
    if hint in (str, Path):
        return "a string"
    if (choices := literal_choices(hint)) is not None:
        return "one of " + ", ".join(f'"{c}"' for c in choices)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if _is_union(hint):
        return " or ".join(dict.fromkeys(describe(a) for a in args if a is not type(None)))
    if _is_sequence(origin):
        if origin is tuple and args and args[-1] is not Ellipsis:
            return f"a list of {len(args)} ({', '.join(describe(a) for a in args)})"
        return f"a list of {_plural(describe(args[0]))}" if args else "a list"
    if _is_mapping(origin):
        return f"a table of {_plural(describe(args[1]))}" if args else "a table"
    return getattr(hint, "__name__", str(hint))


def _is_sequence(origin) -> bool:
    return isinstance(origin, type) and issubclass(origin, Sequence) and origin is not str


def _is_mapping(origin) -> bool:
    return isinstance(origin, type) and issubclass(origin, Mapping)


def _plural(text: str) -> str:
    """'a finite number' -> 'finite numbers'; 'a list of finite numbers' -> 'lists of finite
    numbers'; anything else ('one of ...', 'a list of 2 (...)') as 'items: ...'."""
    for single, plural in (("a finite number", "finite numbers"), ("a whole number",
                                                                    "whole numbers"),
                           ("a string", "strings"), ("true or false", "true/false values"),
                           ("a table", "tables"), ("any value", "values")):
        if text == single:
            return plural
    if text.startswith("a list of ") and "(" not in text:
        return "lists of " + text.removeprefix("a list of ")
    return f"items that are each {text}"


class Mismatch(Exception):
    """A value that does not conform to its type; ``path`` locates it inside the value."""

    def __init__(self, expected: str, value, path: str = ""):
        self.expected, self.value, self.path = expected, value, path
        super().__init__(f"must be {expected}, got {brief(value)}")


class UnknownKey(Mismatch):
    """A table with a key its dataclass does not have (``expected`` lists the valid keys), or
    without one it needs (``value`` is None)."""


def _conform_table(value, cls, path: str, stored: bool) -> dict:
    """A table checked against a dataclass's fields (returned as a dict, not an instance)."""
    if not isinstance(value, dict):
        raise Mismatch(f"a table of {', '.join(fields_of(cls))}", value, path)
    keys = fields_of(cls)
    out = {}
    for key, item in value.items():
        where = f"{path}.{key}" if path else key
        if key not in keys:
            if stored:  # a record of a newer writer: what this reader does not know is kept
                out[key] = item
                continue
            raise UnknownKey(", ".join(keys), key, where)
        out[key] = conform(item, keys[key], where, stored)
    for f in dataclasses.fields(cls):
        if f.name not in out and f.default is dataclasses.MISSING and (
                f.default_factory is dataclasses.MISSING):
            raise UnknownKey(f.name, None, f"{path}.{f.name}" if path else f.name)
    return out


NOT_FINITE = ("inf", "-inf", "nan")  # how records store non-finite floats (provenance.finite)
FLOAT_MAX = sys.float_info.max


def conform(value, hint, path: str = "", stored: bool = False):
    """``value`` checked against the type ``hint`` (numbers finite, bools not numbers, lengths of
    fixed tuples, tables against dataclasses); lists become tuples where the type says so.
    ``stored``: a record this package wrote, read back: a number may be non-finite (stored as
    "inf", "-inf" or "nan"), and a table may hold keys its dataclass does not know (kept as
    they are).
    Raises :class:`Mismatch`."""
    if hint is typing.Any:
        return value
    if dataclasses.is_dataclass(hint):
        return _conform_table(value, hint, path, stored)
    if _is_union(hint):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return conform(value, arg, path, stored)
            except Mismatch as exc:
                errors.append(exc)
        for exc in errors:
            if isinstance(exc, UnknownKey):
                raise exc
        deepest = max(errors, key=lambda e: len(e.path))
        if deepest.path != path:
            raise deepest
        raise Mismatch(describe(hint), value, path)
    if (choices := literal_choices(hint)) is not None:
        if value in choices and not isinstance(value, bool):
            return value
        raise Mismatch(describe(hint), value, path)
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise Mismatch("true or false", value, path)
    if hint is float:
        if isinstance(value, float) and (stored or math.isfinite(value)):
            return value
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) <= FLOAT_MAX:
            return float(value)  # (an integer of 400 digits is no float)
        if stored and value in NOT_FINITE:
            return float(value)
        raise Mismatch("a number" if stored else "a finite number", value, path)
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise Mismatch("a whole number", value, path)
    if hint in (str, Path):
        if isinstance(value, str):
            return value
        raise Mismatch("a string", value, path)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if _is_sequence(origin):
        if not isinstance(value, (list, tuple)):
            raise Mismatch(describe(hint), value, path)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise Mismatch(describe(hint), value, path)
            return tuple(conform(v, a, f"{path}[{i}]", stored)
                         for i, (v, a) in enumerate(zip(value, args)))
        item = args[0] if args else typing.Any
        items = [conform(v, item, f"{path}[{i}]", stored) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if _is_mapping(origin):
        if not isinstance(value, dict):
            raise Mismatch(describe(hint), value, path)
        key_type, item = args if args else (str, typing.Any)
        out = {}
        for k, v in value.items():
            out[conform(k, key_type, path, stored)] = conform(v, item, f"{path}.{k}" if path
                                                              else k, stored)
        return out
    raise TypeError(f"conform cannot check the type {hint!r}")  # a bug in a schema, not input
