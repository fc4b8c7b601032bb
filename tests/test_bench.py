"""The benchmarks run and account for their time (their figures are measured, never asserted)."""

import pytest

from cgrl_sumo.experiments.bench import bench_cell


def test_bench_cell_splits_a_cells_time():
    result = bench_cell(model="gcn-dqn", scenario="right", episodes=4, eval_episodes=3,
                        settings={"learner.learning_starts": 8, "learner.batch_size": 8}, env_steps=40)
    seconds, counts = result["seconds"], result["counts"]
    assert set(seconds) == {"startup", "env_step", "act", "update", "train_other", "eval_env_step", "eval_forward", "eval_other"}
    assert all(v >= 0 for v in seconds.values()), seconds
    assert counts["decisions"] >= 4 and counts["eval_decisions"] >= 3 and counts["updates"] > 0
    assert result["total_s"] == pytest.approx(sum(seconds.values()))
    assert seconds["eval_forward"] > 0 and seconds["update"] > 0
    assert result["env_steps_per_s"] > 0  # bench env in the same process, for the training rate's share of it
    assert result["train_over_env"] == pytest.approx(result["train_decisions_per_s"] / result["env_steps_per_s"])
    from cgrl_sumo.mdp.env import IntersectionEnv

    assert IntersectionEnv.step.__name__ == "step"  # the timers are gone afterwards
