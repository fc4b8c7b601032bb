"""Experiment files (``--config``, TOML): ``[section]`` tables of ``field = value``, the
sections and fields of ``--set``; read with every field checked, written back to the same values."""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path
from typing import Any

from cgrl_sumo.config.build import convert, unknown_field
from cgrl_sumo.errors import ConfigError


def _toml():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    return tomllib


def _line_of(text: str, section: str | None, field: str | None = None) -> int:
    """The 1-based line of ``[section]`` (or of ``field = ...`` inside it; section None: above
    every table) in a TOML text; 0 if not found."""
    current = None
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.split("#", 1)[0].strip()
        if stripped.startswith("[") and stripped.endswith("]"):
            current = stripped.strip("[]").strip()
            if field is None and current == section:
                return number
        elif field is not None and current == section and stripped.partition("=")[0].strip() == field:
            return number
    return 0


def _as_setting(value: Any) -> str:
    """A TOML value as the text ``--set`` takes: lists space-separated, booleans true/false."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return " ".join(_as_setting(v) for v in value)
    return repr(value) if isinstance(value, float) else str(value)


def read_experiment(path: Path | str, classes: dict[str, type]) -> dict[str, dict[str, Any]]:
    """An experiment file (TOML): ``[section]`` tables of ``field = value``, the sections and
    fields of ``--set`` (``classes``: section name -> its config dataclass). Every field is
    checked against its dataclass: an unknown section or field, or a value of the wrong type,
    is one InputError naming the file, the line and the field. Returns {section: {field: value}}."""
    from cgrl_sumo.errors import InputError

    path = Path(path)
    try:
        text = path.read_text()
        data = _toml().loads(text)
    except OSError as error:
        raise InputError(f"{path}: --config: cannot be read ({error.strerror or error})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: --config: not a text file") from None
    except ValueError as error:  # tomllib.TOMLDecodeError names the line and column
        raise InputError(f"{path}: --config: not valid TOML ({error})") from None
    for section, fields in data.items():
        if section not in classes or not isinstance(fields, dict):
            where = _line_of(text, section) if isinstance(fields, dict) else _line_of(text, None, section)  # a key above any [section]
            raise InputError(f"{path}: line {where}: [{section}]: unknown section (known: {', '.join(classes)})")
        cls = classes[section]
        hints, names = typing.get_type_hints(cls), {f.name for f in dataclasses.fields(cls)}
        for name, value in fields.items():
            where = _line_of(text, section, name)
            if name not in names:
                raise InputError(f"{path}: line {where}: {section}.{name}: {unknown_field(cls, name)}")
            try:
                convert(_as_setting(value), hints[name], name)  # the text --set would pass, read as --set reads it
            except ConfigError as error:
                raise InputError(f"{path}: line {where}: {section}.{name}: {error.message}") from None
    return data


def experiment_pairs(data: dict[str, dict[str, Any]], skip: tuple[str, ...] = ()) -> list[str]:
    """The ``SECTION.FIELD=VALUE`` pairs of an experiment file's sections (but ``skip``)."""
    return [f"{section}.{name}={_as_setting(value)}" for section, fields in data.items() if section not in skip
            for name, value in fields.items()]


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if value != value else ("inf" if value > 0 else "-inf")  # TOML's spellings
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return '"' + str(value).replace("\\", "\\\\").replace('"', '\\"') + '"'


def experiment_text(sections: dict[str, dict[str, Any]], header: str = "") -> str:
    """``sections`` as an experiment file :func:`read_experiment` reads back to the same values."""
    lines = [f"# {line}" for line in header.splitlines()] + ([""] if header else [])
    for section, fields in sections.items():
        if not fields:
            continue
        lines.append(f"[{section}]")
        lines += [f"{name} = {_toml_value(value)}" for name, value in fields.items()]
        lines.append("")
    return "\n".join(lines)
