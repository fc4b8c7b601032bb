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
from cgrl_sumo.sim.control import ACCELERATE, DECELERATE, next_speed
from cgrl_sumo.sim.vehicles import Vehicles

FEATURES = ("presence", "x", "y", "vx", "vy", "cos_h", "sin_h")
MAP_FEATURES = ("crosses", "to_conflict", "ego_to_conflict")  # GraphConfig.map_features
INTENTION_FEATURES = ("turn_left", "turn_straight", "turn_right")  # GraphConfig.intentions
ACCEL_FEATURES = ("accel",)  # GraphConfig.accelerations
APPROACH_FEATURES = ("approach", "approach_time")  # GraphConfig.approach
NO_ACCELERATIONS = "graph.accelerations needs the vehicles' accelerations (the backend reports them when the scenario asks)"
PLAN_DT = 0.1  # [s] the time step of the predicted motion (ego_plan, graph.approach)


def feature_names(graph: GraphConfig) -> tuple[str, ...]:
    """The observation's columns under a graph config (7 by default)."""
    return (FEATURES + (MAP_FEATURES if graph.map_features else ()) + (INTENTION_FEATURES if graph.intentions else ())
            + (ACCEL_FEATURES if graph.accelerations else ()) + (APPROACH_FEATURES if graph.approach else ()))


class Graph(NamedTuple):
    features: np.ndarray  # (N, F) float32
    adjacency: np.ndarray  # (N, N) float32
    rows: np.ndarray  # (n,) index into the Vehicles of each present row, ego first


class EgoPath:
    """The ego's lane centre line through the junction in the common frame (map geometry
    only): what :class:`~cgrl_sumo.mdp.policies.GapAcceptance` plans on and what the map
    features measure against."""

    def __init__(self, points: np.ndarray, stop_line: float):
        self.points = np.asarray(points, dtype=np.float64)  # (P, 2)
        self.start, self.segments = self.points[:-1], np.diff(self.points, axis=0)  # (S, 2)
        self.lengths = np.hypot(*self.segments.T)  # (S,)
        self.arc = np.concatenate(([0.0], np.cumsum(self.lengths)))  # (P,)
        self.stop_line = float(stop_line)  # [m] along the path: the end of the origin edge

    @classmethod
    def of(cls, scenario) -> EgoPath:
        from cgrl_sumo.sim.network import ego_path

        path = ego_path(scenario.net_file, scenario.ego.origin_route, scenario.ego.destination_route)
        return cls(np.asarray(path.points) - np.asarray(scenario.net.centre), path.stop_line)

    def project(self, x: float, y: float) -> tuple[float, np.ndarray]:
        """Arc length of a point's projection on the path, and the segment's direction there."""
        lengths2 = self.lengths**2
        along = _clip(((np.array([x, y]) - self.start) * self.segments).sum(axis=1) / lengths2, 0.0, 1.0)  # (S,)
        foot = self.start + along[:, None] * self.segments
        k = int(np.argmin(np.hypot(*(foot - [x, y]).T)))
        return float(self.arc[k] + along[k] * self.lengths[k]), self.segments[k]

    def crossings(self, x: np.ndarray, y: np.ndarray, heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where each vehicle's heading line (ahead of it) first crosses the path: (distance
        along its heading [m], the path's arc length there [m]), NaN where it does not."""
        ux, uy = np.cos(heading)[:, None], np.sin(heading)[:, None]  # (H, 1)
        dx, dy = self.segments[None, :, 0], self.segments[None, :, 1]  # (1, S)
        ax, ay = self.start[None, :, 0] - x[:, None], self.start[None, :, 1] - y[:, None]  # (H, S)
        denom = ux * dy - uy * dx
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (ax * dy - ay * dx) / denom  # along the heading
            s = (ax * uy - ay * ux) / denom  # along the segment, 0..1
        hit = (np.abs(denom) > 1e-9) & (t >= 0) & (s >= 0) & (s <= 1)
        t = np.where(hit, t, np.inf)
        k = np.argmin(t, axis=1)  # (H,) the first crossing
        rows = np.arange(x.size)
        distance = t[rows, k]
        arc = self.arc[k] + s[rows, k] * self.lengths[k]
        missing = ~np.isfinite(distance)
        return np.where(missing, np.nan, distance), np.where(missing, np.nan, arc)

    def at(self, arcs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The points at arc lengths ``arcs`` (held at the ends)."""
        return np.interp(arcs, self.arc, self.points[:, 0]), np.interp(arcs, self.arc, self.points[:, 1])

    def distances(self, arcs: np.ndarray, times: np.ndarray, x: np.ndarray, y: np.ndarray, vx: np.ndarray,
                  vy: np.ndarray) -> np.ndarray:
        """(H, T) centre distances between the ego at arc lengths ``arcs`` of the path (an
        :func:`ego_plan`) and each vehicle at constant velocity, at ``times``: the prediction of
        the gap rule and of ``graph.approach``."""
        ego_x, ego_y = self.at(arcs)  # (T,)
        hv_x = x[:, None] + vx[:, None] * times[None]  # (H, T)
        hv_y = y[:, None] + vy[:, None] * times[None]
        return np.hypot(hv_x - ego_x[None], hv_y - ego_y[None])


class LanePaths:
    """The centre line of every route through the junction (map geometry: what a driver with
    a map knows of the lanes), to predict each vehicle along its lane instead of along its
    heading: the ``route`` prediction of ``graph.approach`` and of the ``gap`` rule.

    A vehicle is on a route's path where its centre lies within ``lateral`` metres of the
    line and its heading within acos(``alignment``) of the line's direction there; before the
    junction that is every route of its arm (its turn unknown), inside it the lane it took.
    It is predicted to drive each of them at its present speed (past the line's end: straight
    on); a vehicle on no path is predicted at constant velocity."""

    def __init__(self, paths: list[EgoPath], turns: list[int], lateral: float = 1.5, alignment: float = 0.8):
        self.paths, self.turns = paths, np.asarray(turns)
        self.lateral, self.alignment = lateral, alignment
        # every path's segments in one (P, S) layout, padded past each path's last (never the nearest)
        P, S = len(paths), max(path.lengths.size for path in paths)
        self._start, self._segments = np.zeros((P, S, 2)), np.zeros((P, S, 2))
        self._lengths, self._arc, self._padding = np.ones((P, S)), np.zeros((P, S)), np.ones((P, S), dtype=bool)
        for p, path in enumerate(paths):
            n = path.lengths.size
            self._start[p, :n], self._segments[p, :n], self._lengths[p, :n] = path.start, path.segments, path.lengths
            self._arc[p, :n], self._padding[p, :n] = path.arc[:-1], False
        self._ends = [(path.arc[-1], path.segments[-1] / path.lengths[-1]) for path in paths]  # each line's end, and its direction there

    @classmethod
    def of(cls, scenario) -> LanePaths:
        from cgrl_sumo.sim.network import ego_path, route_turns

        net, centre = scenario.net, np.asarray(scenario.net.centre)
        codes = route_turns(scenario.net_file, scenario.junction)
        routes = [route for route in net.routes if route in codes]
        paths = []
        for entry, exit in routes:  # each along its arms' chains
            path = ego_path(scenario.net_file, net.chain(entry), net.chain(exit))
            paths.append(EgoPath(np.asarray(path.points) - centre, path.stop_line))
        return cls(paths, [codes[route] for route in routes])

    def locate(self, x: np.ndarray, y: np.ndarray, heading: np.ndarray,
               turns: np.ndarray | None = None) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """Where H vehicles are on the paths: (path index, the vehicles on it (M,), their arc
        lengths along it (M,)) for each path any is on; ``turns`` (H,), where >= 0, keeps a
        vehicle on its turn's paths only."""
        points = np.stack([x, y], axis=1)  # (H, 2)
        direction = np.stack([np.cos(heading), np.sin(heading)], axis=1)
        rel = points[:, None, None, :] - self._start[None]  # (H, P, S, 2)
        along = _clip((rel * self._segments[None]).sum(axis=3) / self._lengths**2, 0.0, 1.0)  # (H, P, S)
        offset = rel - along[..., None] * self._segments[None]
        lateral = np.hypot(offset[..., 0], offset[..., 1])
        lateral[:, self._padding] = np.inf
        k = np.argmin(lateral, axis=2)  # (H, P) each path's nearest segment
        p = np.arange(len(self.paths))[None]
        nearest = np.take_along_axis(lateral, k[..., None], axis=2)[..., 0]
        on = (nearest < self.lateral) & ((direction[:, None, :] * self._segments[p, k]).sum(axis=2) > self.alignment * self._lengths[p, k])
        if turns is not None:
            on &= (turns[:, None] < 0) | (turns[:, None] == self.turns[None])
        arcs = self._arc[p, k] + np.take_along_axis(along, k[..., None], axis=2)[..., 0] * self._lengths[p, k]  # (H, P)
        return [(q, np.flatnonzero(on[:, q]), arcs[on[:, q], q]) for q in np.flatnonzero(on.any(axis=0))]

    def predict(self, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, heading: np.ndarray, times: np.ndarray,
                turns: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Predicted centres of H vehicles at ``times`` (T,): (owner (K,), x (K, T), y (K, T)),
        one row per path a vehicle is on (:meth:`locate`) and one at constant velocity for a
        vehicle on none."""
        speed = np.hypot(vx, vy)
        owners, xs, ys = [], [], []
        matched = np.zeros(x.size, dtype=bool)
        for p, index, arc in self.locate(x, y, heading, turns):
            path = self.paths[p]
            arcs = arc[:, None] + speed[index, None] * times[None]  # (M, T)
            end, last = self._ends[p]
            beyond = np.maximum(arcs - end, 0.0)  # past the end: straight on
            xs.append(np.interp(arcs, path.arc, path.points[:, 0]) + beyond * last[0])
            ys.append(np.interp(arcs, path.arc, path.points[:, 1]) + beyond * last[1])
            owners.append(index)
            matched[index] = True
        free = np.flatnonzero(~matched)
        owners.append(free)
        xs.append(x[free, None] + vx[free, None] * times[None])
        ys.append(y[free, None] + vy[free, None] * times[None])
        return np.concatenate(owners), np.concatenate(xs), np.concatenate(ys)

    @staticmethod
    def closest(prediction: tuple[np.ndarray, np.ndarray, np.ndarray], ego_x: np.ndarray, ego_y: np.ndarray,
                count: int) -> tuple[np.ndarray, np.ndarray]:
        """Per vehicle, the closest its predictions come to the ego at ``ego_x, ego_y`` (T,)
        and the time index of it: ((H,) distance [m], (H,) int), over all its paths."""
        owner, px, py = prediction
        gap = np.hypot(px - ego_x[None], py - ego_y[None])  # (K, T)
        k = np.argmin(gap, axis=1)
        best = gap[np.arange(k.size), k]
        distance, when = np.full(count, np.inf), np.zeros(count, dtype=np.int64)
        for j in np.argsort(-best, kind="stable"):  # the smallest written last
            distance[owner[j]], when[owner[j]] = best[j], k[j]
        return distance, when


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


def _clip(values, low: float = -1.0, high: float = 1.0):
    """``np.clip``'s values (NaN kept) without its Python wrapper, which costs more than the
    clip itself on the few values of one graph (build_graph runs at every decision)."""
    return np.minimum(np.maximum(values, low), high)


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
    (:meth:`covers`); :func:`graph_builder` leaves the other options to build_graph."""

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
