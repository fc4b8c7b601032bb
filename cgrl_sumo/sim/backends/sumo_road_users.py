"""The SUMO backend's road users besides the car HVs: the mix's vehicle types, cyclists and
pedestrians (SUMO persons, the striping model), inserted as :class:`~cgrl_sumo.sim.road_users.RoadUserDemand`
draws them, observed beside the vehicles and told apart by kind. The backend holds one
:class:`SumoRoadUsers` only when the scenario is mixed or its observation shows road-user
types; without it nothing here runs and the car tasks' episodes stay as they are.
"""

from __future__ import annotations

import math

import numpy as np

from cgrl_sumo.config import KINDS
from cgrl_sumo.sim.road_users import (
    BICYCLE,
    CAR,
    PEDESTRIAN,
    PERSON_LENGTH,
    PERSON_WIDTH,
    TWO_WHEELER,
    VEHICLE_TYPES,
    RoadUserDemand,
    crossing_walks,
    hv_size,
)

# SUMO options of a mixed scenario: contact between a vehicle and a person is a collision
# (SUMO registers it on crossings, walking areas and shared lanes), and persons walk without
# dawdling (the striping model's one random draw).
MIXED_OPTIONS = ("--intermodal-collision.action", "warn", "--pedestrian.model", "striping",
                 "--pedestrian.striping.dawdling", "0")


ROAD_SPEED_CAP = 50.0  # [m/s] the HV types' maxSpeed with traffic.road_speeds: the lanes' limits and the factor rule


def hv_type_id(hv_type: str) -> str:
    return "hv" if hv_type == "passenger" else f"hv_{hv_type}"


class SumoRoadUsers:
    """Pedestrians, cyclists and the vehicle mix of one SUMO backend (see the module).

    While the backend records an episode's arrivals (``bench env``), the cyclists and persons
    that enter after the reset are recorded beside the HVs as (time, kind, what, speed), kind
    one of :attr:`RECORDED`, for :meth:`replay` in the raw pass."""

    RECORDED = ("@cyclist", "@person")

    def __init__(self, backend):
        self.backend = backend
        scenario = backend.scenario
        self.scenario = scenario
        net = scenario.net
        walks = []
        if scenario.pedestrians.enabled:
            walks = crossing_walks(scenario.net_file, scenario.junction, scenario.pedestrians,
                                   (scenario.ego.entry, scenario.ego.exit), str(scenario.path))
        self.walks = walks
        self.walking = bool(walks)  # persons in the scene at all
        self.demand = RoadUserDemand(scenario.traffic, scenario.pedestrians, scenario.cyclists, net.entries,
                                     {e: net.exits_of(e) for e in net.entries}, walks)
        traffic, ego = scenario.traffic, scenario.ego
        # id -> (kind code, length, width) of every road user but the car HVs of a car-only scene
        self.sizes: dict[str, tuple[int, float, float]] = {}
        self.default = (CAR, traffic.length, traffic.width)
        self.ego_size = (CAR, ego.length, ego.width)
        self.cyclists: set[str] = set()
        self.persons: set[str] = set()
        self.serial = 0

    # ------------------------------------------------------------------ set-up

    def vtypes(self) -> str:
        """The routes file's vTypes of the mix's HV types, the cyclists and the persons."""
        t = self.scenario.traffic
        junction = f'jmIgnoreJunctionFoeProb="{0 if t.brake_in_junction else 1}"'
        top = ROAD_SPEED_CAP if t.road_speeds else t.desired_speed
        lines = []
        for name, v in VEHICLE_TYPES.items():
            lines.append(f'    <vType id="{hv_type_id(name)}" vClass="{v.vclass}" carFollowModel="IDM" accel="{v.accel}" '
                         f'decel="{v.decel}" emergencyDecel="{v.emergency_decel}" tau="{t.tau}" minGap="{t.min_gap}" '
                         f'delta="{t.delta}" maxSpeed="{top}" speedFactor="1" speedDev="0" length="{v.length}" '
                         f'width="{v.width}" {junction}/>')
        b = BICYCLE
        lines.append(f'    <vType id="cyclist" vClass="bicycle" carFollowModel="IDM" accel="{b.accel}" decel="{b.decel}" '
                     f'emergencyDecel="{b.emergency_decel}" tau="{t.tau}" minGap="{b.min_gap}" delta="{t.delta}" '
                     f'maxSpeed="{self.scenario.cyclists.speed}" speedFactor="1" speedDev="0" length="{b.length}" '
                     f'width="{b.width}" {junction}/>')
        lines.append(f'    <vType id="person" vClass="pedestrian" speedFactor="1" speedDev="0" length="{PERSON_LENGTH}" '
                     f'width="{PERSON_WIDTH}" maxSpeed="{self.scenario.pedestrians.speed}"/>')
        return "\n".join(lines) + "\n"

    # ------------------------------------------------------------------ episode

    def reset(self, seed: int) -> None:
        self.demand.reset(seed)
        self.sizes = {}
        self.cyclists, self.persons = set(), set()
        self.serial = 0
        for walk, position, speed in self.demand.initial_persons():
            self._add_person(walk, position, speed)

    def hv_type(self, vid: str) -> tuple[str, float | None]:
        """The type id an HV is added with and its desired speed (None: its type's own); with
        road speeds its speed factor instead."""
        traffic = self.scenario.traffic
        if not traffic.draws_speeds:
            return "hv", None
        hv_type, speed = self.demand.hv()
        if traffic.road_speeds:
            speed /= traffic.desired_speed  # the factor the draw applied
        self.sizes[vid] = hv_size(hv_type, traffic)
        return hv_type_id(hv_type), speed

    def step(self, departed_persons, arrived, arrived_persons, routes: dict, add: bool = True) -> None:
        """After a simulation step: subscribe to the persons that entered, forget the road users
        that left, and (``add``) add this step's cyclists and persons."""
        sumo, tc = self.backend.sumo, self.backend.tc
        for pid in departed_persons:
            sumo.person.subscribe(pid, (tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED))
        self.cyclists.difference_update(arrived)
        self.persons.difference_update(arrived_persons)
        if not add:
            return
        for arrival in self.demand.arrivals(self.backend._dt, len(self.cyclists), len(self.persons)):
            if arrival.kind == "cyclist":
                self._add_cyclist(routes[arrival.what], arrival.speed)
            else:
                self._add_person(arrival.what, None, arrival.speed)

    def others(self) -> int:
        """Cyclists and persons in the scene or waiting to enter (not HVs: the cap is theirs)."""
        return len(self.cyclists) + len(self.persons)

    def _record(self, kind: str, what, speed: float) -> None:
        log = self.backend._episode_log
        if log is not None:
            log.append((self.backend.sumo.simulation.getTime(), kind, what, speed))

    def replay(self, time: float, kind: str, what, speed: float) -> None:
        """A recorded cyclist or person, handed to SUMO to enter at ``time`` (the raw pass)."""
        if kind == "@cyclist":
            self._add_cyclist(what, speed, depart=f"{time:.3f}")
        else:
            self._add_person(what, None, speed, depart=time)

    def _add_cyclist(self, route: tuple[str, str], speed: float, depart: str = "now") -> None:
        vid = f"bike{self.serial}"
        self.serial += 1
        name, position = route
        if depart == "now":
            self._record("@cyclist", route, speed)
        self.backend.sumo.vehicle.add(vid, name, typeID="cyclist", departLane="best", departPos=position, departSpeed="max",
                                      depart=depart)
        self.backend.sumo.vehicle.setMaxSpeed(vid, speed)
        self.sizes[vid] = (TWO_WHEELER, BICYCLE.length, BICYCLE.width)
        self.cyclists.add(vid)

    def _add_person(self, walk, position: float | None, speed: float, depart: float = -3) -> None:
        person = self.backend.sumo.person
        pid = f"ped{self.serial}"
        self.serial += 1
        if depart == -3 and position is None:
            self._record("@person", walk, speed)
        person.add(pid, walk.start, walk.depart_pos if position is None else position, depart=depart, typeID="person")  # -3: now
        person.appendWalkingStage(pid, [walk.start, walk.end], walk.arrival_pos)
        person.setSpeed(pid, speed)
        self.sizes[pid] = (PEDESTRIAN, PERSON_LENGTH, PERSON_WIDTH)
        self.persons.add(pid)

    # ------------------------------------------------------------------ observation

    def person_rows(self) -> tuple[list[str], list[tuple]]:
        """The persons' ids and (x, y, vx, vy, heading, accel) rows, centres in the common frame."""
        from cgrl_sumo.sim.vehicles import sumo_angle_to_heading

        tc = self.backend.tc
        cx, cy = self.backend._centre
        ids, rows = [], []
        if not self.walking:
            return ids, rows
        for pid, values in self.backend.sumo.person.getAllSubscriptionResults().items():
            if tc.VAR_POSITION not in values:
                continue
            x, y = values[tc.VAR_POSITION]
            heading = sumo_angle_to_heading(values[tc.VAR_ANGLE])
            v = values[tc.VAR_SPEED]
            ids.append(pid)
            rows.append((x - cx, y - cy, v * math.cos(heading), v * math.sin(heading), heading, 0.0))
        return ids, rows

    def size_of(self, vid: str) -> tuple[int, float, float]:
        if vid == "ego":
            return self.ego_size
        return self.sizes.get(vid, self.default)

    def kinds(self, ids) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(V,) kind codes, lengths and widths [m] of ``ids``."""
        sizes = [self.size_of(vid) for vid in ids]
        codes, lengths, widths = zip(*sizes) if sizes else ((), (), ())
        return np.array(codes, dtype=np.int8), np.array(lengths), np.array(widths)

    def half_length(self, vid: str) -> float:
        return self.size_of(vid)[1] / 2

    def collided_with(self, collisions) -> str:
        """The kind of what the ego collided with, from SUMO's collisions of the step."""
        for c in collisions:
            if "ego" in (c.collider, c.victim):
                other = c.victim if c.collider == "ego" else c.collider
                return KINDS[self.size_of(other)[0]]
        return "unknown"

    def relevant_persons(self, distance: float) -> set[str]:
        """The persons on, or walking onto, a crossing the ego has still to pass within
        ``distance`` metres along its route: what SUMO makes its own driver wait for."""
        sumo = self.backend.sumo
        ahead = self._crossings_ahead(distance)
        if not ahead:
            return set()
        found = set()
        for pid in self.persons:
            try:
                road = sumo.person.getRoadID(pid)
                if road in ahead or (road.startswith(":") and sumo.person.getNextEdge(pid) in ahead):
                    found.add(pid)
            except Exception:  # noqa: BLE001 - a person that left this step
                continue
        return found

    def _crossings_ahead(self, distance: float) -> set[str]:
        from cgrl_sumo.sim.road_users import junction_crossings

        scenario, sumo = self.scenario, self.backend.sumo
        crossings = junction_crossings(scenario.net_file, scenario.junction)
        road = sumo.vehicle.getRoadID("ego")
        ego = scenario.ego
        if road in ego.destination_route:
            return set()
        ahead = {c for c, edges in crossings.items() if ego.exit in edges}
        if not road.startswith(":"):  # before the junction: its entry's crossing too, when near
            to_junction = sumo.lane.getLength(sumo.vehicle.getLaneID("ego")) - sumo.vehicle.getLanePosition("ego")
            if road == ego.entry and to_junction > distance:
                return set()
            ahead |= {c for c, edges in crossings.items() if ego.entry in edges}
        return ahead

