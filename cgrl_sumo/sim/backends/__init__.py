"""Simulator backends behind one small protocol (STYLE 3: sumo-rl's environment module).

A backend hands the MDP (:mod:`cgrl_sumo.mdp.env`) plain vehicle states in the common frame and
the ego's flags; nothing outside ``backends/sumo.py`` imports libsumo or traci, nothing
outside ``backends/highway.py`` imports highway-env.
"""

from __future__ import annotations

from typing import Protocol

from cgrl_sumo.errors import InputError
from cgrl_sumo.sim.scenario import Scenario
from cgrl_sumo.sim.vehicles import StepFlags, Vehicles

BACKENDS = ("sumo", "highway")


class Backend(Protocol):
    """What the MDP needs of a simulator."""

    name: str
    scenario: Scenario

    def reset(self, seed: int) -> None:
        """A new episode from ``seed``: traffic placed, warm-up run, the ego inserted."""

    def advance(self, target_speed: float) -> StepFlags:
        """One decision interval with the ego tracking ``target_speed`` [m/s]."""

    def vehicles(self) -> Vehicles:
        """Every vehicle in the scene, ego first, in the common frame."""

    def relevant_ids(self) -> set[str] | None:
        """Ids of the HVs that constrain the ego now (its leader, its junction foes), or None
        where the simulator has no such ground truth (highway-env)."""

    def close(self) -> None: ...


def check_backend(name: str, field: str = "backend") -> str:
    """``name`` if it is a backend, else an InputError naming ``field``."""
    if name not in BACKENDS:
        raise InputError(f"{field}: unknown backend {name!r} (known: {', '.join(BACKENDS)})")
    return name


def make_backend(name: str, scenario: Scenario, gui: bool = False, ego_driver: str = "agent") -> Backend:
    """A backend by name; ``ego_driver="sumo"`` lets SUMO's own driver move the ego."""
    check_backend(name)
    if name == "sumo":
        from cgrl_sumo.sim.backends.sumo import SumoBackend

        return SumoBackend(scenario, gui=gui, ego_driver=ego_driver)
    from cgrl_sumo.sim.backends.highway import HighwayBackend

    if ego_driver != "agent":
        raise InputError(f"--policy sumo: SUMO's own driver runs on --backend sumo only, not {name!r}")
    return HighwayBackend(scenario)
