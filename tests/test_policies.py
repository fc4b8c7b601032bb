"""Scripted policies and the reference drivers, on the real SUMO backend."""

import json

import numpy as np
import pytest

from cgrl_sumo.errors import InputError
from cgrl_sumo.mdp.policies import GapAcceptance, make_policy
from cgrl_sumo.mdp.rollout import eval_episode_seed, run_episodes, summarize
from cgrl_sumo.sim.scenario import load_scenario

SEEDS = [eval_episode_seed(0, i) for i in range(60)]


def test_gap_acceptance_reads_only_the_observation():
    """Built from the scenario's map; deciding needs nothing but the observation dict."""
    scenario = load_scenario("left").with_overrides(graph__frame="absolute", graph__map_features=False,
                                                    graph__accelerations=False)  # the paper's 7 columns
    gap = GapAcceptance(scenario)
    features = np.zeros((15, 7), dtype=np.float32)
    features[0] = [1, 0.02, -0.3, 0, 0.45, 0, 1]  # ego on the south arm, 9 m/s north
    obs = {"features": features, "adjacency": np.zeros((15, 15), dtype=np.float32)}
    assert gap(obs, None) == 1  # nobody around: go
    features[1] = [1, -0.25, -0.02, 0.4, 0, 1, 0]  # an HV 25 m west on the main road, 8 m/s east
    assert gap(obs, None) in (0, 2)  # it reaches the junction with the ego: hold or brake
    features[1] = [1, 0.02, -0.2, 0, 0, 0, 1]  # an HV stopped ahead on the ego's lane
    assert gap(obs, None) == 2


def test_gap_rule_predicting_along_the_lanes_decides_from_the_observation(make):
    """prediction="route": the same observation in, another prediction of the HVs: on the
    task's observations it decides differently from the constant-velocity rule at times; with
    the turn indicators observed it predicts each HV along its turn's route only."""
    scenario = load_scenario("left")
    env = make(scenario=scenario)
    velocity, route = GapAcceptance(scenario, 4.0, 3.0), GapAcceptance(scenario, 4.0, 3.0, prediction="route")
    observations = []
    for seed in SEEDS[:20]:
        obs, _ = env.reset(seed=seed)
        for _ in range(6):
            observations.append(obs)
            obs, _, terminated, truncated, _ = env.step(int(route(obs, None)))
            if terminated or truncated:
                break
    decisions = np.array([(velocity(obs, None), route(obs, None)) for obs in observations])
    assert set(decisions[:, 1]) <= {0, 1, 2} and (decisions[:, 0] != decisions[:, 1]).any()
    signalled = scenario.with_overrides(graph__intentions=True)
    rule = GapAcceptance(signalled, 4.0, 3.0, prediction="route")
    features = np.zeros((15, 14), dtype=np.float32)  # the 14 columns: the turns at 10-12, after the map features
    features[:2, 0] = 1
    features[1, 5:7] = [0, -1]  # the HV heads south, on the north arm 20 m before the junction centre
    x, y, vx, vy = np.array([0.0, -2.0]), np.array([-20.0, 20.0]), np.array([0.0, 0.0]), np.array([9.0, -8.0])
    unknown = rule._route_prediction(features, x, y, vx, vy)
    assert list(unknown[0]) == [0, 0, 0]  # its turn unknown: along each of the arm's three routes
    features[1, 10:13] = [0, 1, 0]  # it signals straight on
    owner, px, py = rule._route_prediction(features, x, y, vx, vy)
    assert list(owner) == [0] and np.allclose(px, -2.0) and py[0, -1] == pytest.approx(20.0 - 8.0 * 4.0)
    with pytest.raises(InputError, match="prediction"):
        GapAcceptance(scenario, prediction="oracle")


def test_gap_collides_far_less_than_constant_on_the_same_episodes(make):
    scenario = load_scenario("left")
    env = make(scenario=scenario)
    constant = summarize(run_episodes(env, make_policy("constant"), SEEDS))
    gap = summarize(run_episodes(env, make_policy("gap", scenario), SEEDS))
    assert constant["collision_pct"] >= 10  # the calibrated task: ignoring traffic is dangerous
    assert gap["collision_pct"] <= constant["collision_pct"] / 2
    assert gap["arrival_pct"] >= 40


def test_sumo_driver_moves_the_ego_by_right_of_way(make):
    env = make(scenario="left", ego_driver="sumo")
    result = summarize(run_episodes(env, make_policy("sumo"), SEEDS[:40]))
    assert result["collision_pct"] <= 2.5  # 0.1 % over 2000 episodes (docs/studies/calibration)
    assert result["arrival_pct"] >= 50
    # the actions are ignored: "decelerate" does not stop SUMO's driver on an empty junction
    env.close()
    empty = make(scenario="left", ego_driver="sumo", hv_count=0)
    ran = run_episodes(empty, make_policy("decelerate"), SEEDS[:3])
    assert all(r.arrived and not r.crashed for r in ran)


def test_unknown_policy_and_sumo_on_highway_are_input_errors():
    with pytest.raises(InputError, match="unknown policy"):
        make_policy("brave")
    with pytest.raises(InputError, match="backend sumo only"):
        make_policy("sumo", backend="highway")


def test_cli_reference_policies(cli):
    done = cli("simulate", "--policy", "sumo", "--backend", "highway", "--episodes", "2")
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "sumo only" in done.stderr
    result = json.loads(cli("simulate", "--policy", "gap", "--episodes", "3", "--heldout", "--json", check=True).stdout)
    assert result["policy"] == "gap" and result["episodes"] == 3 and 0 <= result["collision_pct"] <= 100
