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


APPROACH = 25.0  # [m] the ego starts this far before the junction, as on the bundled 30 m arms (depart_pos 5)
MIN_ARRIVAL = 5.0  # [m] the shortest arrival_pos a written task takes; a shorter exit cannot be one
MIN_ORIGIN = 10.0  # [m] the shortest origin edge a written task starts on (the ego's 5 m and room to brake)


def check_task_junction(net_file: Path, info: JunctionInfo) -> None:
    """One InputError naming the junction and why it cannot be a task."""
    where = f"{net_file}: junction {info.id}"
    if info.type not in TASK_TYPES:
        kind = "signalized" if "traffic_light" in info.type else "not regulated" if info.type == "unregulated" else "not a crossing"
        raise InputError(f"{where}: type {info.type} is {kind}; a task's junction is one of {', '.join(TASK_TYPES)}")
    if len(info.arms) < 3:
        raise InputError(f"{where}: {len(info.arms)} car arm(s); a task needs 3 or more")
    if not info.tasks():
        raise InputError(f"{where}: no left, straight or right movement from a minor arm")


def plan_tasks(net_file: Path, junction: str, tasks: tuple[str, ...], skip: list[tuple[str, str]] | None = None) -> list[dict]:
    """For each task asked for: the minor arm it leaves from (the longest that has it: room for
    the ego's approach), its exit, and the ego's depart and arrival positions; an InputError for a
    task the junction does not have or whose exit is too short to arrive on. With ``skip`` (a
    list), such a task is left out and (task, reason) appended instead (an InputError if none is left)."""
    info = describe(net_file, junction)
    check_task_junction(net_file, info)
    available = info.tasks()
    arms = {a.entry: a for a in info.arms}
    plans = []
    for task in tasks:
        try:
            plans.append(_plan(net_file, junction, task, available, arms))
        except InputError as error:
            if skip is None:
                raise
            skip.append((task, str(error)))
    if not plans:
        raise InputError(skip[-1][1] if skip else f"{net_file}: junction {junction}: no task")
    return plans


def _plan(net_file: Path, junction: str, task: str, available: dict, arms: dict) -> dict:
    if task not in available:
        raise InputError(f"{net_file}: junction {junction}: no {task} movement from a minor arm (it has: {', '.join(available)})")
    net = sumolib_net(net_file)
    exit_length = lambda entry: net.getEdge(arms[entry].movements[task]).getLength()  # noqa: E731
    # the minor arm whose exit has room to arrive on, then the longest (room for the ego's approach)
    origin = max(available[task], key=lambda entry: (exit_length(entry) - 1.5 >= MIN_ARRIVAL and arms[entry].length >= MIN_ORIGIN,
                                                     arms[entry].length, entry))
    exit, length = arms[origin].movements[task], exit_length(origin)
    if arms[origin].length < MIN_ORIGIN:
        raise InputError(f"{net_file}: junction {junction}: the {task} task's minor arm {origin} is {arms[origin].length:.1f} m long, "
                         f"too short to start on (an arm is one edge; starting needs {MIN_ORIGIN:g} m)")
    arrival = min(APPROACH, math.floor(10 * (length - 1.5)) / 10)  # the schema keeps it over 1 m short of the end
    if arrival < MIN_ARRIVAL:
        raise InputError(f"{net_file}: junction {junction}: the {task} exit {exit} is {length:.1f} m long, too short to arrive on "
                         f"(an arm is one edge; arriving needs {MIN_ARRIVAL + 1.5:g} m)")
    depart = max(0.0, round(arms[origin].length - APPROACH, 1))
    # On a short origin SUMO refuses to insert a car that cannot stop before the junction: the
    # speed it can stop from over the room it has, at half the ego's 9 m/s^2, to the half m/s
    room = max(arms[origin].length - depart - 1.0, 0.0)
    speed_cap = max(1.0, math.floor(2 * math.sqrt(2 * 4.5 * room)) / 2)
    return {"task": task, "origin": origin, "destination": exit, "depart_pos": depart, "arrival_pos": arrival, "speed_cap": speed_cap}


def write_scenarios(net_file: Path, junction: str, out: Path, tasks: tuple[str, ...],
                    skipped: list[tuple[str, str]] | None = None) -> list[Path]:
    """One scenario XML per task on the junction as it is in its net (``<net junction=...>``), in
    the bundled task's schema and values: the ego on a minor arm, no HV demand ahead of it on its
    own arm, the bundled demand rates by the arms' priorities. Each file is loaded back before it
    is kept; an existing file is not overwritten. Returns the paths written. ``skipped``: as
    :func:`plan_tasks`'s ``skip`` (the tasks that cannot be, left out with their reasons)."""
    import xml.etree.ElementTree as ET

    from cgrl_sumo.files import write_text
    from cgrl_sumo.sim.scenario import SCENARIO_DIR, load_scenario

    plans = plan_tasks(net_file, junction, tasks, skipped)
    stem = "".join(c if c.isalnum() or c in "-_." else "_" for c in junction)
    paths = [Path(out) / f"{stem}-{plan['task']}.xml" for plan in plans]
    taken = [p for p in paths if p.exists()]
    if taken:
        raise InputError(f"{taken[0]}: exists already; pick another --out (nothing was written)")
    texts = []
    for plan in plans:
        tree = ET.parse(SCENARIO_DIR / f"{plan['task']}.xml")
        root = tree.getroot()
        root.find("net").attrib.clear()
        root.find("net").attrib.update({"file": str(Path(net_file).resolve()), "junction": junction})
        ego = root.find("ego")
        ego.attrib.update({"origin": plan["origin"], "destination": plan["destination"], "depart_pos": f"{plan['depart_pos']:g}",
                           "arrival_pos": f"{plan['arrival_pos']:g}",
                           "depart_speed": f"{min(float(ego.attrib['depart_speed']), plan['speed_cap']):g}"})
        root.find("traffic").attrib["arm_rates"] = f"{plan['origin']}=0"
        body = ET.tostring(root, encoding="unicode")
        comment = (f"<!-- The {plan['task']} task at junction {junction} of {Path(net_file).name}, written by cgrl-sumo scenario "
                   f"from the bundled {plan['task']}.xml: the ego from {plan['origin']} to {plan['destination']}. Edit freely. -->")
        texts.append(f'<?xml version="1.0" encoding="UTF-8"?>\n{comment}\n{body}\n')
    Path(out).mkdir(parents=True, exist_ok=True)
    written = []
    try:
        for path, text in zip(paths, texts):
            write_text(path, text)
            written.append(path)
            load_scenario(path)  # the schema's own checks, on the file as written
    except InputError:
        for path in written:
            path.unlink(missing_ok=True)
        raise
    return written
