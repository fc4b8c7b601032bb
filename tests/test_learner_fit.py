"""The learner can fit: the TD loss on a fixed batch falls (training, so slow; not a unit test)."""

import numpy as np
import pytest
from test_learner import N, graph

from cgrl_sumo.learn.learner import DQNLearner
from cgrl_sumo.learn.runs import make_train_config


@pytest.mark.slow
@pytest.mark.parametrize("name", ["gcn-dqn", "gcn-gat-d3qn", "cgrl"])
def test_fits_a_fixed_batch(name):
    """On a fixed small replay batch the TD loss falls at least 10x (target held fixed)."""
    config = make_train_config(name, {}, {"learner.lr": 3e-3, "learner.target_update": 10**6})
    learner = DQNLearner(config.model, config.learner, config.causal, N, seed=0)
    rng = np.random.default_rng(0)
    for k in range(32):
        learner.buffer.add(graph(3 + k % 10, rng), k % 3, float(rng.normal()), graph(5, rng), bool(k % 4 == 0), 0.95)
    batch = learner.buffer.batch(np.arange(32))
    first = learner.update(batch).td_loss
    for _ in range(300):
        last = learner.update(batch).td_loss
    assert last < first / 10, (first, last)
