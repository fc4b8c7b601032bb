"""Writing files so a reader never sees half of one: to a temporary name beside, then
renamed over (atomic on POSIX); and JSON with NaN and infinity as null."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any


def replace_with(path: Path | str, write: Callable[[Path], Any]) -> Path:
    """Calls ``write(tmp)`` for a temporary path beside ``path``, then renames it over ``path``."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)
    return path


def write_text(path: Path | str, text: str) -> Path:
    return replace_with(path, lambda tmp: tmp.write_text(text))


def json_clean(value: Any) -> Any:
    """NaN and +-inf (no crossing observed, one seed's CI) as None, in nested dicts and lists."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_clean(v) for v in value]
    return value


def write_json(path: Path | str, obj: Any) -> Path:
    """``obj`` as indented JSON, NaN as null, written atomically."""
    return write_text(path, json.dumps(json_clean(obj), indent=2, default=str))
