"""What the MDP and the tools above it need of a simulator (:class:`Backend`), and what a
backend charges timed calls to (:class:`Timer`)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

from cgrl_sumo.sim.scenario import Scenario
from cgrl_sumo.sim.vehicles import StepFlags, Vehicles


class Timer(Protocol):
    """What a backend and the env charge their timed calls to (``bench env --split``; the
    loops' :class:`~cgrl_sumo.mdp.rollout.LoopTimer` is one)."""

    def call(self, key: str, function: Callable, *args) -> Any:
        """``function(*args)``, its wall time charged under ``key``."""


class Backend(Protocol):
    """What the MDP and the tools above it need of a simulator: nothing else of a backend
    is read outside its module."""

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

    def set_ego_driver(self, driver: str) -> None:
        """Who drives the ego from the next reset on: ``"agent"`` (the actions) or ``"sumo"``
        (SUMO's own driver; an InputError where the simulator has none)."""

    def record_arrivals(self) -> None:
        """From the next reset on, keep the HVs each episode adds after its reset (the raw pass
        of ``bench env`` replays them)."""

    def recorded_arrivals(self) -> list[list[tuple]]:
        """One list per episode since :meth:`record_arrivals`, for :meth:`simulate_raw`; stops recording."""

    def simulate_raw(self, steps: int, arrivals: list[tuple] = ()) -> None:
        """``steps`` simulator steps with nothing around them (no ego control, no observation):
        the baseline of ``bench env``; ``arrivals``, an episode's record, enter as they did."""

    @property
    def work_dir(self) -> Path | None:
        """The backend's temporary folder (None if it has none), removed by :meth:`close`."""

    def close(self) -> None: ...
