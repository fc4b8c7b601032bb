"""Notices a process logs once: logged warnings, not Python warnings, which gymnasium's
checker and test runs with warnings as errors would turn into a failure of a working env."""

from __future__ import annotations

import logging

said: set[str] = set()  # the messages this process has logged


def log_once(message: str) -> None:
    """``message`` as a warning of the ``cgrl_sumo`` logger, the first time it is given."""
    if message not in said:
        said.add(message)
        logging.getLogger("cgrl_sumo").warning("cgrl-sumo: %s", message)
