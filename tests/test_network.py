"""The bundled net (docs/environment.md), read back with sumolib."""

import math

import pytest
import sumolib

from cgrl_sumo.sim.network import build_net
from cgrl_sumo.sim.scenario import NETWORK_DIR

NET = NETWORK_DIR / "intersection.net.xml"


def read(path=NET):
    return sumolib.net.readNet(str(path), withInternal=True)


def test_lanes_are_4m_and_arms_30m():
    net = read()
    edges = net.getEdges(withInternal=False)
    assert len(edges) == 8
    for edge in edges:
        assert edge.getLaneNumber() == 1
        assert math.isclose(edge.getLane(0).getWidth(), 4.0)
        assert abs(edge.getLength() - 30.0) <= 0.5, edge.getID()


def test_junction_is_priority_at_origin():
    centre = read().getNode("C")
    assert centre.getType() == "priority"
    assert centre.getCoord() == (0.0, 0.0)


def test_main_road_has_priority_over_minor():
    net = read()
    for main in ("e_in", "w_in", "e_out", "w_out"):
        for minor in ("n_in", "s_in", "n_out", "s_out"):
            assert net.getEdge(main).getPriority() > net.getEdge(minor).getPriority()


def test_all_twelve_movements_and_no_u_turns():
    net = read()
    movements = {
        (c.getFrom().getID(), c.getTo().getID(), c.getDirection())
        for c in net.getNode("C").getConnections()
        if not c.getFrom().getID().startswith(":")  # internal lanes repeat them
    }
    assert len({(a, b) for a, b, _ in movements}) == 12
    directions = {d for _, _, d in movements}
    assert directions == {"l", "s", "r"}
    assert ("s_in", "w_out", "l") in movements  # the left task
    assert ("s_in", "n_out", "s") in movements  # straight
    assert ("s_in", "e_out", "r") in movements  # right


def test_axes_x_east_y_north():
    net = read()
    assert net.getNode("E").getCoord()[0] > 0 and net.getNode("N").getCoord()[1] > 0


def test_build_net_regenerates_the_same_geometry(tmp_path):
    rebuilt = build_net(output=tmp_path / "rebuilt.net.xml")
    ours, theirs = read(), read(rebuilt)
    for edge in ours.getEdges(withInternal=False):
        other = theirs.getEdge(edge.getID())
        assert other.getShape() == edge.getShape()
        assert other.getLength() == edge.getLength()


@pytest.mark.unit
def test_the_bundled_arms_are_one_edge_each_inside_the_arm_length():
    from cgrl_sumo.sim.network import NETWORK_DIR, read_net

    info = read_net(NETWORK_DIR / "intersection.net.xml", "C")
    assert info.chains == {edge: (edge,) for edge in info.edge_lengths} and info.spans == {}
    assert info.route("s_in", "w_out") == ("s_in", "w_out") and info.rest("w_out") == ("w_out",)
    assert all(info.span(edge) == (0.0, length) for edge, length in info.edge_lengths.items())
