"""The observation's options: the ego frame, map features from the ego's path,
HVs' turn intentions, on hand-made states and on both real backends."""

import math

import numpy as np
import pytest

from cgrl_sumo.config import EnvConfig, GraphConfig
from cgrl_sumo.mdp.graph import EgoPath, Road, build_graph, feature_names, kinematics
from cgrl_sumo.sim.vehicles import Vehicles

ENV = EnvConfig()
NORTH, WEST, SOUTH = math.pi / 2, math.pi, -math.pi / 2
# a straight path north along x = 2 from y = -30 to y = 30; its stop line 22 m along it (y = -8)
PATH = EgoPath(np.array([[2.0, -30.0], [2.0, 0.0], [2.0, 30.0]]), stop_line=22.0)
ROAD = Road(PATH)


def vehicles(rows, turns=None):
    return Vehicles.from_rows([f"v{i}" for i in range(len(rows))], rows, turns)


@pytest.mark.unit
def test_feature_columns_follow_the_options():
    assert len(feature_names(GraphConfig())) == 7
    assert len(feature_names(GraphConfig(map_features=True))) == 10
    assert feature_names(GraphConfig(map_features=True, intentions=True))[-3:] == ("turn_left", "turn_straight", "turn_right")


@pytest.mark.unit
def test_ego_frame_holds_offsets_and_kinematics_inverts_both_frames():
    state = vehicles([(2, -10, 9, NORTH), (20, 5, 8, WEST), (-2, 19, 8, SOUTH)])
    ego_graph = GraphConfig(frame="ego")
    g = build_graph(state, ego_graph, ENV)
    assert g.features[0, 1:3] == pytest.approx([2 / 100, -10 / 100])  # the ego's own row stays absolute
    assert g.features[1, 1:5] == pytest.approx([18 / 100, 15 / 100, -8 / 20, -9 / 20], abs=1e-6)  # (20 - 2, 5 + 10), (-8 - 0, 0 - 9)
    for graph in (GraphConfig(), ego_graph):
        back = kinematics(build_graph(state, graph, ENV).features, graph, ENV)
        expected = np.stack([state.x, state.y, state.vx, state.vy], 1)[build_graph(state, graph, ENV).rows]
        assert back == pytest.approx(expected, abs=1e-4)


@pytest.mark.unit
def test_map_features_measure_where_headings_cross_the_ego_path():
    graph = GraphConfig(map_features=True)
    # the ego at y = -10 on the path; an HV 18 m east of the path heading west at y = 5
    # crosses it 15 m ahead of the ego; one heading south at x = -2 never crosses x = 2
    g = build_graph(vehicles([(2, -10, 9, NORTH), (20, 5, 8, WEST), (-2, 19, 8, SOUTH)]), graph, ENV, ROAD)
    crosses, to_conflict, ego_to_conflict = g.features[:3, 7:10].T
    assert g.features[0, 8] == pytest.approx((22 - 20) / 50)  # the ego's row: 2 m to its stop line
    assert crosses.tolist() == [0, 1, 0]
    assert to_conflict[1] == pytest.approx(18 / 50) and ego_to_conflict[1] == pytest.approx(15 / 50)
    assert to_conflict[2] == 0 and ego_to_conflict[2] == 0
    # an HV that has passed the path (heading away from it) does not cross it either
    away = build_graph(vehicles([(2, -10, 9, NORTH), (-10, 5, 8, WEST)]), graph, ENV, ROAD)
    assert away.features[1, 7] == 0
    with pytest.raises(ValueError, match="Road.of"):
        build_graph(vehicles([(2, -10, 9, NORTH)]), graph, ENV)


@pytest.mark.unit
def test_intentions_are_one_hot_and_zero_where_unknown():
    graph = GraphConfig(intentions=True)
    g = build_graph(vehicles([(2, -10, 9, NORTH), (20, 5, 8, WEST), (-2, 19, 8, SOUTH)], turns=[0, 2, -1]), graph, ENV)
    assert g.features[:3, 7:10].tolist() == [[1, 0, 0], [0, 0, 1], [0, 0, 0]]
    assert not build_graph(vehicles([(2, -10, 9, NORTH)]), graph, ENV).features[:, 7:].any()  # no turns reported


def test_bundled_routes_turn_as_the_map_says():
    from cgrl_sumo.sim.network import route_turns
    from cgrl_sumo.sim.scenario import load_scenario

    scenario = load_scenario("left")
    turns = route_turns(scenario.net_file, scenario.junction)
    assert len(turns) == 12
    assert turns[("s_in", "w_out")] == 0 and turns[("s_in", "n_out")] == 1 and turns[("s_in", "e_out")] == 2
    assert turns[("w_in", "n_out")] == 0 and turns[("e_in", "n_out")] == 2


def test_sumo_reports_each_hvs_turn_from_its_route():
    from cgrl_sumo.mdp.env import make_env
    from cgrl_sumo.sim.network import route_turns

    env = make_env(backend="sumo", scenario="left", graph__intentions=True, graph__map_features=True,
                   graph__accelerations=False)
    try:
        assert env.observation_space["features"].shape == (15, 13)
        turns = route_turns(env.scenario.net_file, env.scenario.junction)
        checked = 0
        env.reset(seed=4)
        for _ in range(4):
            obs, *_ = env.step(0)
            state = env.backend.vehicles()
            assert state.turns[0] == turns[("s_in", "w_out")]
            for vid, code in zip(state.ids[1:], state.turns[1:]):
                route = env.backend.sumo.vehicle.getRouteID(vid)
                assert code == turns.get(_route_pair(route), -1)
                checked += 1
            assert obs["features"].shape == (15, 13) and np.abs(obs["features"]).max() <= 1.0
        assert checked > 5
    finally:
        env.close()


def _route_pair(route_id: str) -> tuple[str, str] | None:
    """r_<entry>_<exit> with edges like s_in, w_out."""
    if not route_id.startswith("r_"):
        return None
    parts = route_id[2:].split("_")
    return ("_".join(parts[:2]), "_".join(parts[2:]))


def test_highway_reports_the_same_turn_codes():
    from cgrl_sumo.mdp.env import make_env
    from cgrl_sumo.sim.network import route_turns

    env = make_env(backend="highway", scenario="left", graph__intentions=True)
    try:
        obs, _ = env.reset(seed=2)
        state = env.backend.vehicles()
        assert state.turns[0] == route_turns(env.scenario.net_file, env.scenario.junction)[("s_in", "w_out")]
        assert set(state.turns[1:].tolist()) <= {-1, 0, 1, 2} and (state.turns[1:] >= 0).any()
        present = obs["features"][:, 0] > 0.5
        assert (obs["features"][present][:, -3:].sum(1) <= 1).all()  # the intention columns come last
    finally:
        env.close()


def test_gap_rule_acts_the_same_in_either_frame():
    from cgrl_sumo.mdp.simulate import simulate_policy
    from cgrl_sumo.sim.scenario import load_scenario

    scenario = load_scenario("left")
    absolute = simulate_policy(scenario, "gap", 20, 0, "sumo", {}, heldout=True)
    ego = simulate_policy(scenario, "gap", 20, 0, "sumo", {"graph__frame": "ego", "graph__map_features": "true"}, heldout=True)
    assert absolute["collision_pct"] == ego["collision_pct"] and absolute["avg_speed"] == pytest.approx(ego["avg_speed"], abs=1e-3)


@pytest.mark.unit
def test_accelerations_are_the_last_column_in_units_of_their_scale():
    graph = GraphConfig(map_features=True, intentions=True, accelerations=True, accel_scale=4.0)
    assert feature_names(graph)[-4:] == ("turn_left", "turn_straight", "turn_right", "accel")
    rows = [(2, -10, 9, NORTH), (20, 5, 8, WEST), (-2, 19, 8, SOUTH)]
    state = Vehicles.from_rows(["a", "b", "c"], rows, [0, 1, -1], accel=[-2.0, 1.0, -9.0])
    g = build_graph(state, graph, ENV, ROAD)
    assert g.features[:3, -1] == pytest.approx(np.clip(np.array([-2.0, 1.0, -9.0])[g.rows] / 4.0, -1, 1))
    assert g.features[:3, -4:-1].sum() == 2  # the intentions before it, one-hot where known
    with pytest.raises(ValueError, match="accelerations"):
        build_graph(vehicles(rows), GraphConfig(accelerations=True), ENV)


@pytest.mark.parametrize("backend", ["sumo", "highway"])
def test_each_backend_reports_accelerations_over_the_last_step(backend):
    """SUMO's own (getAcceleration) on the SUMO backend, the speed change of the last step
    on highway-env; the ego brakes at about its controller's rate when it decelerates."""
    from cgrl_sumo.mdp.env import make_env
    from cgrl_sumo.mdp.graph import Road

    env = make_env(backend=backend, scenario="left", graph__accelerations=True)
    try:
        assert env.observation_space["features"].shape == (15, 11)
        env.reset(seed=4)
        braked = []
        for action in (2, 2, 0, 1):
            obs, *_ = env.step(action)
            state = env.backend.vehicles()
            if backend == "sumo":
                assert state.accel.tolist() == [env.backend.sumo.vehicle.getAcceleration(v) for v in state.ids]
            assert np.isfinite(state.accel).all()
            graph = build_graph(state, env.scenario.graph, env.scenario.env, Road.of(env.scenario))
            np.testing.assert_array_equal(obs["features"], graph.features)
            braked.append(state.accel[0])
        assert braked[0] < -1.0 and braked[3] > 0.5  # decelerate from 9 m/s, then accelerate back
    finally:
        env.close()


def test_highway_accelerations_are_each_vehicles_speed_change_over_the_step():
    """With one simulation step per decision, each vehicle's acceleration on highway-env is
    its speed change over that step, measured here from outside the backend."""
    from cgrl_sumo.mdp.env import make_env

    env = make_env(backend="highway", scenario="left", graph__accelerations=True, env__decision_interval=0.1)
    try:
        env.reset(seed=4)
        checked = 0
        for action in (2,) * 5 + (1,) * 5:
            before = {id(v): (v, v.speed) for v in env.backend.env.road.vehicles}
            env.step(action)
            state = env.backend.vehicles()
            ordered = [env.backend.ego] + [v for v in env.backend.env.road.vehicles if v is not env.backend.ego]
            for vehicle, accel in zip(ordered, state.accel):
                seen, speed = before.get(id(vehicle), (None, 0.0))
                if seen is vehicle:
                    assert accel == pytest.approx((vehicle.speed - speed) / 0.1)
                    checked += 1
        assert checked > 20
    finally:
        env.close()


@pytest.mark.unit
def test_approach_is_the_closest_predicted_distance_with_the_ego_going():
    """graph.approach: each HV at constant velocity against the ego accelerating one rung per
    decision along its path (ego_plan, the gap rule's prediction), over the horizon: the
    closest distance in units of approach_scale and when, in units of the horizon."""
    from cgrl_sumo.config import EgoConfig
    from cgrl_sumo.mdp.graph import ego_plan

    graph = GraphConfig(accelerations=True, approach=True, approach_horizon=4.0, approach_scale=20.0)
    assert feature_names(graph)[-3:] == ("accel", "approach", "approach_time")
    road = Road(PATH, ego=EgoConfig())
    # the ego at y = -10 (20 m along the path) at 5 m/s; one HV parked on the path 15 m ahead,
    # one 18 m east of it heading west at 8 m/s, one far behind driving away
    rows = [(2, -10, 5, NORTH), (2, 5, 0, NORTH), (20, 5, 8, WEST), (2, -60, 10, SOUTH)]
    state = Vehicles.from_rows(["ego", "parked", "crossing", "away"], rows, accel=[0.0] * 4)
    g = build_graph(state, graph, ENV, road)
    times = np.arange(1, 41) * 0.1
    arcs = ego_plan(20.0, 5.0, (1,), EgoConfig(), ENV.decision_interval, times)
    # the plan itself: going from 5 m/s, never slower, within the ego's acceleration and top rung
    planned = np.diff(np.concatenate(([20.0], arcs))) / 0.1  # (T,) m/s
    ego = EgoConfig()
    assert planned[0] >= 5.0 and (np.diff(planned) >= -1e-9).all() and planned[-1] > 5.5
    assert (np.diff(np.concatenate(([5.0], planned))) <= ego.max_accel * 0.1 + 1e-9).all()
    assert planned.max() <= max(ego.target_speeds) + 1e-9
    ego_y = -30.0 + arcs  # the path runs north along x = 2
    expected = {
        "parked": np.abs(ego_y - 5.0),
        "crossing": np.hypot(20.0 - 8.0 * times - 2.0, 5.0 - ego_y),
        "away": np.abs(-60.0 - 10.0 * times - ego_y),
    }
    assert not g.features[0, -2:].any()  # the ego's own row
    for row, vid in enumerate(np.array(state.ids)[g.rows]):
        if vid == "ego":
            continue
        gap = expected[vid]
        k = int(np.argmin(gap))
        assert g.features[row, -2] == pytest.approx(min(2.0 * gap[k] / 20.0 - 1.0, 1.0), abs=1e-5), vid
        assert g.features[row, -1] == pytest.approx(2.0 * times[k] / 4.0 - 1.0, abs=1e-5), vid
    by_id = dict(zip(np.array(state.ids)[g.rows], g.features[: len(rows)]))
    assert by_id["parked"][-2] < -0.9 and by_id["away"][-2] == 1.0 and by_id["away"][-1] == pytest.approx(-0.95)
    with pytest.raises(ValueError, match="Road.of"):
        build_graph(state, GraphConfig(approach=True), ENV)
    with pytest.raises(ValueError, match="controller"):
        build_graph(state, GraphConfig(approach=True), ENV, ROAD)  # a road without the ego's controller


def test_sumo_observes_the_approach_as_the_graph_builds_it():
    from cgrl_sumo.mdp.env import make_env

    env = make_env(backend="sumo", scenario="left", graph__approach=True)
    try:
        names = feature_names(env.scenario.graph)
        assert names[-2:] == ("approach", "approach_time") and env.observation_space["features"].shape == (15, len(names))
        env.reset(seed=4)
        seen = 0
        for _ in range(6):
            obs, *_ = env.step(1)
            graph = build_graph(env.backend.vehicles(), env.scenario.graph, env.scenario.env, Road.of(env.scenario))
            np.testing.assert_array_equal(obs["features"], graph.features)
            present = obs["features"][:, 0] > 0.5
            assert np.abs(obs["features"]).max() <= 1.0
            seen += int(present[1:].sum())
        assert seen > 0
    finally:
        env.close()


@pytest.mark.unit
def test_lane_paths_predict_along_every_route_a_vehicle_may_drive():
    """approach_prediction="route": a vehicle on a lane shared by two routes is predicted along
    both (its turn unknown) or along its turn's (known); past a path's end straight on; one on
    no path at constant velocity; the closest of a vehicle's predictions counts."""
    from cgrl_sumo.mdp.graph import LanePaths

    # from (0, -30) north to the junction at (0, 0); then straight on to (0, 30), or left to (-30, 0)
    straight = EgoPath(np.array([[0.0, -30.0], [0.0, 0.0], [0.0, 30.0]]), stop_line=30.0)
    left = EgoPath(np.array([[0.0, -30.0], [0.0, 0.0], [-30.0, 0.0]]), stop_line=30.0)
    lanes = LanePaths([straight, left], turns=[1, 0])
    times = np.array([1.0, 2.0, 4.0])
    # a: 10 m before the junction at 5 m/s north; b: on the left route's second leg heading west
    # at 5 m/s; c: 10 m east of every lane, heading north at 2 m/s
    x, y = np.array([0.0, -10.0, 10.0]), np.array([-10.0, 0.0, -20.0])
    vx, vy = np.array([0.0, -5.0, 0.0]), np.array([5.0, 0.0, 2.0])
    heading = np.array([NORTH, WEST, NORTH])
    owner, px, py = lanes.predict(x, y, vx, vy, heading, times)
    by_owner = {i: [(list(px[k]), list(py[k])) for k in np.flatnonzero(owner == i)] for i in range(3)}
    # a along both: at 5, 10, 20 m on -> (0, -5), (0, 0), then (0, 10) straight or (-10, 0) left
    assert sorted(by_owner[0]) == sorted([([0.0, 0.0, 0.0], [-5.0, 0.0, 10.0]), ([0.0, 0.0, -10.0], [-5.0, 0.0, 0.0])])
    # b along the left route only (the straight one's second leg points north), past its end at (-30, 0) straight on
    assert by_owner[1] == [([-15.0, -20.0, -30.0], [0.0, 0.0, 0.0])]
    assert by_owner[2] == [([10.0, 10.0, 10.0], [-18.0, -16.0, -12.0])]  # on no lane: its velocity
    owner, px, py = lanes.predict(x, y, vx, vy, heading, times, turns=np.array([1, -1, -1]))
    assert np.flatnonzero(owner == 0).size == 1 and list(py[owner == 0][0]) == [-5.0, 0.0, 10.0]  # straight on, as it signals
    # the closest over its routes: the ego parked at (-10, 0) is 0 m from a's left prediction at 4 s
    distance, when = LanePaths.closest(lanes.predict(x, y, vx, vy, heading, times), np.full(3, -10.0), np.zeros(3), 3)
    assert distance[0] == pytest.approx(0.0) and when[0] == 2
    assert distance[1] == pytest.approx(5.0) and when[1] == 0
    assert distance[2] == pytest.approx(math.hypot(20.0, 12.0)) and when[2] == 2


def test_sumo_observes_the_route_approach_as_the_graph_builds_it():
    """On the bundled net every HV in view lies on some route's lane, and the route prediction
    differs from the velocity one on HVs turning in the junction."""
    import dataclasses

    from cgrl_sumo.mdp.env import make_env
    from cgrl_sumo.mdp.graph import LanePaths

    env = make_env(backend="sumo", scenario="left", graph__approach=True, graph__approach_prediction="route")
    try:
        road, graph = Road.of(env.scenario), env.scenario.graph
        assert isinstance(road.lanes, LanePaths) and len(road.lanes.paths) == 12
        velocity = dataclasses.replace(graph, approach_prediction="velocity")
        differ = seen = 0
        for seed in range(8):
            env.reset(seed=seed)
            for _ in range(8):
                obs, _, terminated, truncated, _ = env.step(0)
                state = env.backend.vehicles()
                np.testing.assert_array_equal(obs["features"], build_graph(state, graph, env.scenario.env, road).features)
                other = build_graph(state, velocity, env.scenario.env, road._replace(lanes=None)).features
                n = int((obs["features"][:, 0] > 0.5).sum())
                if n > 1:
                    located = road.lanes.locate(state.x[1:], state.y[1:], state.heading[1:])
                    assert set(np.concatenate([index for _, index, _ in located])) == set(range(len(state.ids) - 1))
                    seen += n - 1
                    differ += int((np.abs(obs["features"][1:n, -2:] - other[1:n, -2:]) > 1e-6).any(axis=1).sum())
                if terminated or truncated:
                    break
        assert seen > 20 and differ > 0
    finally:
        env.close()


@pytest.mark.unit
def test_approach_prediction_is_validated():
    from cgrl_sumo.config import EgoConfig
    from cgrl_sumo.errors import ConfigError

    with pytest.raises(ConfigError, match="approach_prediction"):
        GraphConfig(approach=True, approach_prediction="oracle")
    state = Vehicles.from_rows(["ego", "hv"], [(2, -10, 5, NORTH), (20, 5, 8, WEST)])
    with pytest.raises(ValueError, match="route"):  # a road without the routes' paths
        build_graph(state, GraphConfig(approach=True, approach_prediction="route"), ENV, Road(PATH, ego=EgoConfig()))
