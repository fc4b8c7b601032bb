"""The benchmarks run and account for their time (their figures are measured, never asserted)."""

import csv

import pytest

from cgrl_sumo.experiments.bench import CELL_PARTS, bench_cell, format_cell, format_soak, soak
from cgrl_sumo.learn.runs import make_train_config
from cgrl_sumo.learn.train import Trainer
from cgrl_sumo.mdp.rollout import LoopTimer

SETTINGS = {"learner.learning_starts": 8, "learner.batch_size": 8, "learner.n_step": 1}  # 1-step: the replay holds every step at once


def test_bench_cell_splits_a_cells_time():
    result = bench_cell(model="gcn-dqn", scenario="right", episodes=4, eval_episodes=3, settings=SETTINGS, env_steps=40)
    seconds, counts = result["seconds"], result["counts"]
    assert tuple(seconds) == CELL_PARTS
    # the rests are wall times minus the timed parts: a part charged twice would make one negative
    assert seconds["train_other"] >= 0 and seconds["eval_other"] >= 0 and seconds["startup"] > 0, seconds
    # every decision of training made one update once the replay held learning_starts transitions
    assert counts["updates"] == counts["decisions"] - SETTINGS["learner.learning_starts"] + 1, counts
    assert counts["eval_decisions"] >= 3
    assert result["total_s"] == pytest.approx(sum(seconds.values()))
    assert result["ms_per_update"] == pytest.approx(1e3 * seconds["learn"] / counts["updates"])
    assert result["train_over_env"] == pytest.approx(result["train_decisions_per_s"] / result["env_steps_per_s"])
    text = format_cell(result, 40)
    assert f"replay and updates ({counts['updates']})" in text and f"env steps ({counts['decisions']})" in text


def test_a_timed_run_is_the_same_run(tmp_path):
    """The loop's timer only reads the clock: the timed run's episodes equal an untimed one's."""
    logs = []
    for name, timer in (("plain", None), ("timed", LoopTimer())):
        config = make_train_config("gcn-dqn", {"scenario": "right", "episodes": 4, "seed": 0, "out": str(tmp_path / name)}, SETTINGS)
        trainer = Trainer.create(config, progress=False)
        trainer.timer = timer
        with (trainer.run() / "episodes.csv").open() as f:
            logs.append([{k: v for k, v in row.items() if k != "wall_time"} for row in csv.DictReader(f)])
        if timer is not None:
            assert timer.calls["act"] == timer.calls["env_step"] == timer.calls["learn"] == sum(int(r["length"]) for r in logs[-1])
    assert logs[0] == logs[1]


def test_soak_counts_resets_memory_and_files():
    result = soak(scenario="right", resets=6, every=3)
    assert [k for k, _ in result["rss_mb"]] == [0, 3, 6]
    assert result["temp_folder_removed"] and result["open_files_after"] == result["open_files_before"]
    assert "6 resets" in format_soak(result)


def test_bench_env_splits_a_decisions_time():
    from cgrl_sumo.experiments.bench import ENV_PARTS, env_split, format_env_split

    result = env_split(scenario="left", steps=60)
    parts = result["parts_us"]
    assert tuple(parts) == ENV_PARTS and result["decisions"] >= 60 and result["episodes"] >= 1
    # the parts are the timed calls and the wall time's rest: a part charged twice would make the rest negative
    assert all(value > 0 for value in parts.values()), parts
    assert result["us_per_decision"] == pytest.approx(sum(parts.values()))
    assert 0 < result["graph_us"] < parts["observation"]
    assert f"the graph {result['graph_us']:.1f}" in format_env_split(result)
