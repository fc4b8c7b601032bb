"""The highway-env backend: same MDP, same frame, parity with SUMO on an empty junction."""

import json
import math
import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cgrl_sumo
from cgrl_sumo.mdp.policies import make_policy
from cgrl_sumo.mdp.rollout import run_episodes, summarize


def test_check_env_passes_with_warnings_as_errors(make):
    """gymnasium's checker reports most of its findings as warnings: each one fails here."""
    env = make(backend="highway", scenario="left", seed=0, hv_count=6, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)  # its render check builds a second env from a registry spec
        assert env.render().shape == (480, 480, 3)


def test_observation_spaces_identical(make):
    sumo, highway = make(backend="sumo"), make(backend="highway")
    assert sumo.observation_space == highway.observation_space
    assert sumo.action_space == highway.action_space


@pytest.mark.parametrize("task", ["left", "straight", "right"])
def test_same_ego_state_same_feature_row(make, task):
    """On an empty junction both backends place and move the ego identically: on the south
    arm driving north (cos_h ~ 0, sin_h ~ 1), at the same position and velocity."""
    rows = {}
    for backend in ("sumo", "highway"):
        env = make(backend=backend, scenario=task, hv_count=0)
        obs, _ = env.reset(seed=0)
        first = obs["features"][0].copy()
        obs, *_ = env.step(2)  # decelerate
        rows[backend] = (first, obs["features"][0].copy())
        env.close()
    for k in range(2):
        s, h = rows["sumo"][k], rows["highway"][k]
        assert s[0] == h[0] == 1
        assert s[5] == pytest.approx(0, abs=1e-3) and s[6] == pytest.approx(1, abs=1e-3)
        assert h[5] == pytest.approx(0, abs=1e-3) and h[6] == pytest.approx(1, abs=1e-3)
        assert s[1] > 0 and h[1] > 0 and s[2] < 0 and h[2] < 0  # east lane of the south arm
        assert s[4] > 0 and h[4] > 0  # moving north
        np.testing.assert_allclose(s[:7], h[:7], atol=0.006)  # 0.6 m, 0.12 m/s
        np.testing.assert_allclose(s[7:], h[7:], atol=0.012)  # map features: 0.6 m at their 50 m scale


@pytest.mark.parametrize("task", ["left", "right"])
def test_parity_on_an_empty_intersection(make, task):
    """Crossing time and mean speed agree within 10% for each scripted policy."""
    for name in ("constant", "accelerate", "decelerate"):
        summaries = {}
        for backend in ("sumo", "highway"):
            env = make(backend=backend, scenario=task, hv_count=0)
            summaries[backend] = summarize(run_episodes(env, make_policy(name), [0, 1]))
            env.close()
        s, h = summaries["sumo"], summaries["highway"]
        assert h["avg_speed"] == pytest.approx(s["avg_speed"], rel=0.10), name
        if math.isnan(s["crossing_time"]):
            assert math.isnan(h["crossing_time"]), name  # neither crosses when it brakes to a stop
        else:
            assert h["crossing_time"] == pytest.approx(s["crossing_time"], rel=0.10), name
        assert s["arrival_pct"] == h["arrival_pct"] and s["collision_pct"] == h["collision_pct"] == 0


@pytest.mark.slow
def test_traffic_and_collisions_on_highway(make):
    env = make(backend="highway", scenario="left", traffic__demand="keep")  # the saturated stress setting
    summary = summarize(run_episodes(env, make_policy("accelerate"), list(range(8))))
    assert summary["collision_pct"] > 0
    obs, _ = env.reset(seed=3)
    assert obs["features"][:, 0].sum() >= 8


def test_unknown_edges_rejected_for_highway(tmp_path):
    from cgrl_sumo.errors import InputError
    from cgrl_sumo.sim.scenario import load_scenario

    scenario = load_scenario("left")
    from dataclasses import replace

    bad = replace(scenario, ego=replace(scenario.ego, origin="AJ"))
    with pytest.raises(InputError, match="highway backend"):
        cgrl_sumo.sim.backends.make_backend("highway", bad)


def test_cli_compare_json(cli):
    done = cli("compare", "--scenario", "right", "--policy", "accelerate", "--episodes", "2", "--hv-count", "0", "--json", check=True)
    result = json.loads(done.stdout)
    for backend in ("sumo", "highway"):
        assert set(result[backend]) >= {"collision_pct", "arrival_pct", "avg_reward", "avg_speed", "avg_length", "episodes",
                                         "steps_per_s", "crossing_time"}
    assert result["speed_ratio"] > 0
    assert "Traceback" not in done.stderr


def test_cli_compare_table(cli):
    out = cli("compare", "--policy", "decelerate", "--episodes", "1", "--hv-count", "0", check=True).stdout
    assert "sumo" in out and "highway" in out and "crossing time" in out


@pytest.mark.slow
def test_train_on_highway_every_model_and_cross_evaluate(tmp_path, cli):
    from cgrl_sumo.learn.presets import MODELS

    out = tmp_path / "runs"
    for model in MODELS:
        cli("train", "--backend", "highway", "--model", model, "--episodes", "1", "--scenario", "right", "--hv-count", "4",
            "--out", str(out), "--no-progress", "--set", "learner.learning_starts=2", "--set", "learner.batch_size=2", check=True)
        assert (out / f"highway__right__{model}__s0" / "checkpoint.pt").is_file()
    # a SUMO-trained policy evaluated on highway-env (and the reverse)
    cli("train", "--model", "cgrl", "--episodes", "2", "--scenario", "right", "--out", str(out), "--no-progress",
        "--set", "learner.learning_starts=2", "--set", "learner.batch_size=2", check=True)
    report = json.loads(cli("evaluate", str(out / "sumo__right__cgrl__s0"), "--backend", "highway", "--episodes", "2",
                            "--json", "--no-progress", check=True).stdout)
    assert report["backend"] == "highway" and report["trained_on"] == "sumo"
    report = json.loads(cli("evaluate", str(out / "highway__right__cgrl__s0"), "--backend", "sumo", "--episodes", "2",
                            "--json", "--no-progress", check=True).stdout)
    assert report["backend"] == "sumo" and report["trained_on"] == "highway"


def test_unhonoured_fields_are_said_once(tmp_path, caplog):
    import shutil

    from cgrl_sumo import log
    from cgrl_sumo.sim.scenario import NETWORK_DIR, SCENARIO_DIR

    shutil.copy(NETWORK_DIR / "intersection.net.xml", tmp_path / "copy.net.xml")
    text = (SCENARIO_DIR / "right.xml").read_text().replace("../networks/intersection.net.xml", "copy.net.xml")
    (tmp_path / "mine.xml").write_text(text.replace('speed_dev="0.0"', 'speed_dev="0.2"'))
    log.said.difference_update({m for m in log.said if m.startswith("highway backend:")})
    with caplog.at_level("WARNING", logger="cgrl_sumo"):
        for _ in range(2):
            cgrl_sumo.make_env(backend="highway", scenario=str(tmp_path / "mine.xml")).close()
    messages = [record.getMessage() for record in caplog.records]
    assert sum("copy.net.xml is not read" in m for m in messages) == 1
    assert sum("speed_dev is ignored" in m for m in messages) == 1


def _episodes(env, n: int = 6) -> list:
    """Every vehicle's position at every decision of n random-action episodes, with the
    MDP's observation, reward and flags."""
    rng = np.random.default_rng(0)
    out = []
    for seed in range(n):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(int(rng.integers(3)))
            out.append((np.array([v.position for v in env.backend.env.road.vehicles]).tolist(),
                        obs["features"].tolist(), obs["adjacency"].tolist(), reward, terminated, truncated,
                        info["crashed"], info["arrived"]))
            done = terminated or truncated
    return out


def test_the_fast_closest_lane_is_highway_envs_own(make, monkeypatch):
    """ClosestLane (the backend's replacement of RoadNetwork.get_closest_lane_index) gives
    bitwise highway-env's distances on random points, and the same episodes: each vehicle's
    position at every decision equal with and without it."""
    from highway_env.road.road import RoadNetwork

    from cgrl_sumo.sim.backends import highway

    env = make(backend="highway", scenario="left")
    fast = _episodes(env)
    network = env.backend.env.road.network
    assert isinstance(network, highway.ClosestLaneNetwork)
    closest = highway.ClosestLane(network)
    lanes = [lane for targets in network.graph.values() for parallel in targets.values() for lane in parallel]
    rng = np.random.default_rng(1)
    for _ in range(3000):
        point, heading = rng.uniform(-45.0, 45.0, 2), float(rng.uniform(-7.0, 7.0))
        np.testing.assert_array_equal(closest.distances(point, heading),
                                      [lane.distance_with_heading(point, heading) for lane in lanes])
        np.testing.assert_array_equal(closest.distances(point), [lane.distance(point) for lane in lanes])
        assert network.get_closest_lane_index(point, heading) == RoadNetwork.get_closest_lane_index(network, point, heading)
    monkeypatch.setattr(highway.ClosestLaneNetwork, "index_lanes", lambda net: None)  # highway-env's own search answers
    slow = _episodes(make(backend="highway", scenario="left"))
    assert len(fast) > 30 and fast == slow


def test_skipping_highway_envs_own_observation_changes_no_episode(make, monkeypatch):
    """A reset no longer builds highway-env's Kinematics table (nothing reads it): the same
    episodes, observations and rewards as with highway-env's own observation type."""
    from highway_env.envs.common.observation import KinematicObservation

    from cgrl_sumo.sim.backends import highway

    env = make(backend="highway", scenario="straight")
    assert isinstance(env.backend.env.observation_type, highway._NoObservation)
    fast = _episodes(env)
    monkeypatch.delattr(highway._ScenarioIntersection, "define_spaces")
    slow_env = make(backend="highway", scenario="straight")
    assert isinstance(slow_env.backend.env.observation_type, KinematicObservation)
    slow = _episodes(slow_env)
    assert len(fast) > 30 and sum(step[6] for step in fast) > 0 and fast == slow


def test_predicting_each_trajectory_once_changes_no_episode(make, monkeypatch):
    """The regulation's trajectory predictions, kept per vehicle state (_PredictOnce), are
    highway-env's own: the same episodes, observations and rewards as predicting them anew
    for every pair; and the kept ones are used (fewer predictions)."""
    from highway_env.vehicle.controller import ControlledVehicle

    from cgrl_sumo.sim.backends import highway

    calls = {"n": 0}
    original = ControlledVehicle.predict_trajectory_constant_speed

    def counted(self, times):
        calls["n"] += 1
        return original(self, times)

    monkeypatch.setattr(ControlledVehicle, "predict_trajectory_constant_speed", counted)
    kept = _episodes(make(backend="highway", scenario="left"), 4)
    kept_calls, calls["n"] = calls["n"], 0
    monkeypatch.setattr(highway._PredictOnce, "predict_trajectory_constant_speed",
                        lambda self, times: ControlledVehicle.predict_trajectory_constant_speed(self, times))
    anew = _episodes(make(backend="highway", scenario="left"), 4)
    assert len(kept) > 20 and kept == anew
    assert 0 < kept_calls < calls["n"] / 2


def test_a_copy_of_the_env_plays_on_as_the_episode_does(make):
    """``docs/studies/hindsight/hindsight.py`` searches highway-env episodes from deep copies of the env:
    the same sequences, results and replay counts as replaying each from the reset, on an
    episode whose search backtracks (held-out episode 1 of left runs out of a 12-play budget)
    and on one found at once."""
    import importlib.util
    from pathlib import Path

    from cgrl_sumo.mdp.rollout import eval_episode_seed

    spec = importlib.util.spec_from_file_location("hindsight", Path(__file__).parents[2] / "docs" / "studies" / "hindsight" / "hindsight.py")
    hindsight = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hindsight)
    env = make(backend="highway", scenario="left")
    outcomes = {}
    for player in (hindsight.FromReset, hindsight.FromCopies):
        for i in (0, 1):
            seed = eval_episode_seed(0, i)
            for name, (result, used, kind) in (("search", hindsight.search(env, seed, 12, player)),
                                               ("receding", hindsight.receding(env, seed, 2, 12, player))):
                outcomes.setdefault((i, name), []).append((result.crashed, result.mean_speed, result.length, used, kind))
    for key, (from_reset, from_copies) in outcomes.items():
        assert from_reset == from_copies, key
    assert outcomes[(1, "search")][0][3:] == (12, "budget")  # the search backtracked through all 12 plays
    assert outcomes[(0, "search")][0][0] is False
