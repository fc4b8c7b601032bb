"""The road users besides the car HVs, independent of any simulator: the vehicle types of the
mix, the junction's crossings and the pedestrians' walks over them, and the seeded draws of
who arrives (:class:`RoadUserDemand`). The SUMO backend inserts what these draws say.

Every draw here comes from a generator of its own, seeded from the episode's seed, so a
scenario without a mix, pedestrians or cyclists draws nothing and its episodes stay those of
the car tasks, and a mixed episode is the same on every run of its seed.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np

from cgrl_sumo.config import KINDS, MIX_TYPES, CyclistConfig, PedestrianConfig, TrafficConfig
from cgrl_sumo.errors import InputError


class VehicleType(NamedTuple):
    """A road user's SUMO vehicle class and SUMO 1.28's defaults for it."""

    vclass: str
    length: float  # [m]
    width: float  # [m]
    accel: float  # [m/s^2]
    decel: float  # [m/s^2] comfortable
    emergency_decel: float  # [m/s^2]
    min_gap: float  # [m]


# SUMO's defaults of each vehicle class (sumo.dlr.de/docs/Vehicle_Type_Parameter_Defaults.html,
# as libsumo's vehicletype getters read them); "passenger" is the scenario's own car (TrafficConfig).
VEHICLE_TYPES = {
    "delivery": VehicleType("delivery", 6.5, 2.16, 2.6, 4.5, 9.0, 2.5),
    "truck": VehicleType("truck", 7.1, 2.4, 1.3, 4.0, 7.0, 2.5),
    "bus": VehicleType("bus", 12.0, 2.5, 1.2, 4.0, 7.0, 2.5),
    "motorcycle": VehicleType("motorcycle", 2.2, 0.9, 6.0, 10.0, 10.0, 2.5),
}
BICYCLE = VehicleType("bicycle", 1.6, 0.65, 1.2, 3.0, 7.0, 0.5)
PERSON_LENGTH, PERSON_WIDTH = 0.215, 0.478  # [m] SUMO's default person type
KIND_CODE = {kind: code for code, kind in enumerate(KINDS)}  # Vehicles.kinds codes
CAR, HEAVY, TWO_WHEELER, PEDESTRIAN = range(len(KINDS))
SPEED_FACTOR_BOUNDS = (0.2, 2.0)  # SUMO's default speed-factor distribution is cut there too


def hv_size(hv_type: str, traffic: TrafficConfig) -> tuple[int, float, float]:
    """(kind code, length, width) of an HV type of the mix: ``passenger`` is the scenario's car."""
    length, width = (traffic.length, traffic.width) if hv_type == "passenger" else VEHICLE_TYPES[hv_type][1:3]
    return KIND_CODE[MIX_TYPES[hv_type]], length, width


class Walk(NamedTuple):
    """One direction over one crossing: a person appears on ``start`` at ``depart_pos``, walks
    over ``crossing`` and leaves on ``end`` at ``arrival_pos``."""

    crossing: str  # the crossing's edge id (":C_c2")
    start: str
    depart_pos: float  # [m]
    end: str
    arrival_pos: float  # [m]
    inbound: bool  # ``start`` leads into the junction (the person walks towards its end), else out of it
    room: float  # [m] along ``start`` from ``depart_pos`` to the junction


@lru_cache(maxsize=16)
def junction_crossings(net_file: Path, junction: str) -> dict[str, tuple[str, ...]]:
    """{crossing edge id: the road edges it crosses} at a junction (an empty dict: none)."""
    from cgrl_sumo.sim.network import sumolib_net

    net = sumolib_net(net_file)
    found = {}
    for edge in net.getEdges(withInternal=True):
        if edge.getFunction() == "crossing" and edge.getFromNode().getID() == junction:
            found[edge.getID()] = tuple(sorted(e.getID() for e in edge.getCrossingEdges()))
    return found


def _has_sidewalk(edge) -> bool:
    return any(lane.allows("pedestrian") for lane in edge.getLanes())


def crossing_walks(net_file: Path, junction: str, pedestrians: PedestrianConfig, ego_edges: tuple[str, str],
                   where: str = "scenario") -> list[Walk]:
    """The walks of a scenario's pedestrians: both directions over each chosen crossing that
    joins two sidewalks (an arm's incoming and outgoing edge). InputError naming what the net
    lacks when no crossing can be walked, or a named arm has no crossing."""
    from cgrl_sumo.sim.network import sumolib_net

    net = sumolib_net(net_file)
    crossings = junction_crossings(net_file, junction)
    if not crossings:
        raise InputError(f"{where}: <pedestrians> rate: junction {junction!r} of {Path(net_file).name} has no pedestrian "
                         "crossing (build the net with sidewalks and crossings, e.g. netconvert --sidewalks.guess "
                         "--crossings.guess, or set rate 0)")
    chosen = dict(crossings)
    names = pedestrians.crossings
    if names == ("ego",):
        chosen = {c: edges for c, edges in crossings.items() if set(edges) & set(ego_edges)}
    elif names != ("all",):
        chosen = {}
        for name in names:
            matches = {c: edges for c, edges in crossings.items() if name in edges}
            if not matches:
                raise InputError(f"{where}: <pedestrians> crossings: no crossing of junction {junction!r} crosses {name!r} "
                                 f"(crossings over: {', '.join(' '.join(e) for e in crossings.values())})")
            chosen |= matches
    walks = []
    node = net.getNode(junction)
    for crossing, edges in sorted(chosen.items()):
        incoming = [net.getEdge(e) for e in edges if net.getEdge(e).getToNode() is node]
        outgoing = [net.getEdge(e) for e in edges if net.getEdge(e).getFromNode() is node]
        if len(incoming) != 1 or len(outgoing) != 1 or not (_has_sidewalk(incoming[0]) and _has_sidewalk(outgoing[0])):
            continue  # a one-way arm, or one without a sidewalk on both sides: nobody to walk it here
        into, out = incoming[0], outgoing[0]
        approach = pedestrians.approach
        near_in = max(into.getLength() - approach, 0.0)  # on the incoming edge, approach metres before the junction
        near_out = min(approach, out.getLength())
        walks.append(Walk(crossing, into.getID(), near_in, out.getID(), near_out, True, into.getLength() - near_in))
        walks.append(Walk(crossing, out.getID(), near_out, into.getID(), near_in, False, near_out))
    if not walks:
        raise InputError(f"{where}: <pedestrians> crossings: none of the chosen crossings of junction {junction!r} joins "
                         f"two sidewalks of {Path(net_file).name} (an arm needs a sidewalk on its incoming and outgoing edge)")
    return walks


class Arrival(NamedTuple):
    """A road user the draws add in one step."""

    kind: str  # "hv", "cyclist" or "person"
    what: object  # hv: its type of the mix; cyclist: (entry, exit); person: its Walk
    speed: float  # [m/s] its desired speed


def speed_factor(rng: np.random.Generator, spread: float) -> float:
    """A desired-speed factor: normal around 1 with ``spread``, cut to SPEED_FACTOR_BOUNDS."""
    if spread <= 0:
        return 1.0
    low, high = SPEED_FACTOR_BOUNDS
    return float(min(max(1.0 + spread * rng.standard_normal(), low), high))


class RoadUserDemand:
    """The seeded draws of the mix, the cyclists and the pedestrians of one scenario."""

    def __init__(self, traffic: TrafficConfig, pedestrians: PedestrianConfig, cyclists: CyclistConfig,
                 entries: tuple[str, ...], exits: dict[str, tuple[str, ...]], walks: list[Walk]):
        self.traffic, self.pedestrians, self.cyclists = traffic, pedestrians, cyclists
        shares = traffic.mix_shares
        self.types = tuple(shares)
        self.shares = np.array([shares[t] for t in self.types])
        self.cumulative = np.cumsum(self.shares)
        self.entries, self.exits, self.walks = entries, exits, walks
        self.cyclist_rates = np.array([cyclists.rate_at(e) for e in entries])  # (E,) [cyclists/s]
        self.rng = np.random.default_rng(0)

    def reset(self, seed: int) -> None:
        """The draws of the episode of ``seed`` (a generator of their own)."""
        self.rng = np.random.default_rng([seed, 0x6D6978])

    def hv(self) -> tuple[str, float]:
        """An HV's type (the mix's draw; the car without a mix) and its desired speed, the
        scenario's times a factor of spread ``speed_dev``."""
        hv_type = "passenger"
        if self.types:
            k = int(np.searchsorted(self.cumulative, self.rng.random() * self.cumulative[-1], side="right"))
            hv_type = self.types[min(k, len(self.types) - 1)]
        return hv_type, self.traffic.desired_speed * speed_factor(self.rng, self.traffic.speed_dev)

    def arrivals(self, dt: float, cyclists_in: int, persons_in: int) -> list[Arrival]:
        """The cyclists and persons that arrive during one step of ``dt`` seconds."""
        out: list[Arrival] = []
        rng, cyclists, pedestrians = self.rng, self.cyclists, self.pedestrians
        if cyclists.enabled:
            hits = np.flatnonzero(rng.random(len(self.entries)) < self.cyclist_rates * dt)
            for i in hits.tolist():
                if cyclists_in >= cyclists.max_count:
                    break
                entry = self.entries[i]
                exits = self.exits[entry]
                exit = exits[int(rng.integers(len(exits)))]
                out.append(Arrival("cyclist", (entry, exit), cyclists.speed * speed_factor(rng, cyclists.speed_dev)))
                cyclists_in += 1
        if pedestrians.enabled and self.walks:
            hits = np.flatnonzero(rng.random(len(self.walks)) < pedestrians.rate / 2 * dt)
            for i in hits.tolist():
                if persons_in >= pedestrians.max_count:
                    break
                out.append(Arrival("person", self.walks[i], pedestrians.speed * speed_factor(rng, pedestrians.speed_dev)))
                persons_in += 1
        return out

    def initial_persons(self) -> list[tuple[Walk, float, float]]:
        """The persons on the sidewalks before the warm-up: on each walk's approach a Poisson
        count of mean ``rate / 2 * approach / speed`` (its steady state), each at a uniform
        place of it: (walk, depart position [m], desired speed)."""
        pedestrians, rng = self.pedestrians, self.rng
        if not pedestrians.enabled:
            return []
        placed = []
        mean = pedestrians.rate / 2 * pedestrians.approach / pedestrians.speed
        for walk in self.walks:
            for _ in range(int(rng.poisson(mean))):
                offset = float(rng.uniform(0.0, walk.room))  # how far it has walked already
                position = walk.depart_pos + offset if walk.inbound else walk.depart_pos - offset
                placed.append((walk, position, pedestrians.speed * speed_factor(rng, pedestrians.speed_dev)))
        return placed[: pedestrians.max_count]

