"""The junctions of a net that can be tasks (``cgrl-sumo junctions NET``): unsignalized,
regulated, with three car arms or more, each arm described as a user picks one by.

An arm is a road meeting the junction: its incoming edge (where HVs and the ego approach)
and the outgoing edge back along it, when the road is two-way. Only lanes that allow
passenger cars count (:func:`~cgrl_sumo.sim.network.drives_on`). The minor arms are those
whose incoming edge has less than the highest priority; at a junction of equal arms
(``right_before_left``, ``allway_stop``, equal priorities) every arm is minor. From each minor
arm, the left, straight and right movements that exist are named by their exit edge (SUMO's
connection directions ``l``/``L``, ``s``, ``r``/``R``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

from cgrl_sumo.errors import InputError
from cgrl_sumo.sim.network import _car_connections, car_lanes, drives_on, sumolib_net

TASK_TYPES = ("priority", "priority_stop", "right_before_left", "allway_stop")  # regulated, unsignalized
MOVEMENTS = {"l": "left", "L": "left", "s": "straight", "r": "right", "R": "right"}


@dataclass(frozen=True)
class Arm:
    entry: str  # the incoming edge
    exit: str | None  # the outgoing edge along the same road, None on a one-way road in
    bearing: float  # [deg] compass direction from the junction to the arm (0 north, 90 east)
    priority: int  # the entry's edge priority
    lanes: int  # the entry's car lanes
    speed: float  # [m/s] the entry's speed limit
    length: float  # [m] the entry edge's length
    exit_length: float | None  # [m] the exit edge's
    movements: dict[str, str] = field(default_factory=dict)  # left/straight/right -> exit edge, from this arm


@dataclass(frozen=True)
class JunctionInfo:
    id: str
    type: str
    arms: tuple[Arm, ...]
    minor: tuple[str, ...]  # the minor arms' entries

    def tasks(self) -> dict[str, list[str]]:
        """left/straight/right -> the minor entries it exists from."""
        found: dict[str, list[str]] = {}
        for arm in self.arms:
            if arm.entry in self.minor:
                for movement in arm.movements:
                    found.setdefault(movement, []).append(arm.entry)
        return {m: found[m] for m in ("left", "straight", "right") if m in found}

    def to_json(self) -> dict:
        return asdict(self) | {"tasks": self.tasks()}


def _bearing(node, edge, incoming: bool) -> float:
    """Compass bearing from the junction to the edge's far end (its shape's point off the junction)."""
    x0, y0 = node.getCoord()[:2]
    shape = edge.getShape()
    x, y = (shape[0] if incoming else shape[-1])[:2]
    return round(math.degrees(math.atan2(x - x0, y - y0)) % 360.0, 1)


def describe(net_file: Path, junction: str) -> JunctionInfo:
    """One junction's arms and movements (any type; :func:`task_junctions` filters)."""
    net = sumolib_net(net_file)
    if not net.hasNode(junction):
        raise InputError(f"{net_file}: net: no junction {junction!r}")
    node = net.getNode(junction)
    incoming = sorted((e for e in node.getIncoming() if drives_on(e)), key=lambda e: e.getID())
    outgoing = [e for e in node.getOutgoing() if drives_on(e)]
    arms = []
    for edge in incoming:
        back = next((o for o in outgoing if o.getToNode() is edge.getFromNode()), None)
        movements = {}
        for out in sorted(edge.getOutgoing(), key=lambda e: e.getID()):
            if out not in outgoing or out is back:
                continue
            for connection in _car_connections(edge, out):
                movement = MOVEMENTS.get(connection.getDirection())
                if movement is not None and movement not in movements:
                    movements[movement] = out.getID()
        lanes = car_lanes(edge)
        arms.append(Arm(entry=edge.getID(), exit=back.getID() if back is not None else None,
                        bearing=_bearing(node, edge, incoming=True), priority=edge.getPriority(), lanes=len(lanes),
                        speed=round(lanes[0].getSpeed(), 2), length=round(edge.getLength(), 1),
                        exit_length=round(back.getLength(), 1) if back is not None else None, movements=movements))
    top = max((a.priority for a in arms), default=0)
    equal = node.getType() in ("right_before_left", "allway_stop") or all(a.priority == top for a in arms)
    minor = tuple(a.entry for a in arms if equal or a.priority < top)
    return JunctionInfo(id=junction, type=node.getType(), arms=tuple(arms), minor=minor)


def task_junctions(net_file: Path) -> list[JunctionInfo]:
    """The junctions of the net that can be tasks: a type of :data:`TASK_TYPES`, three car
    arms or more, and a movement from a minor arm; in the net's order."""
    net = sumolib_net(net_file)
    found = []
    for node in net.getNodes():
        if node.getType() not in TASK_TYPES:
            continue
        if sum(drives_on(e) for e in node.getIncoming()) < 3:
            continue
        info = describe(net_file, node.getID())
        if info.tasks():
            found.append(info)
    return found


def format_junctions(net_file: Path, junctions: list[JunctionInfo]) -> str:
    """One block per junction: its type and tasks, then a line per arm."""
    if not junctions:
        return f"{net_file}: no junction that can be a task (unsignalized, regulated, 3+ car arms)\n"
    lines = [f"{len(junctions)} junction(s) of {net_file} that can be tasks:"]
    for j in junctions:
        tasks = ", ".join(f"{m} from {' '.join(entries)}" for m, entries in j.tasks().items())
        lines += ["", f"{j.id} ({j.type}, {len(j.arms)} arms): {tasks}",
                  "  entry | bearing deg | priority | lanes | speed m/s | length m | exit (length m) | movements"]
        for a in j.arms:
            exit_text = f"{a.exit} ({a.exit_length:g})" if a.exit is not None else "- (one-way)"
            moves = " ".join(f"{m}:{edge}" for m, edge in a.movements.items()) or "-"
            lines.append(f"  {a.entry}{' (minor)' if a.entry in j.minor else ''} | {a.bearing:g} | {a.priority} | {a.lanes} | "
                         f"{a.speed:g} | {a.length:g} | {exit_text} | {moves}")
    return "\n".join(lines) + "\n"
