"""Parameter files read into frozen dataclasses, strictly: every key is a field and every field a key.

Gains and thresholds are data (DESIGN.md), and a results table states them. A key the code does not know is a
typo the run would quietly ignore, and a missing one a value the code would make up: both are errors that name
the key and the file. Keys that start with "_" are comments (``"_why": ...``).

Values keep their JSON form except where the field's type says otherwise: lists become tuples for tuple fields,
objects become the dataclass of a dataclass field. Numbers are not converted (an int in a float field stays an
int), so a value in the file is the value the code computes with.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


class ParamsError(ValueError):
    """A parameters file that does not fit its dataclass: a key unknown or missing, or a value of the wrong kind."""


def read_json(path: Path | str) -> Any:
    """The JSON of a parameters file; a syntax error names the file and line."""
    try:
        return json.loads(Path(path).read_text())
    except json.JSONDecodeError as e:
        raise ParamsError(f"{path}:{e.lineno}: not JSON: {e.msg}") from None


def load(cls: type[T], path: Path | str) -> T:
    """The dataclass ``cls`` of a whole parameters file."""
    return typed(cls, read_json(path), path)


def typed(cls: type[T], raw: Any, file: Path | str, where: str = "") -> T:
    """The dataclass ``cls`` of one JSON object of ``file`` (``where``: its dotted key there, for errors)."""
    if not isinstance(raw, dict):
        raise ParamsError(f"{file}: {where or 'the file'} must be an object of {cls.__name__}'s keys, "
                          f"not {type(raw).__name__}")
    names = [f.name for f in dataclasses.fields(cls)]
    keys = {k: v for k, v in raw.items() if not k.startswith("_")}
    for k in keys:
        if k not in names:
            raise ParamsError(f"{file}: unknown key {_dotted(where, k)!r} ({cls.__name__} has: {', '.join(names)})")
    for n in names:
        if n not in keys:
            raise ParamsError(f"{file}: missing key {_dotted(where, n)!r} ({cls.__name__} needs every one of: "
                              f"{', '.join(names)})")
    hints = typing.get_type_hints(cls)
    return cls(**{n: _value(hints[n], keys[n], file, _dotted(where, n)) for n in names})


def _dotted(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _value(hint: Any, v: Any, file: Path | str, where: str) -> Any:
    """``v`` as a field of type ``hint`` wants it; a ParamsError names the key when it cannot be."""
    if hint is Any:
        return v
    if dataclasses.is_dataclass(hint):
        return typed(hint, v, file, where)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (types.UnionType, typing.Union):
        if v is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _value(inner, v, file, where)
    if origin is tuple:
        if not isinstance(v, list):
            raise ParamsError(f"{file}: {where!r} must be a list, not {v!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_value(args[0], x, file, f"{where}[{i}]") for i, x in enumerate(v))
        if len(v) != len(args):
            raise ParamsError(f"{file}: {where!r} must hold {len(args)} values, not {len(v)}")
        return tuple(_value(a, x, file, f"{where}[{i}]") for i, (a, x) in enumerate(zip(args, v)))
    if origin is dict:
        if not isinstance(v, dict):
            raise ParamsError(f"{file}: {where!r} must be an object, not {v!r}")
        return {k: _value(args[1], x, file, _dotted(where, k)) for k, x in v.items() if not k.startswith("_")}
    if hint is float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ParamsError(f"{file}: {where!r} must be a number, not {v!r}")
        return v
    if hint is int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise ParamsError(f"{file}: {where!r} must be an integer, not {v!r}")
        return v
    if hint in (str, bool):
        if not isinstance(v, hint):
            raise ParamsError(f"{file}: {where!r} must be a {hint.__name__}, not {v!r}")
        return v
    raise TypeError(f"{where}: a parameter of type {hint!r} cannot be read from JSON")
