"""The collision-rate constraint (learner.target_collision_pct): the replay's discounted
collisions, the multiplier's dual ascent, and the TD target's reward under it."""

import csv

import numpy as np
import pytest
import torch

from cgrl_sumo.config import CausalConfig, LearnerConfig, ModelConfig
from cgrl_sumo.errors import ConfigError
from cgrl_sumo.learn.learner import DQNLearner

N = 15


def _obs(rng):
    features = np.zeros((N, 7), dtype=np.float32)
    features[:2] = rng.uniform(-1, 1, (2, 7))
    features[:2, 0] = 1
    return {"features": features, "adjacency": np.zeros((N, N), dtype=np.float32)}


def _learner(**fields):
    config = LearnerConfig(target_collision_pct=8.0, learning_starts=10**6, **fields)
    return DQNLearner(ModelConfig(encoder="gcn"), config, CausalConfig(), N)


@pytest.mark.unit
def test_the_replay_keeps_each_transition_s_discounted_collisions_apart_from_its_reward():
    rng = np.random.default_rng(0)
    learner = _learner(n_step=3, gamma=0.9)
    for crashed in (False, False, True):
        learner.observe(_obs(rng), 0, 1.0, _obs(rng), crashed, False, crashed=crashed)
    buffer = learner.buffer
    assert buffer.size == 3
    assert buffer.rewards[0] == pytest.approx(1 + 0.9 + 0.81)  # no penalty inside the reward
    assert buffer.cost[:3] == pytest.approx([0.81, 0.9, 1.0])  # the collision, discounted to each transition


@pytest.mark.unit
def test_the_multiplier_rises_after_a_collision_falls_after_none_and_stays_non_negative():
    rng = np.random.default_rng(1)
    learner = _learner(lagrange_lr=2.0, collision_penalty=-1.0)
    assert learner.multiplier == 1.0  # it starts at the penalty's weight
    learner.observe(_obs(rng), 0, 1.0, _obs(rng), True, False, crashed=True)
    assert learner.multiplier == pytest.approx(1.0 + 2.0 * 0.92)
    learner.observe(_obs(rng), 0, 1.0, _obs(rng), False, False)  # mid-episode: no step
    assert learner.multiplier == pytest.approx(2.84)
    for _ in range(40):
        learner.observe(_obs(rng), 0, 1.0, _obs(rng), True, False, crashed=False)  # arrivals
    assert learner.multiplier == 0.0
    state = learner.state_dict()
    other = _learner(lagrange_lr=2.0, collision_penalty=-1.0)
    learner.observe(_obs(rng), 0, 1.0, _obs(rng), True, False, crashed=True)
    other.load_state_dict(state)
    assert other.multiplier == 0.0


@pytest.mark.unit
def test_a_batch_s_reward_is_the_stored_one_minus_the_multiplier_of_now_times_its_collisions():
    rng = np.random.default_rng(2)
    learner = _learner(n_step=1, batch_size=4)
    for k in range(6):
        learner.observe(_obs(rng), 0, 0.5, _obs(rng), k % 2 == 1, False, crashed=k % 2 == 1)
    learner.constraint.multiplier = 7.0
    batch = learner.constraint.weigh(learner._sample())  # what the update trains on
    stored = torch.tensor([0.5 - 7.0 * c for c in batch.cost.tolist()])
    assert torch.allclose(batch.rewards, stored) and bool((batch.cost > 0).any())


@pytest.mark.unit
@pytest.mark.parametrize("value", [100.0, -1.0, 150.0])
def test_a_target_outside_0_100_is_named(value):
    with pytest.raises(ConfigError, match="target_collision_pct"):
        LearnerConfig(target_collision_pct=value)


def test_a_constrained_run_logs_its_multiplier(cli, tmp_path):
    out = tmp_path / "runs"
    done = cli("train", "--model", "gcn-dqn", "--scenario", "left", "--episodes", "6", "--out", str(out), "--no-progress",
               "--set", "learner.target_collision_pct=8", "--set", "learner.lagrange_lr=0.5", "--set", "learner.lagrange_episodes=all")
    assert done.returncode == 0, done.stderr
    (run_dir,) = out.iterdir()
    rows = list(csv.DictReader(open(run_dir / "episodes.csv")))
    values = [float(r["multiplier"]) for r in rows]
    steps = [0.5 * (int(r["crashed"]) - 0.08) for r in rows]
    assert values == pytest.approx(list(13.0 + np.cumsum(steps)))  # from the default penalty's 13, never down to 0 here


@pytest.mark.unit
def test_by_default_the_dual_step_reads_only_episodes_without_an_exploratory_action():
    rng = np.random.default_rng(3)
    learner = _learner(lagrange_lr=1.0, collision_penalty=-1.0, epsilon_start=1.0, epsilon=1.0)
    learner.act(_obs(rng))  # epsilon 1: an exploratory action
    learner.observe(_obs(rng), 0, 1.0, _obs(rng), True, False, crashed=True)
    assert learner.multiplier == 1.0  # an exploring episode does not move it
    learner.observe(_obs(rng), 0, 1.0, _obs(rng), True, False, crashed=True)  # the next one took no exploratory action
    assert learner.multiplier == pytest.approx(1.92)
    every = _learner(lagrange_lr=1.0, collision_penalty=-1.0, epsilon_start=1.0, epsilon=1.0, lagrange_episodes="all")
    every.act(_obs(rng))
    every.observe(_obs(rng), 0, 1.0, _obs(rng), True, False, crashed=True)
    assert every.multiplier == pytest.approx(1.92)
    with pytest.raises(ConfigError, match="lagrange_episodes"):
        LearnerConfig(lagrange_episodes="some")
