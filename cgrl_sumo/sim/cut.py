"""A junction's neighbourhood cut out of a city net (``cgrl-sumo scenario NET --radius M``).

netconvert's ``--keep-edges.explicit`` rebuilds every junction it loads: a net imported by
another SUMO version comes back with another right of way at the very junction the task is
about (a 2019 OSM import here: four of its 256 car-link foe relations change). So the cut is
taken from the net file itself: the junction and the nodes along its arms keep their
``<junction>`` elements as they are (shape, internal lanes, the ``<request>`` table), every
edge meeting them is kept, and the nodes at the far ends become dead ends. The cut's
request table is then compared with the city's, link by link, before it is kept.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

from cgrl_sumo.errors import InputError
from cgrl_sumo.sim.network import VEHICLE_CLASS, read_net, sumolib_net


def _internal_of(element_id: str, nodes: set[str]) -> bool:
    """An internal edge (``:J_3``, a crossing ``:J_c0``, a walking area ``:J_w1``) or internal
    junction (``:J_3_0``) of one of ``nodes``."""
    if not element_id.startswith(":"):
        return False
    for node in nodes:
        rest = element_id[len(node) + 2:]
        if element_id.startswith(f":{node}_") and re.fullmatch(r"(c|w)?\d+(_\d+)?", rest):
            return True
    return False


def _edge_of_lane(lane: str) -> str:
    return lane.rpartition("_")[0]


def link_table(net_file: Path, junction: str) -> dict:
    """{(car connection, car connection): (foes, first yields to second)} of a junction: its
    right of way as SUMO reads it (the ``<request>`` table), keyed by (from lane, to lane)."""
    node = sumolib_net(net_file).getNode(junction)
    links = [c for edge in node.getIncoming() for lane in edge.getLanes() for c in lane.getOutgoing()
             if c.getFromLane().allows(VEHICLE_CLASS) and c.getToLane().allows(VEHICLE_CLASS) and node.getLinkIndex(c) >= 0]
    key = lambda c: (c.getFromLane().getID(), c.getToLane().getID())  # noqa: E731
    return {(key(a), key(b)): (node.areFoes(node.getLinkIndex(a), node.getLinkIndex(b)), node.forbids(a, b))
            for a in links for b in links}


def cut_net(net_file: Path, junction: str, radius: float, out: Path) -> dict:
    """Writes the junction's arms up to ``radius`` (their chains: :func:`read_net` at that arm
    length) as a net of their own at ``out``, in the city's coordinates; returns what it kept
    ({"edges", "nodes", "links"}). Raises InputError when the cut would not keep the junction's
    right of way."""
    net_file, out = Path(net_file), Path(out)
    info = read_net(net_file, junction, radius)
    net = sumolib_net(net_file)
    nodes = {junction}
    for chain in info.chains.values():  # the nodes along each arm, between its edges
        nodes.update(net.getEdge(a).getToNode().getID() for a, _ in zip(chain, chain[1:]))
    edges = set(info.edge_lengths)
    for node in nodes:  # every edge meeting them: sidewalks, bike lanes and stubs too
        edges.update(e.getID() for e in net.getNode(node).getIncoming() + net.getNode(node).getOutgoing() if e.getFunction() == "")
    far = {net.getEdge(e).getFromNode().getID() for e in edges} | {net.getEdge(e).getToNode().getID() for e in edges}
    far -= nodes
    try:
        tree = ET.parse(net_file)
    except ET.ParseError as error:
        raise InputError(f"{net_file}: net: cannot read SUMO net ({error})") from None
    root = tree.getroot()
    kept_lanes: set[str] = set()
    for element in list(root):
        tag, element_id = element.tag, element.attrib.get("id", "")
        if tag == "edge":
            keep = _internal_of(element_id, nodes) if element.attrib.get("function") in ("internal", "crossing", "walkingarea") \
                else element_id in edges
            if not keep:
                root.remove(element)
                continue
            if element.attrib.get("bidi") and element.attrib["bidi"] not in edges:
                del element.attrib["bidi"]
            kept_lanes.update(lane.attrib["id"] for lane in element.iter("lane"))
        elif tag in ("tlLogic", "roundabout"):  # no signal is kept; a roundabout's ring is cut
            root.remove(element)
    for element in list(root):
        tag, element_id = element.tag, element.attrib.get("id", "")
        if tag == "edge":
            for lane in element.iter("lane"):
                for neighbour in list(lane.iter("neigh")):
                    if neighbour.attrib.get("lane") not in kept_lanes:
                        lane.remove(neighbour)
        elif tag == "junction":
            if element_id in nodes or _internal_of(element_id, nodes):
                continue
            if element_id not in far:
                root.remove(element)
                continue
            incoming = [lane for lane in element.attrib.get("incLanes", "").split() if lane in kept_lanes and not lane.startswith(":")]
            for child in list(element):
                element.remove(child)
            element.attrib.update({"type": "dead_end", "incLanes": " ".join(incoming), "intLanes": ""})
        elif tag == "connection":
            source, target, via = element.attrib["from"], element.attrib["to"], element.attrib.get("via", "")
            kept = (source in edges or _internal_of(source, nodes)) and (target in edges or _internal_of(target, nodes))
            kept = kept and (not via or via in kept_lanes) and "tl" not in element.attrib
            if kept and not source.startswith(":") and net.getEdge(source).getToNode().getID() in far:
                kept = False  # at a far end: a dead end now
            if not kept:
                root.remove(element)
    ET.indent(tree)
    out.parent.mkdir(parents=True, exist_ok=True)
    tree.write(out, encoding="UTF-8", xml_declaration=True)
    sumolib_net.cache_clear()  # the cut may be written over an older file of the same name
    read_net.cache_clear()
    city, cut = link_table(net_file, junction), link_table(out, junction)
    if city != cut:
        changed = sum(city.get(k) != cut.get(k) for k in city.keys() | cut.keys())
        out.unlink(missing_ok=True)
        raise InputError(f"{net_file}: junction {junction}: the cut changes {changed} of its {len(city)} car-link relations")
    return {"edges": len(edges), "nodes": len(nodes), "links": len(city)}
