"""The observation graph (paper IV-A, docs/environment.md), independent of any simulator.

``features`` row i is [presence, x, y, vx, vy, cos_h, sin_h] (:func:`feature_names` lists
the columns a :class:`~cgrl_sumo.config.GraphConfig` adds): row 0 the ego, then the nearest
vehicles by Euclidean distance, absent rows all zero. x, y, vx, vy are mapped linearly to
[-1, 1] from highway-env's Kinematics default ranges and clipped; with ``frame="ego"`` the
other rows' x, y, vx, vy are their offsets from the ego's, mapped by the same half-ranges
(highway-env's ``absolute=False``).
``adjacency`` e_ij = 1 iff i != j, both present, |x_i - x_j| < dx and |y_i - y_j| < dy,
in unnormalised metres (``GraphConfig.rule="paper"``), or their distance is below
``radius`` (``rule="radius"``); symmetric with a zero diagonal (layers add self-loops).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from cgrl_sumo.config import EgoConfig, EnvConfig, GraphConfig
from cgrl_sumo.log import log_once
from cgrl_sumo.mdp.paths import EgoPath, LanePaths, _clip  # noqa: F401  (EgoPath, LanePaths re-exported)
from cgrl_sumo.sim.control import ACCELERATE, DECELERATE, next_speed
from cgrl_sumo.sim.vehicles import Vehicles

FEATURES = ("presence", "x", "y", "vx", "vy", "cos_h", "sin_h")
MAP_FEATURES = ("crosses", "to_conflict", "ego_to_conflict")  # GraphConfig.map_features
INTENTION_FEATURES = ("turn_left", "turn_straight", "turn_right")  # GraphConfig.intentions
ACCEL_FEATURES = ("accel",)  # GraphConfig.accelerations
APPROACH_FEATURES = ("approach", "approach_time")  # GraphConfig.approach
# GraphConfig.road_users: the kind one-hot (config.road_users.KINDS' order), then length and width
ROAD_USER_FEATURES = ("type_car", "type_heavy", "type_two_wheeler", "type_pedestrian", "length", "width")
NO_ACCELERATIONS = "graph.accelerations needs the vehicles' accelerations (the backend reports them when the scenario asks)"
PLAN_DT = 0.1  # [s] the time step of the predicted motion (ego_plan, graph.approach)


def feature_names(graph: GraphConfig) -> tuple[str, ...]:
    """The observation's columns under a graph config (7 by default)."""
    return (FEATURES + (MAP_FEATURES if graph.map_features else ()) + (INTENTION_FEATURES if graph.intentions else ())
            + (ACCEL_FEATURES if graph.accelerations else ()) + (APPROACH_FEATURES if graph.approach else ())
            + (ROAD_USER_FEATURES if graph.road_users else ()))


class Graph(NamedTuple):
    features: np.ndarray  # (N, F) float32
    adjacency: np.ndarray  # (N, N) float32
    rows: np.ndarray  # (n,) index into the Vehicles of each present row, ego first


class Road(NamedTuple):
    """What the observation may use besides the sensors, read once: the ego's path from the
    net (``map_features``, ``approach``), the lanes that conflict with it (``rule="conflict"``),
    the ego's own speed ladder and controller (``approach``) and every route's path
    (``approach_prediction="route"``)."""

    path: EgoPath
    conflicts: object | None = None  # sim.network.ConflictLanes
    ego: EgoConfig | None = None
    lanes: LanePaths | None = None  # every route's path (approach_prediction="route")

    @classmethod
    def of(cls, scenario) -> Road:
        from cgrl_sumo.sim.network import conflict_lanes

        conflicts = lanes = None
        if scenario.graph.rule == "conflict":
            conflicts = conflict_lanes(scenario.net_file, scenario.junction, scenario.ego.origin_route, scenario.ego.destination_route)
        if scenario.graph.approach and scenario.graph.approach_prediction == "route":
            lanes = LanePaths.of(scenario)
        return cls(EgoPath.of(scenario), conflicts, scenario.ego, lanes)


def needs_road(graph: GraphConfig) -> bool:
    return graph.map_features or graph.rule == "conflict" or graph.approach


def ego_plan(arc0: float, speed: float, actions: tuple[int, ...], ego: EgoConfig, decision_interval: float,
             times: np.ndarray, dt: float = PLAN_DT) -> np.ndarray:
    """(T,) the arc length of the ego's centre at ``times`` (steps of ``dt``) under one action
    per decision (the last repeats), on the env's speed ladder and controller: the prediction
    of :class:`~cgrl_sumo.mdp.policies.GapAcceptance` and of ``graph.approach``."""
    speeds = np.asarray(ego.target_speeds)
    arcs, s, v, target = [], arc0, speed, speed
    per_decision = int(round(decision_interval / dt))
    for k, _ in enumerate(times):
        if k % per_decision == 0:
            action = actions[min(k // per_decision, len(actions) - 1)]
            rung = int(np.argmin(np.abs(speeds - v)))
            if action == ACCELERATE:
                target = float(speeds[min(rung + 1, len(speeds) - 1)])
            elif action == DECELERATE:
                target = float(speeds[max(rung - 1, 0)])
        v = next_speed(v, target, dt, ego)
        s += v * dt
        arcs.append(s)
    return np.asarray(arcs)


def _scale(values: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
    low, high = bounds
    return _clip(2.0 * (values - low) / (high - low) - 1.0)


def _scale_one(value: float, bounds: tuple[float, float]) -> float:
    """:func:`_scale` of one number, in Python floats (the same IEEE operations)."""
    low, high = bounds
    return min(max(2.0 * (float(value) - low) / (high - low) - 1.0, -1.0), 1.0)


def _scale_offset(values: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
    low, high = bounds
    return _clip(2.0 * values / (high - low))


def unscale(values: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
    """A feature column back to its unit (m, m/s): the inverse of the [-1, 1] mapping (exact
    inside the range; clipped values stay at its ends)."""
    low, high = bounds
    return low + (np.asarray(values) + 1.0) * (high - low) / 2.0


def kinematics(features: np.ndarray, graph: GraphConfig, env: EnvConfig) -> np.ndarray:
    """(n, 4) x, y, vx, vy in metres and m/s in the common frame of the present rows, ego
    first, under either frame (the inverse of :func:`build_graph`'s mapping)."""
    present = features[:, 0] > 0.5
    ranges = (env.x_range, env.y_range, env.v_range, env.v_range)
    values = np.stack([unscale(features[present, 1 + k], ranges[k]) for k in range(4)], axis=1)  # (n, 4)
    if graph.frame == "ego" and values.shape[0] > 1:
        offsets = np.stack([features[present, 1 + k][1:] * (r[1] - r[0]) / 2.0 for k, r in enumerate(ranges)], axis=1)
        values[1:] = values[0] + offsets
    return values


def build_graph(vehicles: Vehicles, graph: GraphConfig, env: EnvConfig, road: Road | None = None) -> Graph:
    """Features and adjacency of the N-row graph around the ego (row 0 of ``vehicles``);
    ``road`` (:meth:`Road.of` the scenario) is needed for ``graph.map_features`` and
    ``graph.rule="conflict"``."""
    _check_road(graph, road)
    N = graph.rows
    distance = np.hypot(vehicles.x[1:] - vehicles.x[0], vehicles.y[1:] - vehicles.y[0])
    rows = np.concatenate(([0], 1 + np.argsort(distance, kind="stable")[: N - 1]))  # (n,) the ego, then the nearest
    n = rows.size
    kinematics = (vehicles.x[rows], vehicles.y[rows], vehicles.vx[rows], vehicles.vy[rows], vehicles.heading[rows])  # (n,) each
    x, y = kinematics[:2]
    features = np.zeros((N, len(feature_names(graph))), dtype=np.float32)
    _kinematics(features[:n], *kinematics, graph, env)
    ego_arc = road.path.project(x[0], y[0])[0] if needs_road(graph) else None  # [m] along its path (map features, approach, conflict rule)
    _optional_columns(features[:n], kinematics, vehicles, rows, graph, env, road, ego_arc)
    adjacency = np.zeros((N, N), dtype=np.float32)
    adjacency[:n, :n] = _edges(vehicles, rows, x, y, graph, road, ego_arc)
    return Graph(features, adjacency, rows)


try:  # built at install from _graph.c; where it is missing, build_graph serves every config
    from cgrl_sumo.mdp import _graph
except ImportError:  # pragma: no cover - an install whose compiler failed
    _graph = None


class CompiledGraph:
    """:func:`build_graph` for one scenario's graph config and road in one compiled call
    (``_graph.c``: the same arithmetic in the same order, so the same bits; tests hold the two
    to each other), with what every call shares packed once. It covers the paper's columns in
    either frame, ``map_features``, ``accelerations`` and the paper and radius rules
    (:meth:`covers`); :func:`graph_builder` leaves the other options to build_graph. The
    ``road_users`` columns, a copy of each row's kind and size, are written after the call by
    the same function build_graph uses."""

    def __init__(self, graph: GraphConfig, env: EnvConfig, road: Road | None = None):
        if not self.covers(graph):
            raise ValueError("CompiledGraph covers rule paper or radius without intentions or approach")
        _check_road(graph, road)
        self.graph, self._columns, self._accel = graph, len(feature_names(graph)), graph.accelerations
        path = road.path if graph.map_features else None
        self._path = np.zeros(1) if path is None else np.concatenate([path.start.ravel(), path.segments.ravel(), path.lengths, path.arc])
        self._params = np.array([graph.rows, self._columns, graph.frame == "ego", graph.rule == "radius", graph.dx, graph.dy, graph.radius,
                                 *env.x_range, *env.y_range, *env.v_range, graph.map_features, graph.conflict_scale,
                                 0.0 if path is None else path.stop_line, graph.accelerations, graph.accel_scale], dtype=np.float64)
        self._no_accel = np.zeros(0)

    @staticmethod
    def covers(graph: GraphConfig) -> bool:
        return graph.rule in ("paper", "radius") and not graph.intentions and not graph.approach

    def __call__(self, vehicles: Vehicles) -> Graph:
        N = self.graph.rows
        features = np.zeros((N, self._columns), dtype=np.float32)
        adjacency = np.zeros((N, N), dtype=np.float32)
        rows = np.empty(N, dtype=np.int64)
        accel = self._no_accel
        if self._accel:
            if vehicles.accel is None:
                raise ValueError(NO_ACCELERATIONS)
            accel = vehicles.accel
        n = _graph.build(vehicles.x, vehicles.y, vehicles.vx, vehicles.vy, vehicles.heading, accel, self._path, self._params,
                         features, adjacency, rows)
        if self.graph.road_users:
            _road_user_columns(features[:n, self._columns - len(ROAD_USER_FEATURES):], vehicles, rows[:n], self.graph)
        return Graph(features, adjacency, rows[:n])


def graph_builder(graph: GraphConfig, env: EnvConfig, road: Road | None = None) -> Callable[[Vehicles], Graph]:
    """The observation of one scenario, as a function of the vehicles: :class:`CompiledGraph`
    where it covers the config, else :func:`build_graph` (the same values either way)."""
    if _graph is not None and CompiledGraph.covers(graph):
        return CompiledGraph(graph, env, road)
    if _graph is None:
        log_once("the observation's compiled builder is not installed (no C compiler when cgrl-sumo was installed): "
                 "the numpy builder runs, the same values, slower")
    _check_road(graph, road)
    return lambda vehicles: build_graph(vehicles, graph, env, road)


def _check_road(graph: GraphConfig, road: Road | None) -> None:
    """The map the graph's options need, or ValueError naming the option."""
    if road is None and needs_road(graph):
        raise ValueError("graph.map_features, graph.approach and graph.rule=conflict need the ego's path (Road.of(scenario))")
    if graph.approach and road.ego is None:
        raise ValueError("graph.approach needs the ego's speed ladder and controller (Road.of(scenario))")
    if graph.approach and graph.approach_prediction == "route" and road.lanes is None:
        raise ValueError("graph.approach_prediction=route needs every route's path (Road.of(scenario))")


def _kinematics(features: np.ndarray, x, y, vx, vy, heading, graph: GraphConfig, env: EnvConfig) -> None:
    """The paper's columns [presence, x, y, vx, vy, cos_h, sin_h] of the n present rows, in
    place; ``frame="ego"``: the other rows relative to the ego's. Shapes: features (n, F)."""
    n = features.shape[0]
    features[:, 0] = 1.0
    if graph.frame == "ego":
        ranges = (env.x_range, env.y_range, env.v_range, env.v_range)
        features[0, 1:5] = [_scale_one(value, bounds) for value, bounds in zip((x[0], y[0], vx[0], vy[0]), ranges)]
        features[1:n, 1] = _scale_offset(x[1:] - x[0], env.x_range)
        features[1:n, 2] = _scale_offset(y[1:] - y[0], env.y_range)
        features[1:n, 3] = _scale_offset(vx[1:] - vx[0], env.v_range)
        features[1:n, 4] = _scale_offset(vy[1:] - vy[0], env.v_range)
    else:
        features[:, 1] = _scale(x, env.x_range)
        features[:, 2] = _scale(y, env.y_range)
        features[:, 3] = _scale(vx, env.v_range)
        features[:, 4] = _scale(vy, env.v_range)
    features[:, 5] = np.cos(heading)
    features[:, 6] = np.sin(heading)


def _optional_columns(features: np.ndarray, kinematics: tuple, vehicles: Vehicles, rows: np.ndarray, graph: GraphConfig,
                      env: EnvConfig, road: Road | None, ego_arc: float | None) -> None:
    """The option columns after the paper's, in :func:`feature_names`' order, in place.
    ``kinematics``: the rows' (x, y, vx, vy, heading), gathered once by :func:`build_graph`.
    Shapes: features (n, F), rows (n,)."""
    x, y, vx, vy, heading = kinematics
    column = len(FEATURES)
    if graph.map_features:
        _map_features(features[:, column : column + 3], x, y, heading, road.path, ego_arc, graph.conflict_scale)
        column += 3
    if graph.intentions:
        if vehicles.turns is not None:
            turns = vehicles.turns[rows]
            known = turns >= 0
            features[np.flatnonzero(known), column + turns[known]] = 1.0
        column += 3
    if graph.accelerations:
        if vehicles.accel is None:
            raise ValueError(NO_ACCELERATIONS)
        features[:, column] = _clip(vehicles.accel[rows] / graph.accel_scale)
        column += 1
    if graph.approach:
        turns = vehicles.turns[rows] if graph.intentions and vehicles.turns is not None else None
        _approach_features(features[:, column : column + 2], x, y, vx, vy, heading, turns, road, ego_arc, env.decision_interval, graph)
        column += 2
    if graph.road_users:
        _road_user_columns(features[:, column:], vehicles, rows, graph)


NO_ROAD_USERS = "graph.road_users needs the road users' kinds and sizes (the SUMO and highway backends report them when the scenario asks)"


def _road_user_columns(out: np.ndarray, vehicles: Vehicles, rows: np.ndarray, graph: GraphConfig) -> None:
    """Fills (n, 6) [type_car, type_heavy, type_two_wheeler, type_pedestrian, length, width]
    (see GraphConfig.road_users), in place."""
    if vehicles.kinds is None or vehicles.length is None or vehicles.width is None:
        raise ValueError(NO_ROAD_USERS)
    out[np.arange(rows.size), vehicles.kinds[rows].astype(np.int64)] = 1.0
    out[:, 4] = _clip(2.0 * vehicles.length[rows] / graph.size_scale - 1.0)
    out[:, 5] = _clip(2.0 * vehicles.width[rows] / graph.size_scale - 1.0)


def _edges(vehicles: Vehicles, rows: np.ndarray, x, y, graph: GraphConfig, road: Road | None, ego_arc: float | None) -> np.ndarray:
    """(n, n) bool: the graph rule's edges between the present rows, no self-loops."""
    if graph.rule == "radius":
        close = np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :]) < graph.radius  # (n, n)
    else:  # the paper's box (the conflict rule's HV-HV edges too)
        close = (np.abs(x[:, None] - x[None, :]) < graph.dx) & (np.abs(y[:, None] - y[None, :]) < graph.dy)  # (n, n)
    if graph.rule == "conflict":
        ego = _conflict_edges(vehicles, rows, road, ego_arc, graph.conflict_radius)
        close[0, :], close[:, 0] = ego, ego
    np.fill_diagonal(close, False)
    return close


def _conflict_edges(vehicles: Vehicles, rows: np.ndarray, road: Road, ego_arc: float, radius: float) -> np.ndarray:
    """(n,) the ego's edges under the conflict rule (see GraphConfig)."""
    if vehicles.lanes is None:
        raise ValueError("graph.rule=conflict needs the vehicles' lanes (the backend reports them when the scenario asks)")
    lanes = [vehicles.lanes[r] for r in rows]
    x, y = vehicles.x[rows], vehicles.y[rows]
    foe = np.array([lane in road.conflicts.foe_lanes for lane in lanes])
    own = np.array([lane in road.conflicts.ego_lanes for lane in lanes])
    near_junction = np.hypot(x, y) < radius  # the common frame's origin is the junction centre
    past = lanes[0] in road.conflicts.exit_lanes  # the ego has crossed: no junction ahead, no foes left
    edges = foe & near_junction & (not past)
    if own[1:].any():  # ahead of the ego on its own lanes (its leaders), not its followers
        arcs = np.array([road.path.project(x[k], y[k])[0] if own[k] else -np.inf for k in range(len(rows))])
        edges |= own & (arcs > ego_arc) & (arcs - ego_arc < radius)
    edges[0] = False
    return edges


def _map_features(out: np.ndarray, x: np.ndarray, y: np.ndarray, heading: np.ndarray, path: EgoPath, ego_arc: float,
                  scale: float) -> None:
    """Fills (n, 3) [crosses, to_conflict, ego_to_conflict] (see GraphConfig.map_features)."""
    out[0, 1] = min(max((path.stop_line - ego_arc) / scale, -1.0), 1.0)  # the ego: its distance to the stop line
    if x.size == 1:
        return
    distance, arc = path.crossings(x[1:], y[1:], heading[1:])
    crosses = np.isfinite(distance) & (distance < 2.0 * scale)
    out[1:, 0] = crosses
    out[1:, 1] = np.where(crosses, _clip(distance / scale), 0.0)  # NaN where it does not cross, not taken
    out[1:, 2] = np.where(crosses, _clip((arc - ego_arc) / scale), 0.0)


def _approach_features(out: np.ndarray, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, heading: np.ndarray,
                       turns: np.ndarray | None, road: Road, ego_arc: float, decision_interval: float, graph: GraphConfig) -> None:
    """Fills (n, 2) [approach, approach_time] (see GraphConfig.approach); the ego's row stays
    zero. ``turns``: the vehicles' turns (graph.intentions), for the route prediction."""
    if x.size == 1:
        return
    times = np.arange(1, int(round(graph.approach_horizon / PLAN_DT)) + 1) * PLAN_DT  # (T,)
    arcs = ego_plan(ego_arc, float(np.hypot(vx[0], vy[0])), (ACCELERATE,), road.ego, decision_interval, times)
    if graph.approach_prediction == "route":
        prediction = road.lanes.predict(x[1:], y[1:], vx[1:], vy[1:], heading[1:], times, None if turns is None else turns[1:])
        ego_x, ego_y = road.path.at(arcs)
        closest, k = LanePaths.closest(prediction, ego_x, ego_y, x.size - 1)
    else:
        gap = road.path.distances(arcs, times, x[1:], y[1:], vx[1:], vy[1:])  # (H, T)
        k = np.argmin(gap, axis=1)  # (H,) when each comes closest
        closest = gap[np.arange(k.size), k]
    out[1:, 0] = _clip(2.0 * closest / graph.approach_scale - 1.0)
    out[1:, 1] = 2.0 * times[k] / graph.approach_horizon - 1.0
