"""The one exception type for bad user input.

Anything a user can get wrong (a scenario file, a model name, a run folder, a checkpoint)
raises :class:`InputError` with one line naming the file and the field. The CLI prints that
line to stderr and exits with code 2, without a traceback.
"""

from __future__ import annotations


class InputError(Exception):
    """Bad user input; ``str(error)`` is the one line the CLI prints."""

    exit_code = 2


class ConfigError(InputError, ValueError):
    """A config field holds a value outside its domain; names the field."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")
