"""The intersection MDP (docs/environment.md), one implementation for every backend.

A backend supplies raw vehicle states and the ego's flags; this module turns them into the
Dict observation (:mod:`cgrl_sumo.mdp.graph`), the paper's reward (:mod:`cgrl_sumo.mdp.reward`),
termination (collision or arrival) and truncation (episode duration). ``step`` always
returns the gymnasium 5-tuple.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cgrl_sumo.mdp.graph import Road, feature_names, graph_builder, needs_road
from cgrl_sumo.mdp.render import RENDER_FPS, RENDER_MODES
from cgrl_sumo.mdp.reward import reward_terms, total_reward
from cgrl_sumo.sim.backends import BACKENDS, Timer, make_backend  # noqa: F401  (BACKENDS re-exported)
from cgrl_sumo.sim.control import SpeedLadder
from cgrl_sumo.sim.scenario import Scenario, load_scenario

ENV_ID = "cgrl_sumo/Intersection-v0"


class IntersectionEnv(gym.Env):
    """Cross the unsignalized intersection among human-driven vehicles.

    Observation: ``Dict(features=Box(-1, 1, (N, F)), adjacency=Box(0, 1, (N, N)))``, F = 7 by
    default (``graph.feature_names`` lists the columns the scenario's graph options add).
    Actions: ``Discrete(3)``: 0 constant, 1 accelerate, 2 decelerate (paper eq. 3).
    ``info``: ``reward_terms`` (collision, high_speed, on_road, task), ``speed``,
    ``crashed``, ``collided_with`` (the kind of road user hit: car, heavy, two_wheeler or
    pedestrian; None without a collision), ``arrived``, ``on_road``, ``time``, ``crossing_time``; with
    ``relevance=True`` on the SUMO backend also ``relevant`` (N,) bool: which observation
    rows are HVs that SUMO says constrain the ego (its leader, its junction foes).
    ``relevant`` is privileged ground truth for analysis (``inspect --relevance``), never part
    of the observation; it is off by default to keep two TraCI queries out of every step.

    Rendering: ``render_mode="rgb_array"`` makes :meth:`render` return a top-down uint8
    (H, W, 3) frame of the last state (:mod:`cgrl_sumo.mdp.render`): the net, vehicles as
    oriented boxes, the ego in red, its graph edges in orange (weights from
    :attr:`edge_weights` when a caller sets them, e.g. CGRL's A_c row, else the observed A),
    a caption with the step, action, speed, reward and collision. ``"human"`` shows the same
    frames in a matplotlib window. With ``render_mode=None`` nothing is drawn or kept.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": RENDER_FPS}

    def __init__(self, scenario: Scenario, backend="sumo", gui: bool = False, seed: int | None = None,
                 ego_driver: str = "agent", relevance: bool = False, render_mode: str | None = None,
                 oracle_edges: bool = False, timer: Timer | None = None):
        """``backend`` is a name (``sumo``, ``highway``) or a backend object built on ``scenario``.
        ``oracle_edges`` (``causal.mask=oracle``, privileged): the adjacency's ego row and
        column are SUMO's relevant HVs instead of the graph rule's (relevance on).
        ``timer``: the backend's reset, advance and vehicles and the graph's build are charged
        to it ("reset", "advance", "vehicles", "graph"; a backend built here also charges
        SUMO's steps and restores: ``bench env --split``); None times nothing."""
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode: {render_mode!r} is not supported (allowed: None, {', '.join(map(repr, RENDER_MODES))})")
        self.render_mode = render_mode
        self.scenario = scenario
        self.backend = (make_backend(backend, scenario, gui=gui, ego_driver=ego_driver, timer=timer) if isinstance(backend, str)
                        else backend)
        self.backend_name = self.backend.name
        self.relevance = relevance or oracle_edges
        self.oracle_edges = oracle_edges
        if oracle_edges and self.backend.relevant_ids() is None:
            from cgrl_sumo.errors import InputError

            raise InputError(f"causal.mask=oracle: the {self.backend_name} backend has no ground truth of which HVs "
                             "constrain the ego (SUMO's relevance); use --backend sumo")
        N = scenario.graph.rows
        self.observation_space = spaces.Dict(
            {
                "features": spaces.Box(-1.0, 1.0, (N, len(feature_names(scenario.graph))), dtype=np.float32),
                "adjacency": spaces.Box(0.0, 1.0, (N, N), dtype=np.float32),
            }
        )
        self.action_space = spaces.Discrete(3)
        self._road = Road.of(scenario) if needs_road(scenario.graph) else None  # map knowledge, read once from the net
        self.graph_builder = graph_builder(scenario.graph, scenario.env, self._road)  # the compiled one or numpy's
        # the calls of every step, bound once (through the timer when there is one)
        timed = (lambda key, call: call) if timer is None else (lambda key, call: functools.partial(timer.call, key, call))
        self._reset_backend, self._advance = timed("reset", self.backend.reset), timed("advance", self.backend.advance)
        self._vehicles, self._build_graph = timed("vehicles", self.backend.vehicles), timed("graph", self.graph_builder)
        self._initial_seed = seed
        self.backend_seed: int | None = None
        self._ladder = SpeedLadder(scenario.ego)
        self._decisions = 0
        self._speed = scenario.ego.depart_speed
        self._renderer = None  # built on the first render()
        self._last: dict[str, Any] = {}  # what render() draws: vehicles, graph rows, adjacency, caption
        self.edge_weights: np.ndarray | None = None  # (N,) weights of the ego's edges per row, for render()
        self._window = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """An explicit ``seed`` wins over the constructor's (which then never applies), so
        an episode depends on its seed only, not on the resets before it (gymnasium's contract)."""
        if seed is None:
            seed = self._initial_seed
        self._initial_seed = None
        super().reset(seed=seed)
        self.backend_seed = int(self.np_random.integers(2**31 - 1))  # SUMO's --seed
        self._reset_backend(self.backend_seed)
        self._ladder = SpeedLadder(self.scenario.ego)
        self._decisions = 0
        vehicles = self._vehicles()
        self._speed = float(vehicles.speed[0])
        obs = self._observe(vehicles)
        info = {"speed": self._speed, "time": 0.0}
        if self.render_mode is not None:
            self._last["caption"] = f"t 0.0 s   speed {self._speed:.1f} m/s"
            self._last["crashed"] = False
            if self.render_mode == "human":  # gymnasium: human mode renders at reset and step
                self.render()
        return self._oracle(obs, self._add_relevance(info))

    def step(self, action):
        target = self._ladder.apply(int(action), self._speed)
        flags = self._advance(target)
        self._decisions += 1
        self._speed = flags.speed
        terms = reward_terms(flags.speed, flags.crashed, flags.arrived, flags.on_road, self.scenario.reward)
        reward = total_reward(terms, self.scenario.reward)
        terminated = flags.crashed or flags.arrived
        truncated = not terminated and self._decisions >= self.scenario.env.max_decisions
        info: dict[str, Any] = {
            "reward_terms": terms,
            "speed": flags.speed,
            "crashed": flags.crashed,
            # the kind of road user it collided with (config.road_users.KINDS), None without a collision
            "collided_with": flags.collided_with or None,
            "arrived": flags.arrived,
            "on_road": flags.on_road,
            "time": self._decisions * self.scenario.env.decision_interval,
            # None until the ego reaches its destination edge (NaN would break equality checks).
            "crossing_time": None if math.isnan(flags.crossing_time) else flags.crossing_time,
            "target_speed": target,
        }
        obs = self._observe(self._vehicles())
        if self.render_mode is not None:
            names = ("constant", "accelerate", "decelerate")
            self._last["caption"] = (f"t {info['time']:.1f} s   action {names[int(action)]}   speed {flags.speed:.1f} m/s   "
                                     f"reward {reward:+.2f}" + ("   COLLISION" if flags.crashed else "")
                                     + ("   arrived" if flags.arrived else ""))
            self._last["crashed"] = flags.crashed
            if self.render_mode == "human":
                self.render()
        obs, info = self._oracle(obs, self._add_relevance(info))
        return obs, reward, terminated, truncated, info

    def _observe(self, vehicles) -> dict[str, np.ndarray]:
        graph = self._build_graph(vehicles)
        if self.relevance:  # the vehicle behind each present row, for info["relevant"] only
            self._row_ids = [vehicles.ids[i] for i in graph.rows]
        if self.render_mode is not None:
            self._last.update(vehicles=vehicles, rows=graph.rows, adjacency=graph.adjacency)
        return {"features": graph.features, "adjacency": graph.adjacency}

    def render(self):
        """The last state as a uint8 (H, W, 3) frame (``rgb_array``), or shown in a window
        (``human``); None without a render mode, as gymnasium's envs do."""
        if self.render_mode is None:
            return None
        if "vehicles" not in self._last:
            raise RuntimeError("render() before reset()")
        if self._renderer is None:
            from cgrl_sumo.mdp.render import FrameRenderer

            self._renderer = FrameRenderer(self.scenario)
        vehicles, rows = self._last["vehicles"], self._last["rows"]
        row_weights = self._last["adjacency"][0, : len(rows)] if self.edge_weights is None else self.edge_weights[: len(rows)]
        edges = np.zeros(len(vehicles.ids))
        edges[rows] = row_weights
        frame = self._renderer.frame(vehicles, edges, self._last["crashed"], self._last["caption"])
        if self.render_mode == "rgb_array":
            return frame
        self._show(frame)
        return None

    def _show(self, frame: np.ndarray) -> None:
        import matplotlib.pyplot as plt

        if self._window is None:
            plt.ion()
            figure, axes = plt.subplots(figsize=(6, 6))
            axes.set_axis_off()
            self._window = axes.imshow(frame)
        else:
            self._window.set_data(frame)
        plt.pause(1.0 / RENDER_FPS)

    def _oracle(self, obs: dict, info: dict) -> tuple[dict, dict]:
        """The oracle's adjacency: ego row and column = info["relevant"] (privileged)."""
        if self.oracle_edges:
            relevant = info["relevant"].astype(np.float32)
            obs["adjacency"][0, :] = relevant
            obs["adjacency"][:, 0] = relevant
            if self.render_mode is not None:
                self._last["adjacency"] = obs["adjacency"]
        return obs, info

    def _add_relevance(self, info: dict) -> dict:
        ids = self.backend.relevant_ids() if self.relevance else None
        if ids is not None:
            relevant = np.zeros(self.scenario.graph.rows, dtype=bool)
            relevant[1 : len(self._row_ids)] = [vid in ids for vid in self._row_ids[1:]]
            info["relevant"] = relevant
        return info

    def close(self):
        self.backend.close()
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window.figure)
            self._window = None


def make_env(
    backend: str = "sumo",
    scenario: str | Scenario = "left",
    seed: int | None = None,
    gui: bool = False,
    ego_driver: str = "agent",
    relevance: bool = False,
    render_mode: str | None = None,
    oracle_edges: bool = False,
    timer: Timer | None = None,
    **overrides: Any,
) -> IntersectionEnv:
    """The intersection env on a backend and scenario (bundled task name or XML path).

    ``overrides`` replace scenario fields by name (``hv_count=0``, ``duration=20``) or by
    ``section__field`` (``traffic__hv_count=0``); ``seed`` seeds the first reset;
    ``ego_driver="sumo"`` lets SUMO's own driver move the ego (the ``sumo`` reference);
    ``relevance=True`` adds ``info["relevant"]`` on the SUMO backend; ``render_mode`` is
    gymnasium's (``"rgb_array"``, ``"human"`` or None); ``timer`` times the env's parts
    (:class:`IntersectionEnv`).
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if overrides:
        scenario = scenario.with_overrides(**overrides)
    return IntersectionEnv(scenario, backend=backend, gui=gui, seed=seed, ego_driver=ego_driver, relevance=relevance,
                           render_mode=render_mode, oracle_edges=oracle_edges, timer=timer)
