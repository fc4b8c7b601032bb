"""Scenario XML: loading, validation and the typed :class:`Scenario` it returns.

A scenario file names everything an episode needs (docs/environment.md)::

    <scenario task="left">
        <net file="../networks/intersection.net.xml"/>   <!-- relative to this file -->
        <env step_length="0.1" decision_interval="1" duration="13" warmup="3"/>
        <ego origin="s_in" destination="w_out" depart_pos="5" depart_speed="9" arrival_pos="25"/>
        <traffic hv_count="15" accel="6" decel="5" tau="1.5" min_gap="5" delta="4"/>
        <reward collision_reward="-2" speed_range="7 9"/>
        <graph rows="15" dx="10" dy="30"/>
    </scenario>

Every attribute is a field of the config dataclass of the same element name
(:mod:`cgrl_sumo.config`); tuples are written space-separated. Any error raises
:class:`~cgrl_sumo.errors.InputError` with one line: ``file: <element> field: problem``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cgrl_sumo.config import (
    SCENARIO_SECTIONS,
    CyclistConfig,
    EgoConfig,
    EnvConfig,
    GraphConfig,
    PedestrianConfig,
    RewardConfig,
    TrafficConfig,
    build,
    override,
)
from cgrl_sumo.config.checks import arm_rate_pairs
from cgrl_sumo.errors import ConfigError, InputError
from cgrl_sumo.sim.demand import edge_slots
from cgrl_sumo.sim.network import (  # noqa: F401  (NETWORK_DIR, NetInfo re-exported)
    ARM_LENGTH,
    NETWORK_DIR,
    NetInfo,
    _car_connections,
    arm_chain,
    bundled_dir,
    read_net,
    sumolib_net,
)

TASKS = ("left", "straight", "right")  # the car tasks (Table III's)
# the same tasks on the junction with sidewalks and zebra crossings, among pedestrians, cyclists
# and a vehicle mix (docs/studies/mixed.md)
MIXED_TASKS = ("left-mixed", "straight-mixed", "right-mixed")
BUNDLED_TASKS = TASKS + MIXED_TASKS


SCENARIO_DIR = bundled_dir("scenarios", "left.xml")

SECTIONS = SCENARIO_SECTIONS  # element name -> config dataclass


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: where the net is, and the config of every concern."""

    path: Path
    task: str
    net_file: Path
    junction: str  # the junction node the ego crosses (the common frame is centred on it)
    env: EnvConfig
    ego: EgoConfig
    traffic: TrafficConfig
    reward: RewardConfig
    graph: GraphConfig
    arm_length: float = ARM_LENGTH  # [m] how far the arms reach from the junction (<net arm_length=...>)
    pedestrians: PedestrianConfig = PedestrianConfig()
    cyclists: CyclistConfig = CyclistConfig()

    @property
    def mixed(self) -> bool:
        """Road users besides cars: pedestrians, cyclists or a vehicle mix."""
        return self.pedestrians.enabled or self.cyclists.enabled or bool(self.traffic.mix)

    @property
    def draws_road_users(self) -> bool:
        """The project draws each HV's type or speed factor (a mix, road speeds) or adds other road users."""
        return self.mixed or self.traffic.road_speeds

    @property
    def net(self) -> NetInfo:
        return read_net(self.net_file, self.junction, self.arm_length)

    def with_overrides(self, **values: Any) -> Scenario:
        """A copy with fields replaced: ``hv_count=0`` or ``traffic__hv_count=0``.

        A bare name must belong to exactly one section; the result is validated again.
        """
        per_section: dict[str, dict[str, Any]] = {}
        for key, value in values.items():
            section, _, name = key.rpartition("__")
            if not section:
                owners = [s for s, cls in SECTIONS.items() if name in {f.name for f in dataclasses.fields(cls)}]
                if len(owners) != 1:
                    raise ConfigError(key, "unknown field" if not owners else f"ambiguous, use one of {owners}")
                section = owners[0]
            if section not in SECTIONS:
                raise ConfigError(key, f"unknown section {section!r}")
            per_section.setdefault(section, {})[name] = value
        replaced = {s: override(getattr(self, s), v, prefix=f"{s}.") for s, v in per_section.items()}
        scenario = dataclasses.replace(self, **replaced)
        _check_against_net(scenario, str(self.path))
        return scenario


@functools.cache
def task_name(name_or_path: str) -> str:
    """The name a task's runs, rows and figures go by: a bundled task's own, else the
    scenario's ``<scenario task=...>`` (its file name if none). Raises InputError as
    :func:`load_scenario`."""
    return name_or_path if name_or_path in BUNDLED_TASKS else load_scenario(name_or_path).task


def resolve_path(name_or_path: str | Path) -> Path:
    """A bundled task name (``left``) or a path to the user's own scenario XML."""
    text = str(name_or_path)
    if text in BUNDLED_TASKS:
        return SCENARIO_DIR / f"{text}.xml"
    path = Path(text).expanduser()
    if not path.is_file():
        raise InputError(f"{text}: scenario: no such file and not a bundled task ({', '.join(BUNDLED_TASKS)})")
    return path.resolve()


def _net_element(element: ET.Element, path: Path) -> tuple[Path, str | None, float]:
    """``<net file=... [junction=...] [arm_length=...]>``: the net file (resolved beside the
    scenario), the junction and how far its arms reach."""
    where = str(path)
    file_attr = element.attrib.get("file")
    extra = set(element.attrib) - {"file", "junction", "arm_length"}
    if extra:
        raise InputError(f"{where}: <net> {sorted(extra)[0]}: unknown attribute (known: file, junction, arm_length)")
    text = element.attrib.get("arm_length", str(ARM_LENGTH))
    try:
        arm_length = float(text)
    except ValueError:
        arm_length = float("nan")
    if not (arm_length > 0 and arm_length < float("inf")):
        raise InputError(f"{where}: <net> arm_length: {text!r} is not a positive length [m]")
    if not file_attr:
        raise InputError(f"{where}: <net> file: missing")
    net_file = (path.parent / file_attr).resolve()
    if not net_file.is_file():
        raise InputError(f"{where}: <net> file: {file_attr} not found (looked at {net_file})")
    return net_file, element.attrib.get("junction"), arm_length


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Reads and validates a scenario; raises InputError with one line on any problem."""
    path = resolve_path(name_or_path)
    where = str(path)
    root, task = _root_of(path)
    net_file = None
    junction = None
    arm_length = ARM_LENGTH
    sections: dict[str, Any] = {}
    for element in root:
        if not isinstance(element.tag, str):  # comments
            continue
        if element.tag == "net":
            net_file, junction, arm_length = _net_element(element, path)
            continue
        if element.tag not in SECTIONS:
            raise InputError(
                f"{where}: <{element.tag}>: unknown element (known: net, {', '.join(SECTIONS)})"
            )
        if element.tag in sections:
            raise InputError(f"{where}: <{element.tag}>: given twice")
        try:
            sections[element.tag] = build(SECTIONS[element.tag], dict(element.attrib))
        except ConfigError as error:
            raise InputError(f"{where}: <{element.tag}> {error.field}: {error.message}") from None
    if net_file is None:
        raise InputError(f"{where}: <net>: missing (a scenario must name its net file)")
    if "ego" not in sections:
        raise InputError(f"{where}: <ego>: missing (a scenario must name the ego's origin and destination)")
    scenario = Scenario(
        path=path,
        task=task,
        net_file=net_file,
        junction=_junction_of(net_file, junction, sections["ego"], where),
        env=sections.get("env", EnvConfig()),
        ego=sections["ego"],
        traffic=sections.get("traffic", TrafficConfig()),
        reward=sections.get("reward", RewardConfig()),
        graph=sections.get("graph", GraphConfig()),
        arm_length=arm_length,
        pedestrians=sections.get("pedestrians", PedestrianConfig()),
        cyclists=sections.get("cyclists", CyclistConfig()),
    )
    _check_against_net(scenario, where)
    return scenario


def _root_of(path: Path) -> tuple[ET.Element, str]:
    """The file's ``<scenario>`` element and its task name (the ``task`` attribute, else the file's stem)."""
    where = str(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, LookupError, UnicodeError, ValueError) as error:  # LookupError: an unknown encoding=
        raise InputError(f"{where}: malformed XML: {str(error).splitlines()[0] if str(error) else type(error).__name__}") from None
    if root.tag != "scenario":
        raise InputError(f"{where}: <{root.tag}>: root element must be <scenario>")
    unknown = set(root.attrib) - {"task"}
    if unknown:
        raise InputError(f"{where}: <scenario> {sorted(unknown)[0]}: unknown attribute (known: task)")
    task = root.attrib.get("task", path.stem)
    if not task.strip() or task in (".", "..") or "/" in task or "\\" in task:
        raise InputError(f"{where}: <scenario> task: {task!r}: not a usable name (it names the run folders: no slash or backslash)")
    return root, task


def _junction_of(net_file: Path, junction: str | None, ego: EgoConfig, where: str) -> str:
    """The junction named in ``<net junction=...>``, or the one the ego's origin leads to."""
    net = sumolib_net(net_file)
    if junction is not None:
        if not net.hasNode(junction):
            raise InputError(f"{where}: <net> junction: node {junction!r} is not in {net_file.name}")
        return junction
    if not net.hasEdge(ego.entry):
        raise InputError(f"{where}: <ego> origin: edge {ego.entry!r} is not in {net_file.name}")
    # along the road to where it meets others (an OSM road's edges end at shape nodes)
    road = arm_chain(net, net.getEdge(ego.entry), False, math.inf)
    return net.getEdge(road[-1]).getToNode().getID()


def _check_against_net(scenario: Scenario, where: str) -> None:
    net = scenario.net
    ego = scenario.ego
    graph = sumolib_net(scenario.net_file)
    for name, route in (("origin", ego.origin_route), ("destination", ego.destination_route)):
        for edge in route:
            if not graph.hasEdge(edge):
                raise InputError(f"{where}: <ego> {name}: edge {edge!r} is not in {scenario.net_file.name}")
        for a, b in zip(route, route[1:]):
            if not _car_connections(graph.getEdge(a), graph.getEdge(b)):
                raise InputError(f"{where}: <ego> {name}: no car lane of {a!r} leads to {b!r}")
    for name, edge in (("origin", ego.entry), ("destination", ego.exit)):
        if edge not in net.edge_lengths:
            raise InputError(f"{where}: <ego> {name}: edge {edge!r} is not an arm of junction {net.junction!r}")
        arm = net.arm_of(edge)
        if arm != edge:  # further out on the arm: the route to (or from) the junction is needed
            chain = net.chain(arm)
            k = chain.index(edge)
            route = chain[k:] if chain[-1] == arm else chain[: k + 1]
            raise InputError(f"{where}: <ego> {name}: edge {edge!r} does not meet junction {net.junction!r}; "
                             f"give the route along its arm, {' '.join(route)!r}")
    if (ego.entry, ego.exit) not in net.routes:
        raise InputError(
            f"{where}: <ego> destination: {ego.exit!r} is not reachable from {ego.entry!r} through "
            f"junction {net.junction!r} (U-turns excluded)"
        )
    first, last = graph.getEdge(ego.origin_route[0]).getLength(), graph.getEdge(ego.destination_route[-1]).getLength()
    if ego.depart_pos >= first:
        raise InputError(f"{where}: <ego> depart_pos: {ego.depart_pos} m is beyond the origin edge ({first:.1f} m)")
    if ego.arrival_pos >= last - 1.0:
        raise InputError(
            f"{where}: <ego> arrival_pos: must be at least 1 m short of the destination edge's end ({last:.1f} m)"
        )
    traffic = scenario.traffic
    for edge in traffic.rate_overrides:
        if edge not in net.entries:
            raise InputError(
                f"{where}: <traffic> arm_rates: {edge!r} is not an arm entry of {scenario.net_file.name} "
                f"(entries: {', '.join(net.entries)})"
            )

    for edge in arm_rate_pairs(scenario.cyclists.arm_rates):
        if edge not in net.entries:
            raise InputError(f"{where}: <cyclists> arm_rates: {edge!r} is not an arm entry of {scenario.net_file.name} "
                             f"(entries: {', '.join(net.entries)})")
    if scenario.pedestrians.enabled:  # the crossings exist and can be walked (InputError naming what the net lacks)
        from cgrl_sumo.sim.road_users import crossing_walks

        crossing_walks(scenario.net_file, scenario.junction, scenario.pedestrians, (ego.entry, ego.exit), where)

    slot = traffic.length + traffic.min_gap
    capacity = sum(len(edge_slots(end - start, traffic.length, traffic.min_gap, 0.0)) for start, end in map(net.span, net.edge_lengths))
    if traffic.demand == "keep" and traffic.hv_count > capacity:
        raise InputError(
            f"{where}: <traffic> hv_count: {traffic.hv_count} HVs do not fit in {scenario.net_file.name} "
            f"(room for {capacity} at {slot:.1f} m per vehicle)"
        )


