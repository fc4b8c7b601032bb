"""Learning from demonstrations (learner.demo_*): the reserved replay slots, the batch's
share of demonstrations, DQfD's large-margin loss, and a training run that plays them first."""

import csv
import json

import numpy as np
import pytest
import torch

from cgrl_sumo.config import CausalConfig, LearnerConfig, ModelConfig
from cgrl_sumo.errors import ConfigError
from cgrl_sumo.learn.learner import DQNLearner
from cgrl_sumo.learn.replay import ReplayBuffer

N = 15


def _graph(rng, n=3):
    features = np.zeros((N, 7), dtype=np.float32)
    features[:n] = rng.uniform(-1, 1, (n, 7))
    features[:n, 0] = 1
    return {"features": features, "adjacency": np.zeros((N, N), dtype=np.float32)}


def _add(buffer, rng, count, action=0):
    for _ in range(count):
        buffer.add(_graph(rng), action, 1.0, _graph(rng), False, 0.99)


@pytest.mark.unit
def test_reserved_demonstrations_outlive_the_agent_s_wrapping_transitions():
    rng = np.random.default_rng(0)
    buffer = ReplayBuffer(capacity=20, rows=N)
    _add(buffer, rng, 5, action=2)  # the demonstrations
    buffer.reserve()
    kept = buffer.features[:5].copy()
    _add(buffer, rng, 60, action=1)  # four times around the agent's 15 slots
    assert buffer.reserved == 5 and buffer.size == 20
    assert np.array_equal(buffer.features[:5], kept) and (buffer.actions[:5] == 2).all() and (buffer.actions[5:] == 1).all()
    state = buffer.state_dict()
    again = ReplayBuffer(capacity=20, rows=N)
    again.load_state_dict(state, gamma=0.99)
    assert again.reserved == 5 and again.position == buffer.position


@pytest.mark.unit
def test_a_batch_draws_its_share_of_demonstrations_and_only_them_before_the_agent_acts():
    rng = np.random.default_rng(1)
    buffer = ReplayBuffer(capacity=100, rows=N)
    _add(buffer, rng, 10, action=2)
    buffer.reserve()
    alone = buffer.sample_with_demos(16, rng, ratio=0.25)
    assert alone.demo.all() and (alone.actions == 2).all()
    _add(buffer, rng, 30, action=1)
    batch = buffer.sample_with_demos(16, rng, ratio=0.25)
    assert int(batch.demo.sum()) == 4 and (batch.actions[batch.demo] == 2).all() and (batch.actions[~batch.demo] == 1).all()


@pytest.mark.unit
def test_the_large_margin_loss_is_dqfd_s_on_the_demonstration_rows():
    """J_E = mean over demonstration rows of max_a [Q(s, a) + l(a_E, a)] - Q(s, a_E), with
    l = margin off the demonstrated action: computed by hand on the online network's Q."""
    rng = np.random.default_rng(2)
    config = LearnerConfig(batch_size=8, demo_episodes=1, demo_margin=0.8, demo_pretrain=0)
    learner = DQNLearner(ModelConfig(encoder="gcn"), config, CausalConfig(), N)
    for k in range(6):
        learner.observe_demo(_graph(rng), k % 3, 1.0, _graph(rng), False, False)
    learner.observe_demo(_graph(rng), 1, 1.0, _graph(rng), True, False)
    learner.pretrain_on_demos()
    batch = learner._sample()
    assert batch.demo.all()
    with torch.no_grad():
        q = learner.q_online(batch.features, batch.adjacency, sample=True)
    margin = torch.full_like(q, 0.8)
    margin[torch.arange(q.shape[0]), batch.actions] = 0.0
    expected = ((q + margin).max(1).values - q[torch.arange(q.shape[0]), batch.actions]).mean().item()
    stats = learner.update(batch)
    assert stats.causal["demo"] == pytest.approx(expected, rel=1e-6)
    assert expected > 0  # an untrained network does not rank the demonstrated actions first by 0.8


@pytest.mark.unit
@pytest.mark.parametrize("fields,word", [({"demo_policy": "teacher"}, "unknown demonstrator"),
                                         ({"demo_ratio": 1.0}, "demo_ratio"),
                                         ({"demo_gap_distance": 0.0}, "demo_gap_distance"),
                                         ({"demo_episodes": -1}, "demo_episodes")])
def test_bad_demonstration_settings_are_named(fields, word):
    with pytest.raises(ConfigError, match=word):
        LearnerConfig(**fields)


def test_a_run_plays_its_demonstrations_first_and_counts_them(cli, tmp_path):
    out = tmp_path / "runs"
    done = cli("train", "--model", "gcn-dqn", "--scenario", "right", "--episodes", "3", "--out", str(out), "--no-progress",
               "--set", "learner.demo_episodes=4", "--set", "learner.demo_pretrain=6", "--set", "learner.batch_size=8",
               "--set", "learner.learning_starts=0")
    assert done.returncode == 0, done.stderr
    assert "plus 4 demonstration episodes of gap" in done.stdout
    (run_dir,) = out.iterdir()
    record = json.loads((run_dir / "demonstrations.json").read_text())
    assert record["episodes"] == 4 and record["transitions"] > 4 and record["pretrain_updates"] == 6
    rows = list(csv.DictReader(open(run_dir / "episodes.csv")))
    assert len(rows) == 3 and "demo" in rows[0] and rows[-1]["demo"] != ""  # the margin loss ran in the agent's updates
    assert int(rows[0]["updates"]) > 6  # the pretraining updates, then the agent's own
    resumed = cli("train", "--resume", str(run_dir), "--episodes", "4", "--no-progress")
    assert resumed.returncode == 0, resumed.stderr
    assert "demonstrations:" not in resumed.stdout  # played once, kept in the checkpoint's buffer


@pytest.mark.unit
def test_sumo_s_driver_s_speed_change_reads_as_a_ladder_action():
    from cgrl_sumo.learn.train import ladder_action
    from cgrl_sumo.sim.control import ACCELERATE, CONSTANT, DECELERATE

    assert [ladder_action(9.0, 9.0), ladder_action(9.0, 6.4), ladder_action(4.5, 6.0), ladder_action(5.0, 5.4)] == [
        CONSTANT, DECELERATE, ACCELERATE, CONSTANT]


def test_sumo_s_driver_demonstrates_at_training_only(tmp_path, cli):
    """learner.demo_policy=sumo: SUMO's own driver plays the demonstration episodes (the
    ego's speed is SUMO's), each stored with the ladder action its speed change reads as; the
    agent then drives its own episodes. On the highway backend it is one line."""
    from cgrl_sumo.learn.runs import make_train_config
    from cgrl_sumo.learn.train import Trainer, ladder_action
    from cgrl_sumo.mdp.env import make_env
    from cgrl_sumo.mdp.policies import make_policy
    from cgrl_sumo.mdp.rollout import demo_episode_seed, episode_steps

    config = make_train_config("gcn-dqn", {"scenario": "left", "episodes": 2, "out": str(tmp_path)},
                               {"learner.demo_episodes": 3, "learner.demo_policy": "sumo", "learner.demo_pretrain": 2,
                                "learner.learning_starts": 0, "learner.batch_size": 4})
    trainer = Trainer.create(config, progress=False)
    run_dir = trainer.run()
    record = json.loads((run_dir / "demonstrations.json").read_text())
    assert record["policy"] == "sumo" and record["episodes"] == 3
    stored = trainer.learner.buffer.actions[: record["transitions"]].tolist()
    env = make_env(backend="sumo", scenario=trainer.scenario, ego_driver="sumo")  # the same three episodes, replayed
    labels = []
    for k in range(3):
        seed = demo_episode_seed(0, k)
        steps = episode_steps(env, make_policy("constant"), seed, np.random.default_rng(seed))
        labels += [ladder_action(step.obs_info["speed"], step.info["speed"]) for step in steps]
    env.close()
    assert stored == labels and len(set(labels)) > 1  # SUMO's driver brakes and speeds up, the labels say so
    rows = list(csv.DictReader(open(run_dir / "episodes.csv")))
    assert len(rows) == 2
    bad = cli("train", "--backend", "highway", "--episodes", "1", "--out", str(tmp_path / "hw"), "--no-progress",
              "--set", "learner.demo_episodes=2", "--set", "learner.demo_policy=sumo")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "sumo backend only" in bad.stderr
