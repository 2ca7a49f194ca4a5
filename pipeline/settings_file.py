"""Settings as TOML: reading with one-line errors naming the file and key, and writing back.

The file's tables are the settings' tables (``[detection]``, ``[records]``, ``[band]``,
``[estimator]``, ``[estimator.bounds]``, ``[ensemble]``, ``[diagnose]``, ``[topic_map.<channel>]``);
a key left out keeps its default. TOML has no null: an option whose default is None is
set by giving it a value and reset by leaving it out.

The machinery works on any tree of frozen dataclasses: ``settings.py`` passes its class in,
so that this module never imports it (the arrows point one way).
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .topic_map import topic_map_items

T = typing.TypeVar("T")


class SettingsError(ValueError):
    """A settings file or value that cannot be used; the message is one line naming file and key."""


def read_settings(cls: type[T], path: Path) -> T:
    """The settings tree of class ``cls`` that a TOML file describes (``Settings.from_toml``)."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SettingsError(f"{path}: settings file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SettingsError(f"{path}: settings file cannot be read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"{path}: settings file is not valid TOML ({exc})") from None
    try:
        return settings_from_dict(cls, data)
    except SettingsError as exc:
        raise SettingsError(f"{path}: {exc}") from None


def settings_from_dict(cls: type[T], data: Mapping[str, Any]) -> T:
    """A settings tree of class ``cls`` from nested plain values (as TOML gives them)."""
    defaults = cls()
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key == "topic_map":
            try:
                kwargs[key] = topic_map_items(_table(value, key))
            except (ValueError, TypeError) as exc:
                raise SettingsError(f"topic_map: {exc}") from None
        elif key in _fields(cls):
            kwargs[key] = _options(type(getattr(defaults, key)), _table(value, key), key, getattr(defaults, key))
        else:
            raise SettingsError(f"unknown key {key!r} (known: {', '.join(_fields(cls))})")
    return cls(**kwargs)


def _fields(cls: type) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(cls)}


def _table(value: Any, key: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise SettingsError(f"{key} must be a table, got {_kind(value)}")
    return value


def _options(cls: type, table: Mapping[str, Any], prefix: str, default: Any) -> Any:
    hints = typing.get_type_hints(cls)
    fields = _fields(cls)
    kwargs = {}
    for key, value in table.items():
        where = f"{prefix}.{key}"
        if key not in fields:
            raise SettingsError(f"unknown key {where!r} (known: {', '.join(fields)})")
        if key == "bounds":  # a partial table is merged into the default one
            kwargs[key] = _bounds(table[key], where, getattr(default, key))
        else:
            kwargs[key] = _value(value, hints[key], where)
    try:
        return cls(**kwargs)
    except SettingsError as exc:
        raise SettingsError(f"{prefix}: {exc}") from None
    except (ValueError, TypeError) as exc:  # the ingest and model options' own checks
        raise SettingsError(f"{prefix}: {exc}") from None


def _bounds(value: Any, where: str, default: tuple) -> tuple:
    merged = dict(default)
    for name, pair in _table(value, where).items():
        merged[name] = _value(pair, tuple[float, float], f"{where}.{name}")
    return tuple(merged.items())


def _kind(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
            dict: "a table"}.get(type(value), type(value).__name__)


def _value(value: Any, hint: Any, where: str) -> Any:
    """``value`` checked against the type ``hint`` (and converted: TOML arrays to tuples, ints to floats)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        return _value(value, inner[0], where)
    if origin is typing.Literal:
        if value not in args:
            raise SettingsError(f"{where} must be one of {', '.join(map(repr, args))}, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, list):
            raise SettingsError(f"{where} must be an array, got {_kind(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_value(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise SettingsError(f"{where} must be an array of {len(args)}, got {len(value)} items")
        return tuple(_value(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SettingsError(f"{where} must be a number, got {_kind(value)} {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SettingsError(f"{where} must be an integer, got {_kind(value)} {value!r}")
        return value
    if hint in (str, bool):
        if type(value) is not hint:
            raise SettingsError(f"{where} must be {_kind(hint())}, got {_kind(value)} {value!r}")
        return value
    raise SettingsError(f"{where} cannot be set from a file")  # pragma: no cover - every option has a simple type


def settings_toml(settings: Any) -> str:
    """TOML text of every option (None values left out: their absence is the default)."""
    lines: list[str] = []
    for f in dataclasses.fields(settings):
        value = getattr(settings, f.name)
        if f.name == "topic_map":
            for name, items in value:
                lines += ["", f"[topic_map.{name}]", *(f"{k} = {_toml(v)}" for k, v in items)]
            continue
        lines += ["", f"[{f.name}]"]
        for g in dataclasses.fields(value):
            v = getattr(value, g.name)
            if g.name == "bounds":
                continue
            if v is not None:
                lines.append(f"{g.name} = {_toml(v)}")
        if hasattr(value, "bounds"):
            lines += ["", f"[{f.name}.bounds]", *(f"{k} = {_toml(v)}" for k, v in value.bounds)]
    return "\n".join(lines).lstrip() + "\n"


def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string has JSON's escapes
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(map(_toml, v)) + "]"
    raise TypeError(f"no TOML for {type(v).__name__}")
