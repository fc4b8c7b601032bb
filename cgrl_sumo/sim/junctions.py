"""The junctions of a net that can be tasks (``cgrl-sumo junctions NET``): unsignalized,
regulated, with three car arms or more, each arm described as a user picks one by.

An arm is a road meeting the junction: its incoming edge (where HVs and the ego approach)
and the outgoing edge back along it, when the road is two-way, each with the chain of edges
that continues it up to ``arm_length`` from the junction (:func:`~cgrl_sumo.sim.network.arm_chain`). Only lanes that allow
passenger cars count (:func:`~cgrl_sumo.sim.network.drives_on`). The minor arms are those
SUMO's right of way makes yield: their straight movement's link state is not ``M`` (major),
or, on an arm with no straight movement, none of its movements' is (at a priority junction
of equal edge priorities netconvert picks the main road by its geometry, which edge
priorities do not show; at ``right_before_left`` and ``allway_stop`` junctions every arm is
minor). From each minor
arm, the left, straight and right movements that exist are named by their exit edge (SUMO's
connection directions ``l``/``L``, ``s``, ``r``/``R``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

from cgrl_sumo.errors import InputError
from cgrl_sumo.sim.network import ARM_LENGTH, _car_connections, arm_chain, car_lanes, drives_on, read_net, sumolib_net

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
    length: float  # [m] the entry's chain's length: the arm's, up to arm_length
    exit_length: float | None  # [m] the exit's chain's
    movements: dict[str, str] = field(default_factory=dict)  # left/straight/right -> exit edge, from this arm
    yields: tuple[str, ...] = ()  # the movements on which it yields (link state not "M"): the ones that can be tasks
    chain: tuple[str, ...] = ()  # the entry's chain, in driving order (ending at the entry)
    exit_chain: tuple[str, ...] = ()  # the exit's chain, in driving order (starting at the exit)
    crossing: bool = False  # a pedestrian crossing over this arm at the junction
    bikes: str = "-"  # where cyclists ride the entry: "lane" (a bike lane), "shared" (a car lane allows bicycles), "-"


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


BEARING_REACH = 20.0  # [m] an arm's bearing is to its road this far out (past the lane offset of a short edge)


def _bearing(net, node, chain: tuple[str, ...]) -> float:
    """Compass bearing from the junction to the entry's road, BEARING_REACH out along its
    chain (its far end if shorter): the far node of the first edge out that reaches it."""
    x0, y0 = node.getCoord()[:2]
    reach, far = 0.0, None
    for edge in reversed(chain):  # from the junction outwards
        far = net.getEdge(edge).getFromNode()
        reach += net.getEdge(edge).getLength()
        if reach >= BEARING_REACH:
            break
    x, y = far.getCoord()[:2]
    return round(math.degrees(math.atan2(x - x0, y - y0)) % 360.0, 1)


def describe(net_file: Path, junction: str, arm_length: float = ARM_LENGTH) -> JunctionInfo:
    """One junction's arms and movements (any type; :func:`task_junctions` filters)."""
    net = sumolib_net(net_file)
    if not net.hasNode(junction):
        raise InputError(f"{net_file}: net: no junction {junction!r}")
    node = net.getNode(junction)
    from cgrl_sumo.sim.road_users import junction_crossings

    crossed = {edge for edges in junction_crossings(net_file, junction).values() for edge in edges}
    incoming = sorted((e for e in node.getIncoming() if drives_on(e)), key=lambda e: e.getID())
    outgoing = [e for e in node.getOutgoing() if drives_on(e)]
    links = [c for edge in incoming for out in outgoing for c in _car_connections(edge, out)]  # every car link through it
    arms = []
    for edge in incoming:
        back = next((o for o in outgoing if o.getToNode() is edge.getFromNode()), None)
        movements, yields = {}, []
        for out in sorted(edge.getOutgoing(), key=lambda e: e.getID()):
            if out not in outgoing or out is back:
                continue
            for connection in _car_connections(edge, out):
                movement = MOVEMENTS.get(connection.getDirection())
                if movement is not None and movement not in movements:
                    movements[movement] = out.getID()
                    if _yields(node, connection, links):  # SUMO's right of way: it yields there
                        yields.append(movement)
        lanes = car_lanes(edge)
        chain = arm_chain(net, edge, True, arm_length)
        exit_chain = arm_chain(net, back, False, arm_length) if back is not None else ()
        chain_length = lambda ids: round(sum(net.getEdge(e).getLength() for e in ids), 1)  # noqa: E731
        arms.append(Arm(entry=edge.getID(), exit=back.getID() if back is not None else None,
                        bearing=_bearing(net, node, chain), priority=edge.getPriority(), lanes=len(lanes),
                        speed=round(lanes[0].getSpeed(), 2), length=chain_length(chain),
                        exit_length=chain_length(exit_chain) if back is not None else None, movements=movements,
                        yields=tuple(m for m in ("left", "straight", "right") if m in yields), chain=chain, exit_chain=exit_chain,
                        crossing=edge.getID() in crossed, bikes=_bikes(edge)))
    # SUMO's right of way: an arm is major where its straight movement never yields (link state
    # M), or, with no straight movement, where one of its movements never does
    major = {a.entry for a in arms if ("straight" in a.movements and "straight" not in a.yields)
             or ("straight" not in a.movements and len(a.yields) < len(a.movements))}
    minor = tuple(a.entry for a in arms if a.entry not in major)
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


def _yields(node, connection, links: list) -> bool:
    """Whether a car link yields at the junction: its link state is not ``M`` (major), and a
    minor ``m`` link yields to another car link (one that yields to pedestrians only, on a
    zebra crossing, is still the main road's)."""
    state = connection.getState()
    if state != "m":
        return state != "M"
    return any(node.forbids(other, connection) for other in links if other is not connection)


def _bikes(edge) -> str:
    lanes = [lane for lane in edge.getLanes() if lane.allows("bicycle")]
    if any(not lane.allows("passenger") for lane in lanes):
        return "lane"
    return "shared" if lanes else "-"


def format_junctions(net_file: Path, junctions: list[JunctionInfo]) -> str:
    """One block per junction: its type and tasks, then a line per arm."""
    if not junctions:
        return f"{net_file}: no junction that can be a task (unsignalized, regulated, 3+ car arms)\n"
    lines = [f"{len(junctions)} junction(s) of {net_file} that can be tasks:"]
    for j in junctions:
        tasks = ", ".join(f"{m} from {' '.join(entries)}" for m, entries in j.tasks().items())
        lines += ["", f"{j.id} ({j.type}, {len(j.arms)} arms): {tasks}",
                  "  entry | bearing deg | priority | lanes | speed m/s | length m | exit (length m) | movements | crossing | bikes"]
        for a in j.arms:
            exit_edges = f", {len(a.exit_chain)} edges" if len(a.exit_chain) > 1 else ""
            exit_text = f"{a.exit} ({a.exit_length:g}{exit_edges})" if a.exit is not None else "- (one-way)"
            moves = " ".join(f"{m}:{edge}" for m, edge in a.movements.items()) or "-"
            edges = f" ({len(a.chain)} edges)" if len(a.chain) > 1 else ""
            lines.append(f"  {a.entry}{' (minor)' if a.entry in j.minor else ''} | {a.bearing:g} | {a.priority} | {a.lanes} | "
                         f"{a.speed:g} | {a.length:g}{edges} | {exit_text} | {moves} | {'yes' if a.crossing else '-'} | {a.bikes}")
    return "\n".join(lines) + "\n"


APPROACH = 25.0  # [m] the ego starts this far before the junction, as on the bundled 30 m arms (depart_pos 5)
MIN_ARRIVAL = 5.0  # [m] the shortest arrival_pos a written task takes; a shorter exit cannot be one
MIN_ORIGIN = 10.0  # [m] the shortest origin edge a written task starts on (the ego's 5 m and room to brake)


def check_task_junction(net_file: Path, info: JunctionInfo) -> None:
    """One InputError naming the junction and why it cannot be a task."""
    where = f"{net_file}: junction {info.id}"
    if not info.arms:
        raise InputError(f"{where}: no lane that allows passenger cars meets it (a task needs 3 car arms or more)")
    if info.type not in TASK_TYPES:
        kind = "signalized" if "traffic_light" in info.type else "not regulated" if info.type == "unregulated" else "not a crossing"
        raise InputError(f"{where}: type {info.type} is {kind}; a task's junction is one of {', '.join(TASK_TYPES)}")
    if len(info.arms) < 3:
        raise InputError(f"{where}: {len(info.arms)} car arm(s); a task needs 3 or more")
    if not info.tasks():
        raise InputError(f"{where}: no left, straight or right movement from a minor arm")


def plan_tasks(net_file: Path, junction: str, tasks: tuple[str, ...], skip: list[tuple[str, str]] | None = None,
               arm_length: float = ARM_LENGTH) -> list[dict]:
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
            plans.append(_plan(net_file, junction, task, available, arms, arm_length))
        except InputError as error:
            if skip is None:
                raise
            skip.append((task, str(error)))
    if not plans:
        raise InputError(skip[-1][1] if skip else f"{net_file}: junction {junction}: no task")
    return plans


def _plan(net_file: Path, junction: str, task: str, available: dict, arms: dict, arm_length: float) -> dict:
    if task not in available:
        raise InputError(f"{net_file}: junction {junction}: no {task} movement from a minor arm (it has: {', '.join(available)})")
    net, info = sumolib_net(net_file), read_net(net_file, junction, arm_length)
    length = lambda edges: sum(net.getEdge(e).getLength() for e in edges)  # noqa: E731
    exit_room = lambda entry: length(info.chain(arms[entry].movements[task]))  # noqa: E731
    origin_room = lambda entry: length(info.chain(entry))  # noqa: E731
    # the minor arm whose exit has room to arrive on, then the longest (room for the ego's approach)
    origin = max(available[task], key=lambda entry: (exit_room(entry) - 1.5 >= MIN_ARRIVAL and origin_room(entry) >= MIN_ORIGIN,
                                                     origin_room(entry), entry))
    exit = arms[origin].movements[task]
    if origin_room(origin) < MIN_ORIGIN:
        raise InputError(f"{net_file}: junction {junction}: the {task} task's minor arm {origin} is {origin_room(origin):.1f} m long "
                         f"up to the next junction, too short to start on (starting needs {MIN_ORIGIN:g} m)")
    total = exit_room(origin)
    arrival = min(APPROACH, math.floor(10 * (total - 1.5)) / 10)  # [m] past the junction; the schema keeps it over 1 m short of the end
    if arrival < MIN_ARRIVAL:
        raise InputError(f"{net_file}: junction {junction}: the {task} exit {exit} is {total:.1f} m long up to the next junction, "
                         f"too short to arrive on (arriving needs {MIN_ARRIVAL + 1.5:g} m)")
    # the origin: the edges of its arm from the one APPROACH before the junction (all, if shorter)
    origin_route, ahead = [], 0.0  # ahead: [m] from the start of origin_route[0] to the junction
    for edge in reversed(info.chain(origin)):
        origin_route.insert(0, edge)
        ahead += net.getEdge(edge).getLength()
        if ahead >= APPROACH:
            break
    first = net.getEdge(origin_route[0]).getLength()
    depart = min(max(0.0, round(ahead - APPROACH, 1)), math.floor(10 * (first - 0.1)) / 10)
    # the destination: the edges of the exit's arm up to the one the ego arrives on
    destination_route, behind = [], 0.0  # behind: [m] from the junction to the start of the last edge
    for edge in info.chain(exit):
        destination_route.append(edge)
        if behind + net.getEdge(edge).getLength() - 1.5 >= arrival:
            break
        behind += net.getEdge(edge).getLength()
    arrival_pos = math.floor(10 * (arrival - behind) + 1e-6) / 10
    # On a short origin SUMO refuses to insert a car that cannot stop before the junction: the
    # speed it can stop from over the room it has, at half the ego's 9 m/s^2, to the half m/s
    room = max(ahead - depart - 1.0, 0.0)
    speed_cap = max(1.0, math.floor(2 * math.sqrt(2 * 4.5 * room)) / 2)
    limits = [lane.getSpeed() for edge in origin_route + destination_route for lane in car_lanes(net.getEdge(edge))]
    return {"task": task, "entry": origin, "origin": " ".join(origin_route), "destination": " ".join(destination_route),
            "depart_pos": depart, "arrival_pos": arrival_pos, "speed_cap": speed_cap, "speed_limit": round(min(limits), 2)}


def _stem(junction: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in junction)


def cut_name(junction: str) -> str:
    """The file name of a junction's cut (``scenario --radius``), beside its scenarios."""
    return f"{_stem(junction)}.net.xml"


LADDER_SHARE = 0.9  # the ego's top target speed over its route's lowest limit (the bundled 9 m/s on 10 m/s roads)


def _road_speeds(root, plan: dict) -> None:
    """A written task's speeds from its roads: each HV at its lane's limit times a speed
    factor of SUMO's default spread (0.1), HVs that brake for what is in the junction (SUMO's
    junction model as it is), and the ego's ladder and rewarded speeds scaled so that its top
    speed is LADDER_SHARE of the lowest limit on its route."""
    root.find("traffic").attrib.update({"road_speeds": "true", "brake_in_junction": "true", "speed_dev": "0.1"})
    ego, reward = root.find("ego"), root.find("reward")
    top = round(LADDER_SHARE * plan["speed_limit"], 2)
    low, high = map(float, reward.attrib["speed_range"].split())
    ego.attrib["target_speeds"] = f"0 {round(top / 2, 2):g} {top:g}"
    ego.attrib["depart_speed"] = f"{min(top, plan['speed_cap']):g}"
    reward.attrib["speed_range"] = f"{round(low * top / high, 2):g} {top:g}"


def _road_users(root, net_file: Path, junction: str, plan: dict, info: JunctionInfo, where: str) -> None:
    """A written task's road users from the net: pedestrians on the junction's crossings that
    join two sidewalks, cyclists on the arms that allow bicycles (none on the ego's own); the
    bundled mixed task's vehicle mix stays."""
    from cgrl_sumo.config import PedestrianConfig
    from cgrl_sumo.sim.road_users import crossing_walks

    element = root.find("pedestrians")
    try:
        crossing_walks(net_file, junction, PedestrianConfig(rate=float(element.attrib["rate"])), ("", ""), where)
    except InputError:  # no crossing that joins two sidewalks: no pedestrians
        root.remove(element)
    element = root.find("cyclists")
    riders = [a.entry for a in info.arms if a.bikes != "-" and a.entry != plan["entry"]]
    if riders:
        element.attrib["arm_rates"] = " ".join(f"{a.entry}=0" for a in info.arms if a.entry not in riders)
    else:
        root.remove(element)


def write_scenarios(net_file: Path, junction: str, out: Path, tasks: tuple[str, ...],
                    skipped: list[tuple[str, str]] | None = None, radius: float | None = None,
                    cars_only: bool = False, check=None) -> list[Path]:
    """One scenario XML per task on the junction as it is in its net (``<net junction=...>``), in
    the bundled mixed task's schema and values (:func:`_road_users`: pedestrians and cyclists
    where the net has room for them, the vehicle mix, the roads' speeds), or with
    ``cars_only`` the car task's: the ego on a minor arm, no demand ahead of it on its own
    arm, the bundled demand rates by the arms' priorities; speeds from the roads either way
    (:func:`_road_speeds`). Each file is loaded back and passed to ``check`` (the command
    runs an episode of each reference driver: ``mdp.simulate.try_episodes``) before it is
    kept; an existing file is not overwritten. Returns the paths written. ``skipped``: as
    :func:`plan_tasks`'s ``skip`` (the tasks that cannot be, left out with their reasons; a
    task ``check`` refuses too).

    With ``radius`` [m], the junction's arms up to that far out are cut into a net of their own
    (:func:`~cgrl_sumo.sim.cut.cut_net`, beside the scenarios), which the scenarios use with
    ``arm_length`` = ``radius``: the same arms, routes and right of way as in the city."""
    import tempfile
    import xml.etree.ElementTree as ET

    from cgrl_sumo.files import write_text
    from cgrl_sumo.sim.scenario import SCENARIO_DIR, load_scenario

    out = Path(out)
    where = f"{net_file}: junction {junction}"
    if radius is not None and not APPROACH <= radius < float("inf"):
        raise InputError(f"{where}: --radius {radius:g} m: the ego starts {APPROACH:g} m before the junction, "
                         f"so its arm needs a radius of {APPROACH:g} m or more")
    stem = _stem(junction)
    cut = out / cut_name(junction)
    if radius is not None and cut.exists():
        raise InputError(f"{cut}: exists already; pick another --out (nothing was written)")
    plans = plan_tasks(net_file, junction, tasks, skipped, arm_length=radius or ARM_LENGTH)
    paths = [out / f"{stem}-{plan['task']}.xml" for plan in plans]
    taken = [p for p in paths if p.exists()]
    if taken:
        raise InputError(f"{taken[0]}: exists already; pick another --out (nothing was written)")
    cut_text = None
    if radius is not None:  # cut in a scratch folder first: a refused cut leaves nothing behind
        from cgrl_sumo.sim.cut import cut_net

        with tempfile.TemporaryDirectory(prefix="cgrl_sumo_cut_") as scratch:
            staged = Path(scratch) / cut.name
            cut_net(net_file, junction, radius, staged)
            if plan_tasks(staged, junction, tuple(p["task"] for p in plans), arm_length=radius) != plans:
                raise InputError(f"{where}: the cut's arms differ from the city's (nothing was written)")
            cut_text = staged.read_text(encoding="utf-8")
    texts = []
    info = describe(net_file, junction, radius or ARM_LENGTH)
    for plan in plans:
        tree = ET.parse(SCENARIO_DIR / f"{plan['task']}{'' if cars_only else '-mixed'}.xml")
        root = tree.getroot()
        root.attrib["task"] = plan["task"]
        root.find("net").attrib.clear()
        if radius is None:
            root.find("net").attrib.update({"file": str(Path(net_file).resolve()), "junction": junction})
        else:
            root.find("net").attrib.update({"file": cut.name, "junction": junction, "arm_length": f"{radius:g}"})
        ego = root.find("ego")
        ego.attrib.update({"origin": plan["origin"], "destination": plan["destination"], "depart_pos": f"{plan['depart_pos']:g}",
                           "arrival_pos": f"{plan['arrival_pos']:g}",
                           "depart_speed": f"{min(float(ego.attrib['depart_speed']), plan['speed_cap']):g}"})
        root.find("traffic").attrib["arm_rates"] = f"{plan['entry']}=0"
        _road_speeds(root, plan)
        if not cars_only:
            _road_users(root, net_file, junction, plan, info, where)
        body = ET.tostring(root, encoding="unicode")
        cut_words = f" (cut to its arms up to {radius:g} m: {cut.name})" if radius is not None else ""
        template = f"{plan['task']}{'' if cars_only else '-mixed'}.xml"
        comment = (f"<!-- The {plan['task']} task at junction {junction} of {Path(net_file).name}{cut_words}, written by cgrl-sumo "
                   f"scenario from the bundled {template}: the ego from {plan['origin']} to {plan['destination']}, its speeds "
                   "from the roads. Edit freely. -->")
        texts.append(f'<?xml version="1.0" encoding="UTF-8"?>\n{comment}\n{body}\n')
    out.mkdir(parents=True, exist_ok=True)
    written = []
    try:
        if cut_text is not None:
            write_text(cut, cut_text)
            written.append(cut)
        for path, text, plan in zip(paths, texts, plans):
            write_text(path, text)
            written.append(path)
            load_scenario(path)  # the schema's own checks, on the file as written
            try:
                if check is not None:
                    check(path)
            except InputError as error:
                if skipped is None:
                    raise
                path.unlink()
                written.remove(path)
                skipped.append((plan["task"], f"{where}: its {plan['task']} task cannot run an episode ({error})"))
        if not [p for p in written if p != cut]:
            raise InputError(skipped[-1][1] if skipped else f"{where}: no task")
    except InputError:
        for path in written:
            path.unlink(missing_ok=True)
        raise
    return [path for path in written if path != cut]
