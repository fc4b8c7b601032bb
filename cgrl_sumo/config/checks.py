"""Validation of config fields: each check raises :class:`~cgrl_sumo.errors.ConfigError`
naming the field at once."""

from __future__ import annotations

import math
from typing import Any

from cgrl_sumo.errors import ConfigError


def require(ok: bool, name: str, message: str) -> None:
    if not ok:
        raise ConfigError(name, message)


def positive(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        require(math.isfinite(value) and value > 0, name, f"must be > 0, got {value!r}")


def non_negative(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        require(math.isfinite(value) and value >= 0, name, f"must be >= 0, got {value!r}")
