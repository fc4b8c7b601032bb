"""The graph builder on hand-made vehicle states (docs/environment.md)."""

import numpy as np
import pytest

from cgrl_sumo.config import EnvConfig, GraphConfig
from cgrl_sumo.mdp.graph import build_graph
from cgrl_sumo.sim.vehicles import Vehicles

pytestmark = pytest.mark.unit  # pure: no SUMO, no subprocess

ENV, GRAPH = EnvConfig(), GraphConfig()


def vehicles(rows):
    """rows of (x, y, speed, heading)."""
    return Vehicles.from_rows([f"v{i}" for i in range(len(rows))], rows)


def test_row0_is_ego_then_nearest_by_distance():
    g = build_graph(vehicles([(0, 0, 5, 0), (50, 0, 0, 0), (3, 4, 0, 0), (0, -20, 0, 0)]), GRAPH, ENV)
    assert list(g.rows) == [0, 2, 3, 1]
    assert g.features[1, 1] == pytest.approx(3 / 100) and g.features[1, 2] == pytest.approx(4 / 100)


def test_absent_rows_are_zero_and_count_capped():
    g = build_graph(vehicles([(0, 0, 1, 0), (1, 1, 1, 0)]), GRAPH, ENV)
    assert g.features.shape == (15, 7) and g.adjacency.shape == (15, 15)
    assert g.features[:2, 0].tolist() == [1, 1]
    assert not g.features[2:].any() and not g.adjacency[2:].any() and not g.adjacency[:, 2:].any()
    many = build_graph(vehicles([(i, 0, 0, 0) for i in range(30)]), GRAPH, ENV)
    assert many.features[:, 0].sum() == 15 and list(many.rows) == list(range(15))


def test_thresholds_are_strict_at_10m_and_30m():
    g = build_graph(
        vehicles([(0, 0, 0, 0), (10.0, 0, 0, 0), (9.999, 0, 0, 0), (0, 30.0, 0, 0), (0, 29.999, 0, 0)]), GRAPH, ENV
    )
    index = {v: r for r, v in enumerate(g.rows)}
    edge = lambda a, b: g.adjacency[index[a], index[b]]
    assert edge(0, 1) == 0 and edge(0, 2) == 1
    assert edge(0, 3) == 0 and edge(0, 4) == 1
    assert edge(1, 2) == 1 and edge(3, 4) == 1  # 0.001 m apart
    assert edge(2, 4) == 1  # |dx| 9.999, |dy| 29.999
    assert edge(1, 4) == 0  # |dx| 10


def test_adjacency_symmetric_zero_diagonal_binary():
    rng = np.random.default_rng(0)
    rows = [(x, y, s, h) for x, y, s, h in rng.uniform([-40, -40, 0, -3], [40, 40, 10, 3], (15, 4))]
    a = build_graph(vehicles(rows), GRAPH, ENV).adjacency
    assert np.array_equal(a, a.T) and not np.diag(a).any() and set(np.unique(a)) <= {0.0, 1.0}


def test_thresholds_configurable():
    near = vehicles([(0, 0, 0, 0), (15, 0, 0, 0)])
    assert build_graph(near, GRAPH, ENV).adjacency[0, 1] == 0
    assert build_graph(near, GraphConfig(dx=20), ENV).adjacency[0, 1] == 1


def test_normalisation_and_heading():
    g = build_graph(vehicles([(-100, 100, 10, np.pi / 2), (250, 0, 40, np.pi)]), GRAPH, ENV)
    ego, far = g.features[0], g.features[1]
    assert ego[1] == -1 and ego[2] == 1
    assert ego[3] == pytest.approx(0, abs=1e-6) and ego[4] == pytest.approx(0.5)  # north at 10 m/s
    assert ego[5] == pytest.approx(0, abs=1e-6) and ego[6] == pytest.approx(1)
    assert far[1] == 1 and far[3] == -1  # clipped


def test_radius_rule_sees_crossing_traffic_the_paper_box_misses():
    # the ego 12 m south of the centre heading north; an HV 20 m west on the main road, one far east
    scene = vehicles([(2, -12, 9, np.pi / 2), (-20, -2, 8, 0.0), (45, 2, 8, np.pi), (2, -30, 8, np.pi / 2)])
    paper = build_graph(scene, GraphConfig(), ENV)
    radius = build_graph(scene, GraphConfig(rule="radius", radius=30.0), ENV)
    west = list(paper.rows).index(1)
    east = list(paper.rows).index(2)
    behind = list(paper.rows).index(3)
    assert paper.adjacency[0, west] == 0  # |dx| = 22 m >= 10 m: the box misses the crossing HV
    assert radius.adjacency[0, west] == 1 and radius.adjacency[west, 0] == 1  # 24 m away
    assert radius.adjacency[0, east] == 0  # 44 m away
    assert paper.adjacency[0, behind] == 1 and radius.adjacency[0, behind] == 1
    assert (radius.adjacency == radius.adjacency.T).all() and not radius.adjacency.diagonal().any()
    with pytest.raises(ValueError, match="rule"):
        GraphConfig(rule="knn")


def test_the_clip_and_scale_helpers_round_as_numpy_does():
    """build_graph clips with ufuncs and scales the ego's row in Python floats (numpy's
    wrappers cost more than the work on one graph); the values must be np.clip's bitwise."""
    from cgrl_sumo.mdp.graph import _clip, _scale, _scale_one

    values = np.concatenate([np.random.default_rng(0).normal(0, 80, 5000), [np.nan, np.inf, -np.inf, -100.0, 100.0, 0.0]])
    assert np.array_equal(_clip(values), np.clip(values, -1.0, 1.0), equal_nan=True)
    assert np.array_equal(_clip(values / 50, 0.0, 1.0), np.clip(values / 50, 0.0, 1.0), equal_nan=True)
    for bounds in ((-100.0, 100.0), (-20.0, 20.0)):
        expected = np.clip(2.0 * (values[:-6] - bounds[0]) / (bounds[1] - bounds[0]) - 1.0, -1.0, 1.0)
        assert np.array_equal(_scale(values[:-6], bounds), expected)
        assert all(_scale_one(v, bounds) == e for v, e in zip(values[:-6], expected))
