"""The highway-env backend: the only module that imports highway-env.

It runs highway-env 1.12.1's intersection (the simulator of the paper), configured from the
same scenario XML as SUMO as far as that simulator allows, and hands the MDP the same raw
states and flags as the SUMO backend: vehicles in the common frame (highway-env's y axis
points south, so y and headings are mirrored), the ego's crash, arrival and on-road flags.
The ego is driven by the shared speed controller (:mod:`cgrl_sumo.sim.control`): highway-env's
own lateral controller steers it along its route, and its acceleration is replaced every
simulation frame by the one that yields the shared controller's next speed.

Env id: the env subclasses ``ConnectedLaneIntersectionEnv``, the class behind
``intersection-v2``: its HVs find their leader across connected lanes (the v1.12
neighbour-search fix), where v0's miss leaders on the next lane and crash into each other
in the junction, which SUMO's car-following never does.

What is honoured from the scenario: HV count, IDM parameters (Table I), desired speed,
vehicle lengths and widths, step length (simulation frequency), decision interval (policy
frequency), duration, the geometry (lane width, 30 m arms, junction boundary 8 m from the
centre as in the SUMO net; highway-env's own road has 100 m arms and an 11 m boundary),
the ego's route, depart position and speed, arrival position, clearance and the action
ladder. What differs: turns follow highway-env's circular arcs (radii 6 m and 10 m), not
SUMO's internal lanes; HVs yield through highway-env's priority regulation, not SUMO's
junction model; highway-env has no insertion queue, so an arrival of the shared demand
(:mod:`cgrl_sumo.sim.demand`) waits in ``_pending`` until its arm entry has room. Warned once: a user's own net is not read (only
its arm length and lane width are), and ``speed_dev`` is ignored.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.observation import ObservationType
from highway_env.envs.intersection_env import ConnectedLaneIntersectionEnv
from highway_env.road.lane import CircularLane, LineType, StraightLane
from highway_env.road.regulation import RegulatedRoad
from highway_env.road.road import RoadNetwork
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle

from cgrl_sumo.config import EgoConfig, TrafficConfig
from cgrl_sumo.errors import InputError
from cgrl_sumo.log import log_once
from cgrl_sumo.sim.control import next_speed
from cgrl_sumo.sim.demand import Demand
from cgrl_sumo.sim.road_users import RoadUserDemand, hv_size
from cgrl_sumo.sim.scenario import NETWORK_DIR, Scenario
from cgrl_sumo.sim.vehicles import StepFlags, Vehicles

# The bundled net's arms by highway-env corner: 0 south, 1 west, 2 north, 3 east.
CORNERS = {"s": 0, "w": 1, "n": 2, "e": 3}
ARMS = {str(c): arm for arm, c in CORNERS.items()}  # highway-env's corner digit -> the bundled net's arm


def _lane_of_edge(edge: str, where: str) -> tuple[str, str, int]:
    arm, _, direction = edge.partition("_")
    if arm not in CORNERS or direction not in ("in", "out"):
        raise InputError(
            f"{where}: <ego> {edge}: the highway backend knows the bundled four-arm edges only "
            "(s_in, s_out, w_in, w_out, n_in, n_out, e_in, e_out)"
        )
    c = CORNERS[arm]
    return (f"o{c}", f"ir{c}", 0) if direction == "in" else (f"il{c}", f"o{c}", 0)


class ClosestLane:
    """``RoadNetwork.get_closest_lane_index`` of a road of straight and circular lanes, over
    all its lanes at once: the same index, from bitwise the same distances.

    highway-env calls it for every vehicle at every simulation frame (``on_state_update``)
    and computes each lane's ``distance_with_heading`` in Python, about 40 % of an env step
    of the intersection (cProfile). Here each lane's local coordinates are one batched
    matmul, which rounds as ``np.dot`` of two 2-vectors does (a fused multiply-add; a plain
    product and sum does not), and every other operation is the lane's own in the lane's
    order, so ties break as they do there (``tests/envs/test_highway_env.py``)."""

    def __init__(self, network: RoadNetwork):
        indexes, lanes = [], []
        for origin, targets in network.graph.items():
            for target, parallel in targets.items():
                for k, lane in enumerate(parallel):
                    indexes.append((origin, target, k))
                    lanes.append(lane)
        straight = [lane for lane in lanes if isinstance(lane, StraightLane)]
        circular = [lane for lane in lanes if isinstance(lane, CircularLane)]
        if len(straight) + len(circular) != len(lanes):
            raise TypeError("ClosestLane: a road of StraightLane and CircularLane only")
        self.indexes = indexes
        self._order = np.array([k for k, lane in enumerate(lanes) if isinstance(lane, StraightLane)]
                               + [k for k, lane in enumerate(lanes) if isinstance(lane, CircularLane)])
        self._straight = len(straight)
        self._origin = np.array([lane.start for lane in straight] + [lane.center for lane in circular], dtype=float)  # (K, 2)
        self._axes = np.array([np.stack([lane.direction, lane.direction_lateral], axis=1) for lane in straight],
                              dtype=float).reshape(-1, 2, 2)  # (Ks, 2, 2): longitudinal | lateral
        self._length = np.array([lane.length for lane in straight + circular], dtype=float)
        self._heading = np.array([lane.heading for lane in straight], dtype=float)
        self._phase = np.array([lane.start_phase for lane in circular], dtype=float)
        self._sense = np.array([lane.direction for lane in circular], dtype=float)
        self._radius = np.array([lane.radius for lane in circular], dtype=float)
        self._quarter = np.pi / 2 * self._sense

    def distances(self, position: np.ndarray, heading: float | None = None) -> np.ndarray:
        """Every lane's ``distance_with_heading(position, heading)``, in the network's order."""
        ns = self._straight
        delta = (position - self._origin)[:, None, :]  # (K, 1, 2)
        straight = (delta[:ns] @ self._axes)[:, 0]  # (Ks, 2) StraightLane.local_coordinates
        arc = delta[ns:]
        phi = np.arctan2(arc[:, 0, 1], arc[:, 0, 0])  # CircularLane.local_coordinates
        phi = self._phase + ((phi - self._phase + np.pi) % (2 * np.pi) - np.pi)
        radius = np.sqrt((arc @ arc.transpose(0, 2, 1))[:, 0, 0])  # np.linalg.norm
        s = np.concatenate([straight[:, 0], self._sense * (phi - self._phase) * self._radius])
        r = np.concatenate([straight[:, 1], self._sense * (self._radius - radius)])
        distance = np.abs(r) + np.maximum(s - self._length, 0) + np.maximum(0 - s, 0)
        if heading is not None:
            along = np.concatenate([self._heading, self._sense * s[ns:] / self._radius + self._phase + self._quarter])
            distance = distance + np.abs((heading - along + np.pi) % (2 * np.pi) - np.pi)
        ordered = np.empty_like(distance)
        ordered[self._order] = distance
        return ordered

    def __call__(self, position: np.ndarray, heading: float | None = None) -> tuple[str, str, int]:
        return self.indexes[int(np.argmin(self.distances(position, heading)))]


class ClosestLaneNetwork(RoadNetwork):
    """highway-env's road network whose ``get_closest_lane_index`` asks :class:`ClosestLane`:
    every vehicle asks it every frame, the same answer, about 3x faster. :meth:`index_lanes`
    once its lanes are all added; until then highway-env's own search answers."""

    def __init__(self) -> None:
        super().__init__()
        self._closest: ClosestLane | None = None

    def index_lanes(self) -> None:
        self._closest = ClosestLane(self)

    def get_closest_lane_index(self, position: np.ndarray, heading: float | None = None) -> tuple[str, str, int]:
        if self._closest is None:
            return super().get_closest_lane_index(position, heading)
        return self._closest(position, heading)


class _NoObservation(ObservationType):
    """highway-env's own observation, which nothing reads: the MDP builds its graph from
    :meth:`HighwayBackend.vehicles`. Empty, so a reset skips the Kinematics table highway-env
    would build and normalise with pandas (about 40 % of a reset); it draws no random numbers
    either way (the table's order is ``sorted``)."""

    def space(self) -> spaces.Space:
        return spaces.Box(0.0, 0.0, shape=(0,), dtype=np.float32)

    def observe(self) -> np.ndarray:
        return np.zeros(0, dtype=np.float32)


class _PredictOnce:
    """A vehicle that predicts its constant-speed trajectory once per state. highway-env's
    regulation (``RegulatedRoad.enforce_road_rules``) checks every pair of vehicles and
    predicts both trajectories for each pair, so each vehicle's n - 1 times with the same
    inputs; the prediction is a function of the vehicle's position, speed, lane, route and the
    prediction times (on a fixed road), which key the kept one. Bitwise the same predictions,
    so the same episodes (``tests/envs/test_highway_env.py``)."""

    _predicted: tuple | None = None  # (key, the prediction) of the last state asked

    def predict_trajectory_constant_speed(self, times: np.ndarray):
        key = (float(self.position[0]), float(self.position[1]), float(self.speed), self.lane_index,
               tuple(self.route or ()), times.tobytes())
        kept = self._predicted
        if kept is not None and kept[0] == key:
            return kept[1]
        predicted = super().predict_trajectory_constant_speed(times)
        self._predicted = (key, predicted)
        return predicted


class _ScenarioIntersection:
    """Mixin over highway-env's intersection env: scenario-sized arms, scenario traffic."""

    backend: HighwayBackend

    def define_spaces(self) -> None:
        super().define_spaces()  # the action type: highway-env's reset samples from its space
        self.observation_type = _NoObservation(self)
        self.observation_space = self.observation_type.space()

    def _make_road(self) -> None:
        """highway-env's four-way road (same nodes, lanes, priorities and regulation),
        sized like the SUMO net: lanes of the net's width, the junction boundary at
        2 lane widths from the centre (SUMO's 8 m; highway-env hard-codes 11 m), arms of
        the ego origin's length (highway-env: 100 m)."""
        width, length = self.backend.lane_width, self.backend.arm_length
        right_radius = 1.5 * width  # boundary = right_radius + width / 2 = 2 widths
        left_radius = right_radius + width
        outer = right_radius + width / 2
        net = ClosestLaneNetwork()
        n, c, s = LineType.NONE, LineType.CONTINUOUS, LineType.STRIPED
        for corner in range(4):
            angle = np.radians(90 * corner)
            priority = 3 if corner % 2 else 1  # east-west is the main road
            rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
            def at(x, y, rotation=rotation):
                return rotation @ np.array([x, y])

            net.add_lane(f"o{corner}", f"ir{corner}", StraightLane(
                at(width / 2, length + outer), at(width / 2, outer), line_types=[s, c], priority=priority, speed_limit=10.0))
            net.add_lane(f"ir{corner}", f"il{(corner - 1) % 4}", CircularLane(
                at(outer, outer), right_radius, angle + np.radians(180), angle + np.radians(270),
                line_types=[n, c], priority=priority, speed_limit=10.0))
            net.add_lane(f"ir{corner}", f"il{(corner + 1) % 4}", CircularLane(
                at(-left_radius + width / 2, left_radius - width / 2), left_radius, angle, angle + np.radians(-90),
                clockwise=False, line_types=[n, n], priority=priority - 1, speed_limit=10.0))
            net.add_lane(f"ir{corner}", f"il{(corner + 2) % 4}", StraightLane(
                at(width / 2, outer), at(width / 2, -outer), line_types=[s, n], priority=priority, speed_limit=10.0))
            net.add_lane(f"il{(corner - 1) % 4}", f"o{(corner - 1) % 4}", StraightLane(
                rotation @ np.array([outer, width / 2]), rotation @ np.array([length + outer, width / 2]),
                line_types=[n, c], priority=priority, speed_limit=10.0))
        net.index_lanes()
        self.road = RegulatedRoad(
            network=net, np_random=self.np_random, record_history=False,
            neighbour_vehicles_connected_lanes=self.config["neighbour_vehicles_connected_lanes"],
        )

    def _make_vehicles(self, n_vehicles: int = 10) -> None:
        self.backend.populate(self)

    def step(self, action):  # the backend advances the road itself
        raise RuntimeError("cgrl_sumo drives this env through HighwayBackend.advance")


class ScenarioIntersectionEnv(_ScenarioIntersection, ConnectedLaneIntersectionEnv):
    """intersection-v2 (HVs see leaders across connected lanes, highway-env 1.12) on the
    backend's scenario. highway-env resets inside ``__init__``, so the backend comes first."""

    def __init__(self, backend: HighwayBackend, config: dict):
        self.backend = backend
        super().__init__(config=config)


class ScenarioHV(_PredictOnce, IDMVehicle):
    """An HV of the scenario: IDM of paper Table I on highway-env's IDMVehicle (its gap is
    centre to centre, so the jam distance is s0 + length), the scenario's size, and its turn
    at the junction. The parameters are set before highway-env's constructor, which reads
    the size (its ``diagonal``)."""

    def __init__(self, road, position: np.ndarray, heading: float, speed: float, traffic: TrafficConfig, turn: int = -1,
                 size: tuple[int, float, float] = (0, 0.0, 0.0)):
        self.kind, length, width = size  # kind code and size of the mix's type; 0 sizes: the scenario's car
        self.LENGTH, self.WIDTH = (length, width) if length else (traffic.length, traffic.width)
        self.COMFORT_ACC_MAX, self.COMFORT_ACC_MIN = traffic.accel, -traffic.decel
        self.TIME_WANTED, self.DISTANCE_WANTED, self.DELTA = traffic.tau, traffic.min_gap + self.LENGTH, traffic.delta
        self.turn = turn  # its turn code at the junction (vehicles.TURNS), -1 if none is left
        super().__init__(road, position, heading, speed)


class ScenarioEgo(_PredictOnce, ControlledVehicle):
    """The ego, of the scenario's size, steered by highway-env's controller along its route."""

    def __init__(self, road, position: np.ndarray, heading: float, speed: float, ego: EgoConfig):
        self.LENGTH, self.WIDTH = ego.length, ego.width
        super().__init__(road, position, heading, speed)


class HighwayBackend:
    """highway-env's intersection behind the backend interface of the SUMO backend."""

    name = "highway"

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        where = str(scenario.path)
        ego, traffic, env_cfg = scenario.ego, scenario.traffic, scenario.env
        self.origin_lane = _lane_of_edge(ego.origin, where)
        self.destination_lane = _lane_of_edge(ego.destination, where)
        if self.origin_lane[0][0] != "o" or self.destination_lane[0][:2] != "il":
            raise InputError(f"{where}: <ego> origin: the highway backend drives from an *_in edge to an *_out edge")
        self.arm_length = scenario.net.edge_lengths[ego.origin]
        self.lane_width = scenario.net.lane_width
        if scenario.net_file.parent != NETWORK_DIR:
            log_once(f"highway backend: {scenario.net_file.name} is not read; highway-env builds its own junction with "
                     f"{self.arm_length:.0f} m arms")
        if scenario.pedestrians.enabled or scenario.cyclists.enabled:
            section = "pedestrians" if scenario.pedestrians.enabled else "cyclists"
            raise InputError(f"{where}: <{section}> rate: the highway backend has no pedestrians or cyclists "
                             "(highway-env models vehicles only); use --backend sumo")
        if traffic.speed_dev and not traffic.mix:
            log_once("highway backend: traffic speed_dev is ignored; every HV drives the desired speed")
        # the mix's types (their lengths and widths; IDM as the scenario's cars) and desired speeds
        self._mix = RoadUserDemand(traffic, scenario.pedestrians, scenario.cyclists, (), {}, []) if traffic.mix else None

        from cgrl_sumo.sim.network import route_turns

        self._turn_codes = route_turns(scenario.net_file, scenario.junction)  # the bundled net's, as highway-env's road mirrors it
        self._via: dict = {}
        if scenario.graph.rule == "conflict":
            from cgrl_sumo.sim.network import conflict_lanes

            self._via = conflict_lanes(scenario.net_file, scenario.junction, ego.origin, ego.destination).via
        self.ego = None
        self.demand = Demand(traffic, scenario.net)
        self._pending: list[tuple[str, str]] = []
        self._rng = np.random.default_rng(0)
        self._episodes_recorded: int | None = None  # resets since record_arrivals, while recording
        self.env = ScenarioIntersectionEnv(
            self, config={
                "simulation_frequency": int(round(1.0 / env_cfg.step_length)),
                "policy_frequency": 1.0 / env_cfg.decision_interval,
                "duration": env_cfg.duration,
                "destination": self.destination_lane[1],
                "initial_vehicle_count": traffic.hv_count,
                "controlled_vehicles": 1,
                "offroad_terminal": False,
            }
        )
        self._time = 0.0
        self._accel = scenario.graph.accelerations  # the observation asks for accelerations
        self._speed_before: dict = {}  # id -> (vehicle, speed) before the last simulation step
        self._crossing_time = math.nan
        self.closed = False

    # ------------------------------------------------------------------ traffic

    def _add_hv(self, env, lane_index, longitudinal: float, destination: str | None, turn: int = -1) -> bool:
        """An HV at a lane position unless that is within one slot of another vehicle;
        ``turn`` is its turn code at the junction (``vehicles.TURNS``), -1 if none is left."""
        traffic = self.scenario.traffic
        lane = env.road.network.get_lane(lane_index)  # as highway-env's make_on_lane
        size, speed = (0, 0.0, 0.0), traffic.desired_speed
        if self._mix is not None:
            hv_type, speed = self._mix.hv()
            size = hv_size(hv_type, traffic)
        vehicle = ScenarioHV(env.road, lane.position(longitudinal, 0), lane.heading_at(longitudinal), speed, traffic, turn, size)
        slot = traffic.length + traffic.min_gap
        if any(np.linalg.norm(v.position - vehicle.position) < slot for v in env.road.vehicles):
            return False
        vehicle.target_speed = speed
        vehicle.plan_route_to(destination or lane_index[1])
        env.road.vehicles.append(vehicle)
        return True

    def _destination(self, exit_edge: str) -> str:
        """highway-env's destination node of a SUMO exit edge (``w_out`` -> ``o1``)."""
        return f"o{CORNERS[exit_edge.partition('_')[0]]}"

    def _clear_departed(self, env) -> None:
        """Removes HVs whose front reached the end of their exit lane, as SUMO does
        (highway-env's own ``_clear_vehicles`` assumes 100 m arms)."""
        def leaving(v) -> bool:
            return v.lane_index[0].startswith("il") and v.lane.local_coordinates(v.position)[0] + v.LENGTH / 2 >= v.lane.length

        env.road.vehicles = [v for v in env.road.vehicles if v is self.ego or not leaving(v)]

    def _arrivals(self, env) -> None:
        """The demand's new HVs (:class:`Demand`); highway-env has no insertion queue, so an
        arrival whose arm entry has no room waits in ``_pending`` and enters when it has."""
        in_scene = len(env.road.vehicles) - (self.ego is not None) + len(self._pending)
        self._pending += self.demand.arrivals(self._rng, self.scenario.env.step_length, in_scene)
        waiting = []
        for entry, exit in self._pending:
            if not self._add_hv(env, _lane_of_edge(entry, ""), 0.0, self._destination(exit), self._turn_codes.get((entry, exit), -1)):
                waiting.append((entry, exit))
        self._pending = waiting

    def populate(self, env) -> None:
        """Initial traffic (the demand's placements), warm-up, then the ego (as SUMO)."""
        traffic, ego_cfg = self.scenario.traffic, self.scenario.ego
        self.ego = None
        self._pending = []
        for placement in self.demand.initial(self._rng):
            # SUMO positions are front bumpers; highway-env's are centres
            destination = self._destination(placement.exit) if placement.exit else None
            turn = self._turn_codes.get((placement.edge, placement.exit), -1) if placement.exit else -1
            self._add_hv(env, _lane_of_edge(placement.edge, ""), placement.position - traffic.length / 2, destination, turn)
        frames = int(round(self.scenario.env.warmup / self.scenario.env.step_length))
        dt = self.scenario.env.step_length
        for _ in range(frames):
            env.road.act()
            env.road.step(dt)
            self._clear_departed(env)
            self._arrivals(env)

        lane = env.road.network.get_lane(self.origin_lane)
        position = lane.position(ego_cfg.depart_pos - ego_cfg.length / 2, 0.0)  # depart_pos is the front, as SUMO
        ego = ScenarioEgo(env.road, position, lane.heading_at(ego_cfg.depart_pos), ego_cfg.depart_speed, ego_cfg)
        ego.plan_route_to(self.destination_lane[1])
        ego.target_speed = ego_cfg.depart_speed
        env.road.vehicles = [ego] + [
            v for v in env.road.vehicles if np.linalg.norm(v.position - ego.position) >= ego_cfg.clearance
        ]
        env.controlled_vehicles = [ego]
        self.ego = ego

    # ------------------------------------------------------------------ episode

    def reset(self, seed: int) -> None:
        if self._episodes_recorded is not None:
            self._episodes_recorded += 1
        self._speed_before = {}  # accelerations read 0 at the reset
        self._rng = np.random.default_rng(seed)
        if self._mix is not None:
            self._mix.reset(seed)
        self._time = 0.0
        self._crossing_time = math.nan
        self.env.reset(seed=seed)

    def advance(self, target_speed: float) -> StepFlags:
        env, ego, scenario = self.env, self.ego, self.scenario
        dt, ego_cfg = scenario.env.step_length, scenario.ego
        arrived = False
        for _ in range(scenario.env.substeps):
            env.road.act()  # IDM for HVs; the ego's own controller steers along its route
            ego.action["acceleration"] = (next_speed(ego.speed, target_speed, dt, ego_cfg) - ego.speed) / dt
            if self._accel:  # each vehicle's speed before the step, for its acceleration over the last one
                self._speed_before = {id(v): (v, v.speed) for v in env.road.vehicles}
            env.road.step(dt)
            self._clear_departed(env)
            self._arrivals(env)
            self._time += dt
            on_exit = ego.lane_index[:2] == self.destination_lane[:2]
            if on_exit and math.isnan(self._crossing_time):
                self._crossing_time = self._time
            if ego.crashed:
                break
            front = ego.lane.local_coordinates(ego.position)[0] + ego_cfg.length / 2  # as SUMO's lane position
            if on_exit and front >= ego_cfg.arrival_pos:
                arrived = True
                break
        return StepFlags(bool(ego.crashed), arrived, bool(ego.on_road), float(ego.speed), self._crossing_time,
                         "car" if ego.crashed else "")

    def vehicles(self) -> Vehicles:
        """Ego first; highway-env's (x, y south, heading clockwise) mirrored to y north."""
        others = [v for v in self.env.road.vehicles if v is not self.ego]
        ordered = [self.ego] + others
        rows = [(v.position[0], -v.position[1], v.speed, -v.heading) for v in ordered]
        turns = None
        if self.scenario.graph.intentions:
            ego = self._turn_codes.get((self.scenario.ego.origin, self.scenario.ego.destination), -1)
            turns = [ego] + [v.turn for v in others]
        lanes = [self._sumo_lane(v.lane_index) for v in ordered] if self.scenario.graph.rule == "conflict" else None
        accel = None
        if self._accel:  # over the last simulation step, as SUMO's; 0 for a vehicle that just appeared
            dt = self.scenario.env.step_length
            before = [self._speed_before.get(id(v), (None, 0.0)) for v in ordered]  # (the vehicle, its speed): ids get reused
            accel = [(v.speed - speed) / dt if seen is v else 0.0 for v, (seen, speed) in zip(ordered, before)]
        vehicles = Vehicles.from_rows(["ego"] + [f"hv{id(v)}" for v in others], rows, turns, lanes, accel)
        if self.scenario.graph.road_users:  # each one's kind and size (every HV a car without a mix)
            vehicles = vehicles._replace(kinds=np.array([0] + [v.kind for v in others], dtype=np.int8),
                                         length=np.array([v.LENGTH for v in ordered]), width=np.array([v.WIDTH for v in ordered]))
        return vehicles

    def _sumo_lane(self, lane_index) -> str:
        """highway-env's lane index as the bundled SUMO net's lane id (approach, exit, or the
        connection's internal lane), for the conflict graph."""
        start, end, k = lane_index
        arm = ARMS
        if start.startswith("o") and end.startswith("ir"):
            return f"{arm[start[1:]]}_in_{k}"
        if start.startswith("il") and end.startswith("o"):
            return f"{arm[start[2:]]}_out_{k}"
        if start.startswith("ir") and end.startswith("il"):
            return self._via.get((f"{arm[start[2:]]}_in_0", f"{arm[end[2:]]}_out_0"), "")
        return ""

    def relevant_ids(self) -> None:
        """highway-env has no ground truth of who constrains the ego."""
        return None

    def set_ego_driver(self, driver: str) -> None:
        """The agent drives the ego; highway-env has no driver of SUMO's kind."""
        if driver != "agent":
            raise InputError(f"ego_driver {driver!r}: SUMO's own driver runs on the sumo backend only, not on highway")

    def record_arrivals(self) -> None:
        self._episodes_recorded = 0

    def recorded_arrivals(self) -> list[tuple]:
        """No HV enters in the raw pass (:meth:`simulate_raw`): an empty record per episode."""
        count, self._episodes_recorded = self._episodes_recorded or 0, None
        return [()] * count

    @property
    def work_dir(self) -> Path | None:
        return None  # highway-env writes no files

    def simulate_raw(self, steps: int, arrivals: tuple = ()) -> None:
        """Steps the road with nothing around it (the baseline of ``bench env``; no HV
        enters: ``arrivals`` is the SUMO backend's)."""
        for _ in range(steps):
            self.env.road.act()
            self.env.road.step(self.scenario.env.step_length)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.env.close()
