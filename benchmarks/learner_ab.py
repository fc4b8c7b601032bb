"""ms per learner update on one fixed buffer, for whichever cgrl_sumo is on PYTHONPATH, so two
builds can be timed in turn on the same data (issue 16's before/after pairs):

    PYTHONPATH=/path/to/old python benchmarks/learner_ab.py gcn-gat-d3qn cgrl
    PYTHONPATH=.            python benchmarks/learner_ab.py gcn-gat-d3qn cgrl

The buffer is 1000 transitions of random-policy episodes on the bundled left task (its own
rows and feature columns), recorded on the first call into --cache (default
/tmp/cgrl-sumo-learner-ab.pkl) and reused after, so both builds see the same graphs. Batch
64, 1 torch thread, --updates timed updates after 10 warm-up.
"""

import argparse
import os
import pickle
import time

import numpy as np
import torch


def record(count: int) -> list[tuple]:
    from cgrl_sumo.mdp.env import make_env
    from cgrl_sumo.mdp.policies import make_policy
    from cgrl_sumo.mdp.rollout import train_episode_seed

    env = make_env(backend="sumo", scenario="left")
    policy, rng, out, episode = make_policy("random"), np.random.default_rng(0), [], 0
    while len(out) < count:
        obs, _ = env.reset(seed=train_episode_seed(0, episode))
        done = False
        while not done and len(out) < count:
            action = policy(obs, rng)
            next_obs, reward, terminated, truncated, _ = env.step(action)
            out.append((obs, action, reward, next_obs, terminated))
            obs, done = next_obs, terminated or truncated
        episode += 1
    env.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+")
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--cache", default="/tmp/cgrl-sumo-learner-ab.pkl")
    args = parser.parse_args()
    torch.set_num_threads(1)
    from cgrl_sumo.learn.learner import DQNLearner
    from cgrl_sumo.learn.runs import make_train_config

    if not os.path.exists(args.cache):
        with open(args.cache, "wb") as f:
            pickle.dump(record(1000), f)
    with open(args.cache, "rb") as f:
        transitions = pickle.load(f)
    for name in args.models:
        config = make_train_config(name, {}, {"learner.batch_size": 64})
        learner = DQNLearner(config.model, config.learner, config.causal, rows=transitions[0][0]["features"].shape[0],
                             seed=0, n_features=transitions[0][0]["features"].shape[1])
        for obs, action, reward, next_obs, terminated in transitions:
            learner.buffer.add(obs, action, reward, next_obs, terminated, 0.99)
        for _ in range(10):
            learner.update(learner.buffer.sample(64, learner.rng))
        start = time.perf_counter()
        for _ in range(args.updates):
            learner.update(learner.buffer.sample(64, learner.rng))
        print(f"{name} {(time.perf_counter() - start) / args.updates * 1e3:.2f} ms per update", flush=True)


if __name__ == "__main__":
    main()
