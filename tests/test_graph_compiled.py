"""The compiled graph builder (cgrl_sumo/mdp/_graph.c) against build_graph: the same bits."""

import itertools
import zlib

import numpy as np
import pytest

from cgrl_sumo.config import EnvConfig, GraphConfig
from cgrl_sumo.mdp import graph as graph_module
from cgrl_sumo.mdp.graph import CompiledGraph, EgoPath, Road, build_graph, graph_builder
from cgrl_sumo.sim.vehicles import Vehicles, sumo_angle_to_heading

pytestmark = pytest.mark.unit  # pure: no SUMO, no subprocess
compiled = pytest.mark.skipif(graph_module._graph is None, reason="the compiled builder is not part of this install")

ENV = EnvConfig()
# a straight path and one that bends left through the junction, as the bundled nets' are
PATHS = (EgoPath(np.array([[2.0, -30.0], [2.0, 0.0], [2.0, 30.0]]), stop_line=22.0),
         EgoPath(np.array([[1.6, -100.0], [1.6, -7.2], [1.0, -3.0], [-1.5, 0.4], [-4.8, 1.5], [-7.2, 1.6], [-100.0, 1.6]]), stop_line=92.8))


def scenes(rng: np.random.Generator, count: int):
    """Vehicles as the backends report them, and the cases where the two builders could part:
    equal distances (ties in the order), more vehicles than rows, headings along the path's
    segments (no crossing), positions on its corners, values beyond the ranges."""
    for k in range(count):
        V = int(rng.integers(1, 25))
        x, y = rng.uniform(-70, 70, V), rng.uniform(-70, 70, V)
        if k % 4 == 0 and V > 3:  # a ring around the ego: the same distance, to the bit
            x[1:4], y[1:4] = x[0] + np.array([3.0, -4.0, 0.0]), y[0] + np.array([4.0, 3.0, -5.0])
        if k % 5 == 0:  # on the path's corners
            points = PATHS[1].points
            picks = rng.integers(len(points), size=V)
            x, y = points[picks, 0].copy(), points[picks, 1].copy()
        angles = rng.choice([0.0, 90.0, 180.0, 270.0, *rng.uniform(0, 360, 4)], size=V)
        speed = rng.uniform(0, 30, V)  # beyond v_range's 20 m/s too
        rows = list(zip(x, y, speed, sumo_angle_to_heading(angles)))
        yield Vehicles.from_rows([f"v{i}" for i in range(V)], rows, accel=rng.normal(0, 4, V).tolist())


def bits(array: np.ndarray) -> np.ndarray:
    return array.view(np.uint32 if array.dtype == np.float32 else np.uint64)  # -0.0 and NaN payloads count


@compiled
def test_the_env_takes_the_compiled_builder_for_the_options_it_covers():
    """Where the install built it, graph_builder hands the bundled observation to it."""
    assert isinstance(graph_builder(GraphConfig(), EnvConfig(), None), CompiledGraph)


@compiled
@pytest.mark.parametrize(("frame", "map_features", "accelerations", "rule", "rows"),
                         [(*options, 15) for options in itertools.product(("ego", "absolute"), (True, False), (True, False), ("paper", "radius"))]
                         + [("ego", True, True, "paper", 4), ("ego", True, True, "radius", 1)])
def test_the_compiled_builder_gives_build_graphs_bits(frame, map_features, accelerations, rule, rows):
    graph = GraphConfig(rows=rows, frame=frame, map_features=map_features, accelerations=accelerations, rule=rule)
    rng = np.random.default_rng(zlib.crc32(repr((frame, map_features, accelerations, rule, rows)).encode()))  # the same in every process
    for path in PATHS:
        road = Road(path)
        builder = CompiledGraph(graph, ENV, road)
        for vehicles in scenes(rng, 150):
            mine, theirs = builder(vehicles), build_graph(vehicles, graph, ENV, road)
            assert mine.rows.tolist() == theirs.rows.tolist()
            assert np.array_equal(bits(mine.features), bits(theirs.features))
            assert np.array_equal(bits(mine.adjacency), bits(theirs.adjacency))


@compiled
def test_the_compiled_builder_reads_strided_columns_and_refuses_other_types():
    vehicles = next(scenes(np.random.default_rng(0), 1))
    graph, road = GraphConfig(map_features=True, accelerations=True), Road(PATHS[1])
    builder = CompiledGraph(graph, ENV, road)
    wide = np.zeros((vehicles.x.size, 3))
    wide[:, 1] = vehicles.x  # a column of a wider array: strided
    strided = vehicles._replace(x=wide[:, 1])
    assert not strided.x.flags.c_contiguous
    assert np.array_equal(builder(strided).features, build_graph(vehicles, graph, ENV, road).features)
    with pytest.raises(TypeError, match="x must be a one-dimensional array of float64"):
        builder(vehicles._replace(x=vehicles.x.astype(np.float32)))
    with pytest.raises(ValueError, match="accelerations"):
        builder(vehicles._replace(accel=None))


def test_the_options_it_does_not_cover_go_to_build_graph():
    road = Road(PATHS[0])
    for graph in (GraphConfig(intentions=True), GraphConfig(rule="conflict")):
        assert not CompiledGraph.covers(graph)
        with pytest.raises(ValueError, match="covers"):
            CompiledGraph(graph, ENV, road)
        assert not isinstance(graph_builder(graph, ENV, road), CompiledGraph)
    assert isinstance(graph_builder(GraphConfig(), ENV), CompiledGraph) == (graph_module._graph is not None)
    with pytest.raises(ValueError, match="Road.of"):
        graph_builder(GraphConfig(map_features=True), ENV)
