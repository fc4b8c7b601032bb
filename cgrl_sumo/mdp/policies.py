"""Policies that are not learned: scripted baselines and the two reference drivers.

- ``constant``, ``accelerate``, ``decelerate``, ``random``: fixed or uniformly random
  actions. ``constant`` is the lower reference of every results table: it ignores traffic.
- ``gap``: a gap-acceptance rule (:class:`GapAcceptance`) that reads only the observation
  the agent gets (the features of the present rows) and the map (the ego's lane centre
  line): proof that the observation carries what a safe crossing needs.
- ``sumo``: SUMO's own junction model drives the ego (``SumoBackend(ego_driver="sumo")``;
  its parameters are ``backends.sumo.SUMO_DRIVER``). It uses what only the simulator knows
  (every foe's route and right of way), so it is an upper reference, not a baseline. The
  actions it is given are ignored; it runs on the SUMO backend only.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cgrl_sumo.config import APPROACH_PREDICTIONS
from cgrl_sumo.errors import InputError
from cgrl_sumo.mdp.graph import EgoPath, LanePaths, ego_plan, feature_names, kinematics
from cgrl_sumo.sim.control import ACCELERATE, CONSTANT, DECELERATE
from cgrl_sumo.sim.scenario import Scenario

Policy = Callable[[dict, np.random.Generator], int]
SCRIPTED_POLICIES = ("constant", "accelerate", "decelerate", "random")
REFERENCE_POLICIES = ("gap", "sumo")
POLICIES = SCRIPTED_POLICIES + REFERENCE_POLICIES


def ego_driver(policy: str) -> str:
    """Who drives the ego in the simulator for a policy: the agent's actions, or SUMO."""
    return "sumo" if policy == "sumo" else "agent"


def make_policy(name: str, scenario: Scenario | None = None, backend: str = "sumo", **options) -> Policy:
    """A policy by name; ``gap`` needs the scenario (``options``: its ``horizon`` and
    ``safe_distance``), ``sumo`` the SUMO backend."""
    fixed = {"constant": CONSTANT, "accelerate": ACCELERATE, "decelerate": DECELERATE}
    if name in fixed:
        action = fixed[name]
        return lambda obs, rng: action
    if name == "random":
        return lambda obs, rng: int(rng.integers(3))
    if name == "gap":
        if scenario is None:
            raise ValueError("the gap policy needs the scenario")
        return GapAcceptance(scenario, **options)
    if name == "sumo":
        if backend != "sumo":
            raise InputError(f"--policy sumo: SUMO's own driver runs on --backend sumo only, not {backend!r}")
        return lambda obs, rng: CONSTANT  # ignored: SUMO drives the ego
    raise InputError(f"--policy: unknown policy {name!r} (known: {', '.join(POLICIES)})")


class GapAcceptance:
    """Go when the gap is big enough, else wait: a rule on the agent's observation.

    At each decision it predicts the next ``horizon`` seconds twice over: the ego driving
    its lane's centre line while accelerating one rung per decision (the same ladder and
    speed controller as the env), and every other present vehicle of the observation at
    constant velocity. If the ego would come within ``safe_distance`` of any of them, it
    decelerates (waits); otherwise it accelerates. Vehicles behind the ego on its own lane
    are its followers and are left to brake for it; once the ego's front is past the stop
    line it commits and accelerates.

    With ``prediction="route"`` each vehicle is predicted along its lane instead (at its
    speed along the centre line of every route through the junction it may be driving:
    :class:`~cgrl_sumo.mdp.graph.LanePaths`, map knowledge; with ``graph.intentions`` in the
    observation, its turn's route only), and the closest of its routes counts.

    Where the observation shows road-user types (``graph.road_users``), pedestrians and
    two-wheelers conflict within ``vulnerable_distance`` (they are narrow, and a person on the
    sidewalk beside the ego's lane is no conflict), a long vehicle within ``safe_distance``
    plus half its length beyond a car's; and past the stop line the ego still waits for a
    pedestrian or cyclist on its path (at the exit's crossing), as a driver must.

    Args:
        scenario: gives the map (the ego's path), the ladder and the normalisation ranges.
        horizon: [s] prediction horizon.
        safe_distance: [m] centre-to-centre distance that counts as a conflict.
        prediction: "velocity" (the default) or "route".
        vulnerable_distance: [m] the centre distance that counts as a conflict with a
            pedestrian or two-wheeler (with ``graph.road_users``).
    """

    def __init__(self, scenario: Scenario, horizon: float = 6.0, safe_distance: float = 6.0, dt: float = 0.1,
                 prediction: str = "velocity", vulnerable_distance: float = 3.0):
        if prediction not in APPROACH_PREDICTIONS:
            raise InputError(f"gap rule prediction: unknown {prediction!r} (known: {', '.join(APPROACH_PREDICTIONS)})")
        self.scenario, self.horizon, self.safe_distance, self.dt = scenario, horizon, safe_distance, dt
        self.ego_path = EgoPath.of(scenario)
        self.stop_line = self.ego_path.stop_line  # [m] along the path
        self.times = np.arange(1, int(round(horizon / dt)) + 1) * dt  # (T,)
        self.lanes = LanePaths.of(scenario) if prediction == "route" else None
        names = feature_names(scenario.graph)
        self._turns = names.index("turn_left") if scenario.graph.intentions else None  # the observation's turn columns
        self._types = names.index("type_car") if scenario.graph.road_users else None  # its road-user columns
        self.vulnerable_distance = vulnerable_distance

    def _ego_plan(self, arc0: float, speed: float, actions: tuple[int, ...]) -> np.ndarray:
        """(T,) arc length of the ego's centre under one action per decision (the last repeats)."""
        return ego_plan(arc0, speed, actions, self.scenario.ego, self.scenario.env.decision_interval, self.times, self.dt)

    def _safe(self, ego_arc: np.ndarray, hv: tuple[np.ndarray, ...], follower: np.ndarray, safe: np.ndarray | float) -> bool:
        """``hv``: the vehicles' (x, y, vx, vy), or their route prediction (:meth:`LanePaths.predict`);
        ``safe``: the conflict distance of each (:meth:`_distances`)."""
        if self.lanes is None:
            gap = self.ego_path.distances(ego_arc, self.times, *hv).min(axis=1)  # (H,)
        else:
            gap = LanePaths.closest(hv, *self.ego_path.at(ego_arc), follower.size)[0]
        return not ((gap < safe) & ~follower).any()

    def _distances(self, features: np.ndarray, n: int) -> tuple[np.ndarray | float, np.ndarray | None]:
        """The conflict distance of each present row but the ego's [m], and which rows are
        pedestrians or two-wheelers (None without road-user columns)."""
        if self._types is None:
            return self.safe_distance, None
        columns = features[1:n, self._types : self._types + 4]
        kinds = np.argmax(columns, axis=1)
        vulnerable = kinds >= 2  # two_wheeler, pedestrian (config.road_users.KINDS)
        length = (features[1:n, self._types + 4] + 1.0) / 2.0 * self.scenario.graph.size_scale
        long = self.safe_distance + np.maximum(length - self.scenario.traffic.length, 0.0) / 2.0
        return np.where(vulnerable, self.vulnerable_distance, long), vulnerable

    def _route_prediction(self, features: np.ndarray, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray):
        n = x.size
        heading = np.arctan2(features[1:n, 6], features[1:n, 5])
        turns = None
        if self._turns is not None:
            columns = features[1:n, self._turns : self._turns + 3]
            turns = np.where(columns.max(axis=1) > 0.5, np.argmax(columns, axis=1), -1)
        return self.lanes.predict(x[1:], y[1:], vx[1:], vy[1:], heading, self.times, turns)

    def __call__(self, obs: dict, rng: np.random.Generator) -> int:
        x, y, vx, vy = kinematics(obs["features"], self.scenario.graph, self.scenario.env).T  # (n,) each
        arc0, segment = self.ego_path.project(x[0], y[0])
        if x.size == 1:
            return ACCELERATE
        safe, vulnerable = self._distances(obs["features"], x.size)
        speed = float(np.hypot(vx[0], vy[0]))
        if arc0 + self.scenario.ego.length / 2 > self.stop_line:  # committed: clear the junction
            if vulnerable is None or not vulnerable.any():
                return ACCELERATE
            # ... but not through a pedestrian or cyclist (the crossing at its exit)
            index = np.flatnonzero(vulnerable)
            walkers = (x[1:][index], y[1:][index], vx[1:][index], vy[1:][index])
            go = self._safe(self._ego_plan(arc0, speed, (ACCELERATE,)), walkers, np.zeros(index.size, dtype=bool),
                            self.vulnerable_distance)
            return ACCELERATE if go else DECELERATE

        heading = segment / np.linalg.norm(segment)
        rel = np.stack([x[1:] - x[0], y[1:] - y[0]], axis=1)  # (H, 2)
        behind = rel @ heading < 0
        same_lane = np.abs(rel @ np.array([-heading[1], heading[0]])) < 2.0
        aligned = (np.stack([vx[1:], vy[1:]], axis=1) @ heading) >= 0
        follower = behind & same_lane & aligned  # left to brake for the ego
        hv = (x[1:], y[1:], vx[1:], vy[1:]) if self.lanes is None else self._route_prediction(obs["features"], x, y, vx, vy)
        # Go if the ego can cross now; else keep going one more decision if it can still
        # stop before the stop line after it (brake late, not at the first sign of traffic).
        if self._safe(self._ego_plan(arc0, speed, (ACCELERATE,)), hv, follower, safe):
            return ACCELERATE
        hold_then_stop = self._ego_plan(arc0, speed, (CONSTANT, DECELERATE))
        front = hold_then_stop.max() + self.scenario.ego.length / 2
        if front < self.stop_line - 0.5 and self._safe(hold_then_stop, hv, follower, safe):
            return CONSTANT
        return DECELERATE
