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


def arm_rate_pairs(pairs: tuple[str, ...], name: str = "arm_rates") -> dict[str, float]:
    """``("s_in=0", "e_in=0.2")`` as {entry edge: rate}; ConfigError naming ``name`` on a pair
    that is not edge=rate or a rate that is not a number >= 0."""
    rates = {}
    for pair in pairs:
        edge, sep, rate = pair.partition("=")
        require(bool(sep and edge), name, f"needs edge=rate pairs, got {pair!r}")
        try:
            value = float(rate)
        except ValueError:
            raise ConfigError(name, f"rate of {edge!r} is not a number: {rate!r}") from None
        require(math.isfinite(value) and value >= 0, name, f"rate of {edge!r} must be >= 0, got {rate}")
        rates[edge] = value
    return rates
