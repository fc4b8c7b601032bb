"""Simulator backends behind one small protocol (STYLE 3: sumo-rl's environment module).

A backend hands the MDP (:mod:`cgrl_sumo.mdp.env`) plain vehicle states in the common frame and
the ego's flags; nothing outside ``backends/sumo.py`` imports libsumo or traci, nothing
outside ``backends/highway.py`` imports highway-env.
"""

from __future__ import annotations

from cgrl_sumo.errors import InputError
from cgrl_sumo.sim.backends.protocol import Backend, Timer
from cgrl_sumo.sim.scenario import Scenario

__all__ = ["BACKENDS", "Backend", "Timer", "check_backend", "make_backend"]

BACKENDS = ("sumo", "highway")


def check_backend(name: str, field: str = "backend") -> str:
    """``name`` if it is a backend, else an InputError naming ``field``."""
    if name not in BACKENDS:
        raise InputError(f"{field}: unknown backend {name!r} (known: {', '.join(BACKENDS)})")
    return name


def make_backend(name: str, scenario: Scenario, gui: bool = False, ego_driver: str = "agent", timer: Timer | None = None) -> Backend:
    """A backend by name; ``ego_driver="sumo"`` lets SUMO's own driver move the ego;
    ``timer``: SUMO's own steps and state restores charged to it (the SUMO backend's parts)."""
    check_backend(name)
    if name == "sumo":
        from cgrl_sumo.sim.backends.sumo import SumoBackend

        return SumoBackend(scenario, gui=gui, ego_driver=ego_driver, timer=timer)
    from cgrl_sumo.sim.backends.highway import HighwayBackend

    if ego_driver != "agent":
        raise InputError(f"--policy sumo: SUMO's own driver runs on --backend sumo only, not {name!r}")
    return HighwayBackend(scenario)
