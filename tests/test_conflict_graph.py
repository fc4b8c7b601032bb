"""graph.rule="conflict": the ego linked to the HVs on lanes whose connections
conflict with its path (the net's link foes, read once with sumolib), on the bundled net and
on a netconvert-built T-junction, against hand counts; what an ego could compute on the road."""

import math

import numpy as np
import pytest

from cgrl_sumo.config import EnvConfig, GraphConfig
from cgrl_sumo.mdp.graph import Road, build_graph
from cgrl_sumo.sim.network import conflict_lanes
from cgrl_sumo.sim.scenario import load_scenario
from cgrl_sumo.sim.vehicles import Vehicles

NORTH, WEST, SOUTH = math.pi / 2, math.pi, -math.pi / 2


def approaches(conflicts) -> set[str]:
    return {lane for lane in conflicts.foe_lanes if not lane.startswith(":")}


def test_bundled_net_foe_approaches_by_hand():
    # left (s -> w) and straight (s -> n) cross or merge with traffic from every other arm;
    # a right turn (s -> e) merges with w -> e (straight) and n -> e (left) only
    for task, expected in (("left", {"e_in_0", "n_in_0", "w_in_0"}), ("straight", {"e_in_0", "n_in_0", "w_in_0"}),
                           ("right", {"n_in_0", "w_in_0"})):
        scenario = load_scenario(task)
        conflicts = conflict_lanes(scenario.net_file, scenario.junction, scenario.ego.origin, scenario.ego.destination)
        assert approaches(conflicts) == expected, task
        assert "s_in_0" in conflicts.ego_lanes and f"{scenario.ego.destination}_0" in conflicts.exit_lanes
        assert conflicts.foe_lanes.isdisjoint(conflicts.ego_lanes)
        assert any(lane.startswith(":") for lane in conflicts.foe_lanes)  # the foe connections' internal lanes too


def test_t_junction_foe_approaches_by_hand(tmp_path):
    import sys

    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent / "envs"))
    from test_user_nets import build_user_net

    net = build_user_net(tmp_path, arms=("n", "s", "w"))  # main road north-south, the minor arm west
    # the ego turns left from the south onto the minor arm: n -> s crosses it, n -> w merges
    # with it, w -> n crosses it; so both other approaches, one lane each
    assert approaches(conflict_lanes(net, "C", "s_in", "w_out")) == {"n_in_0", "w_in_0"}
    # straight on the main road: the minor arm's left turn w -> n crosses it; the opposite
    # approach's straight n -> s and right turn n -> w keep clear (netconvert's turnaround
    # n -> n would cross, but no HV drives one: it is not counted)
    assert approaches(conflict_lanes(net, "C", "s_in", "n_out")) == {"w_in_0"}


def test_ego_edges_follow_lanes_distance_and_the_ego_crossing():
    scenario = load_scenario("left").with_overrides(graph__rule="conflict")
    road, env = Road.of(scenario), EnvConfig()
    graph = GraphConfig(rule="conflict")
    rows = [(2, -20, 9, NORTH), (30, 2, 8, WEST), (20, -2, 8, 0.0), (2, -30, 8, NORTH), (2, -12, 8, NORTH), (45, 2, 8, WEST),
            (-20, 2, 8, WEST)]
    lanes = ["s_in_0", "e_in_0", "e_out_0", "s_in_0", "s_in_0", "e_in_0", "w_out_0"]
    state = Vehicles.from_rows([f"v{i}" for i in range(7)], rows, lanes=lanes)
    g = build_graph(state, graph, env, road)
    linked = {int(g.rows[k]) for k in np.flatnonzero(g.adjacency[0])}
    # yes: the foe on e_in 30 m out, the leader 8 m ahead, the HV ahead on the ego's exit
    # (its next leader); no: the HV leaving on e_out (no conflict), the follower 10 m
    # behind, the foe 45 m out (beyond conflict_radius 40)
    assert linked == {1, 4, 6}
    assert np.array_equal(g.adjacency[0], g.adjacency[:, 0])
    box = build_graph(state, GraphConfig(), env, road)
    assert np.array_equal(g.adjacency[1:, 1:], box.adjacency[1:, 1:])  # HV-HV edges as the box gives them
    crossed = build_graph(state._replace(lanes=("w_out_0",) + tuple(lanes[1:])), graph, env, road)  # the ego on its exit
    assert 1 not in {int(crossed.rows[k]) for k in np.flatnonzero(crossed.adjacency[0])}  # no junction ahead: no foes
    with pytest.raises(ValueError, match="lanes"):
        build_graph(state._replace(lanes=None), graph, env, road)


@pytest.mark.parametrize("backend", ["sumo", "highway"])
def test_both_backends_report_lanes_for_the_conflict_graph(backend):
    from cgrl_sumo.mdp.env import make_env

    env = make_env(backend=backend, scenario="left", graph__rule="conflict")
    try:
        obs, _ = env.reset(seed=5)
        linked = 0
        for _ in range(5):
            state = env.backend.vehicles()
            assert state.lanes is not None and len(state.lanes) == len(state.ids)
            assert state.lanes[0] in ("s_in_0", "w_out_0") or state.lanes[0].startswith(":")  # the ego's own lanes
            linked += int(obs["adjacency"][0].sum())
            obs, _, terminated, truncated, _ = env.step(2)
            if terminated or truncated:
                break
        assert linked > 0
    finally:
        env.close()
