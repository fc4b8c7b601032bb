"""ms per learner update on one fixed buffer, for whichever cgrl_sumo is on PYTHONPATH, so two
builds can be timed in turn on the same data (issue 16's before/after pairs):

    PYTHONPATH=/path/to/old python benchmarks/learner_ab.py gcn-gat-d3qn cgrl
    PYTHONPATH=.            python benchmarks/learner_ab.py gcn-gat-d3qn cgrl
    PYTHONPATH=.            python benchmarks/learner_ab.py cgrl --set causal.mask=supervised

The buffer is 1000 transitions of random-policy episodes on the bundled left task (its own
rows and feature columns), recorded on the first call into --cache (default
/tmp/cgrl-sumo-learner-ab.pkl; record it with this build, since older ones lack
``bench.record_transitions``) and reused after, so both builds see the same graphs. Batch
64, 1 torch thread, --updates timed updates after 10 warm-up. ``--set SECTION.FIELD=VALUE``
(repeatable) sets a learner field for every model timed; the supervised mask's labels are
the buffer's zeros (what is timed is the same whatever their values).
"""

import argparse
import os
import pickle
import time

import torch


def recorded_transitions(cache: str) -> list:
    """The 1000 recorded left transitions, recorded into ``cache`` on the first call."""
    if not os.path.exists(cache):  # recorded by a build that has bench.record_transitions (this one), reused by any
        from cgrl_sumo.experiments.bench import record_transitions

        with open(cache, "wb") as f:
            pickle.dump(record_transitions("sumo", "left", 1000), f)
    with open(cache, "rb") as f:
        return pickle.load(f)


def filled_learner(name: str, transitions: list, settings: dict | None = None):
    """A fresh batch-64 learner of ``name`` (seed 0, ``settings`` over its preset) with
    ``transitions`` in its buffer."""
    from cgrl_sumo.learn.learner import DQNLearner
    from cgrl_sumo.learn.runs import make_train_config

    config = make_train_config(name, {}, {"learner.batch_size": 64} | (settings or {}))
    learner = DQNLearner(config.model, config.learner, config.causal, rows=transitions[0][0]["features"].shape[0],
                         seed=0, n_features=transitions[0][0]["features"].shape[1])
    for obs, action, reward, next_obs, terminated in transitions:
        learner.buffer.add(obs, action, reward, next_obs, terminated, 0.99)
    return learner


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+")
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--cache", default="/tmp/cgrl-sumo-learner-ab.pkl")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE")
    args = parser.parse_args()
    from cgrl_sumo.config import split_settings

    settings = split_settings(args.set, train=True)[0]  # the CLI's parser; scenario sections do not apply here
    torch.set_num_threads(1)
    transitions = recorded_transitions(args.cache)
    for name in args.models:
        learner = filled_learner(name, transitions, settings)
        for _ in range(10):
            learner.update(learner.buffer.sample(64, learner.rng))
        start = time.perf_counter()
        for _ in range(args.updates):
            learner.update(learner.buffer.sample(64, learner.rng))
        print(f"{name} {(time.perf_counter() - start) / args.updates * 1e3:.2f} ms per update", flush=True)


if __name__ == "__main__":
    main()
