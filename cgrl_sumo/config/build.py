"""Building config dataclasses from plain values (XML attributes, JSON, ``--set`` text),
field by field and recursively, never by a shallow merge: a partial override keeps every
default it does not name (highway-env lost nested defaults through a shallow dict merge:
github.com/Farama-Foundation/HighwayEnv/issues/723)."""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

from cgrl_sumo.config.checks import require
from cgrl_sumo.errors import ConfigError


def convert(value: Any, annotation: Any, name: str) -> Any:
    """Converts a plain value (XML attribute string, JSON value) to a field's type."""
    origin = typing.get_origin(annotation)
    try:
        if dataclasses.is_dataclass(annotation):
            if isinstance(value, annotation):
                return value
            require(isinstance(value, dict), name, "must be a mapping")
            return build(annotation, value, prefix=f"{name}.")
        if origin is tuple:
            items = value.split() if isinstance(value, str) else list(value)
            args = typing.get_args(annotation)
            item_type = args[0]
            if len(args) == 2 and args[1] is Ellipsis:
                return tuple(item_type(v) for v in items)
            require(len(items) == len(args), name, f"needs {len(args)} values, got {len(items)}")
            return tuple(t(v) for t, v in zip(args, items))
        if annotation is bool:
            if isinstance(value, str):
                require(value.lower() in ("true", "false", "1", "0"), name, f"must be true or false, got {value!r}")
                return value.lower() in ("true", "1")
            return bool(value)
        if annotation is int:
            if isinstance(value, float) and not value.is_integer():
                raise ValueError(value)
            return int(value)
        if annotation is float:
            return float(value)
        return annotation(value)
    except ConfigError:
        raise
    except (TypeError, ValueError):
        raise ConfigError(name, f"cannot read {value!r} as {getattr(annotation, '__name__', annotation)}") from None


def unknown_field(cls: type, name: str) -> str:
    """The one line for a name that is not a field of ``cls``: where it went, if the class
    says (``LearnerConfig.moved``), else the fields it has."""
    moved = getattr(cls, "moved", None)
    return (moved and moved(name)) or f"unknown field (known: {', '.join(sorted(f.name for f in dataclasses.fields(cls)))})"


def build(cls: type, values: dict[str, Any], prefix: str = "") -> Any:
    """Builds a config dataclass from plain values, recursively, validating every field.

    Unknown keys raise ConfigError naming them; missing keys keep their defaults.
    """
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in values.items():
        require(key in names, f"{prefix}{key}", unknown_field(cls, key))
        kwargs[key] = convert(value, hints[key], f"{prefix}{key}")
    try:
        return cls(**kwargs)
    except ConfigError as error:
        raise ConfigError(f"{prefix}{error.field}", error.message) from None


def override(config: Any, values: dict[str, Any], prefix: str = "") -> Any:
    """A copy of ``config`` with dotted keys (``"learner.lr"``) replaced, validated."""
    nested: dict[str, Any] = {}
    for key, value in values.items():
        head, _, rest = key.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            nested[head] = value
    plain = {}
    for key, value in nested.items():
        current = getattr(config, key, None)
        if isinstance(value, dict) and dataclasses.is_dataclass(current):
            plain[key] = override(current, value, prefix=f"{prefix}{key}.")
        else:
            plain[key] = value
    merged = {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}
    merged.update(plain)
    return build(type(config), merged, prefix=prefix)


def to_dict(config: Any) -> dict[str, Any]:
    """Plain nested dict (tuples as lists) for JSON."""
    return json_ready(dataclasses.asdict(config))


def json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    return value
