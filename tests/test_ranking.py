"""rliable's statistics over seeds and tasks, on rows whose answer is known."""

import csv

import pytest

from cgrl_sumo.errors import InputError
from cgrl_sumo.experiments.ranking import improvement_estimates, iqm_estimates, ranking_markdown, score_matrices

pytestmark = pytest.mark.unit


def rows_of(scores: dict[str, dict[str, list[float]]], speeds: dict[str, float] | None = None) -> list[dict]:
    """model -> task -> C.R. per seed, as result rows (A.V. per model, constant)."""
    return [{"kind": "model", "model": model, "task": task, "seed": str(seed), "collision_pct": str(cr),
             "avg_speed": str((speeds or {}).get(model, 7.0))}
            for model, tasks in scores.items() for task, rates in tasks.items() for seed, cr in enumerate(rates)]


def test_the_iqm_is_the_mean_of_the_middle_half_of_every_run_pooled_over_tasks():
    rows = rows_of({"a": {"left": [1.0, 2.0, 3.0, 100.0], "right": [2.0, 3.0, 4.0, 0.0]}})
    scores, tasks = score_matrices(rows, "collision_pct")
    assert tasks == ["left", "right"] and scores["a"].shape == (4, 2)
    point, lower, upper = iqm_estimates(rows, "collision_pct", reps=200)["a"]
    # the 8 runs sorted: 0 1 2 2 3 3 4 100; the middle half 2 2 3 3
    assert point == pytest.approx(2.5) and lower <= point <= upper


def test_the_probability_of_improvement_counts_lower_collision_rates_as_better():
    rows = rows_of({"cgrl": {"left": [1.0, 2.0, 3.0], "right": [1.0, 1.5, 2.0]},
                    "worse": {"left": [5.0, 6.0, 7.0], "right": [3.0, 4.0, 5.0]},
                    "same": {"left": [1.0, 2.0, 3.0], "right": [1.0, 1.5, 2.0]}},
                   speeds={"cgrl": 7.0, "worse": 8.0, "same": 7.0})
    cr = improvement_estimates(rows, "cgrl", "collision_pct", reps=200)
    assert cr["worse"][0] == pytest.approx(1.0) and cr["same"][0] == pytest.approx(0.5)
    av = improvement_estimates(rows, "cgrl", "avg_speed", reps=200)
    assert av["worse"][0] == pytest.approx(0.0)  # the other is faster on every run: a higher A.V. is better
    text = ranking_markdown(rows, of="cgrl", reps=200)
    assert "| worse | 1.00 [1.00, 1.00] | 0.00 [0.00, 0.00] |" in text and "| cgrl | 3 x 2 |" in text


def test_models_need_two_seeds_on_every_task_and_an_absent_model_is_named():
    rows = rows_of({"a": {"left": [1.0, 2.0], "right": [1.0]}})
    with pytest.raises(InputError, match="2 seeds"):
        score_matrices(rows, "collision_pct")
    rows = rows_of({"a": {"left": [1.0, 2.0]}, "b": {"left": [2.0, 3.0]}})
    with pytest.raises(InputError, match="--of cgrl"):
        ranking_markdown(rows, of="cgrl", reps=50)
    assert "Probability" not in ranking_markdown(rows, of="cgrl", reps=50, strict=False)


def test_table3_holds_the_ranking_with_two_seeds_and_not_with_one():
    from cgrl_sumo.experiments.sweep import ResultRow, SweepSpec, table3_markdown

    def row(model, seed, cr):
        return ResultRow(kind="model", task="left", backend="sumo", collision_pct=cr, arrival_pct=80.0, avg_reward=7.0,
                         avg_speed=7.5, crossing_time=5.0, train_episodes=1000, eval_episodes=2000, wall_time=1.0, model=model, seed=seed)

    spec = SweepSpec(models=("gcn-dqn", "cgrl"), tasks=("left",))
    two = [row("gcn-dqn", s, cr) for s, cr in enumerate((20.0, 22.0))] + [row("cgrl", s, cr) for s, cr in enumerate((10.0, 11.0))]
    text = table3_markdown(two, spec)
    assert "Which model is better" in text and "| gcn-dqn | 1.00 [1.00, 1.00] |" in text
    assert "Which model is better" not in table3_markdown([r for r in two if r.seed == 0], spec)


@pytest.mark.parametrize("flag", ["--rank", "--profile"])
def test_cgrl_sumo_table_rank_and_profile(tmp_path, flag, capsys):
    from cgrl_sumo.cli import main

    rows = rows_of({"cgrl": {"left": [8.0, 9.0, 10.0]}, "gcn-dqn": {"left": [9.0, 12.0, 11.0]}})
    path = tmp_path / "results.csv"
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    figure = tmp_path / "profile.png"
    assert main(["table", str(path), flag] + ([str(figure)] if flag == "--profile" else [])) == 0
    out = capsys.readouterr().out
    if flag == "--rank":
        assert "IQM over seeds and tasks (left)" in out and "| gcn-dqn |" in out
    else:
        assert figure.stat().st_size > 10_000
    assert main(["table", str(path), "--rank", "--of", "gat-d3qn"]) == 2
    assert "--of gat-d3qn" in capsys.readouterr().err


def test_the_intervals_are_the_same_on_every_call_and_leave_numpy_s_generator_as_it_was():
    """rliable 1.2 resamples from numpy's global generator: the intervals are seeded through
    it, so a table is the same every time it is made, and the caller's global draws go on."""
    import numpy as np

    rows = rows_of({"cgrl": {"left": [1.0, 4.0, 2.0, 9.0, 3.0], "right": [2.0, 1.0, 5.0, 3.0, 8.0]},
                    "gcn-dqn": {"left": [3.0, 2.0, 7.0, 4.0, 1.0], "right": [4.0, 6.0, 2.0, 1.0, 3.0]}})
    np.random.seed(5)
    expected_next = np.random.random()
    np.random.seed(5)
    first = iqm_estimates(rows, "collision_pct", reps=300), improvement_estimates(rows, "cgrl", "collision_pct", reps=300)
    assert np.random.random() == expected_next
    np.random.seed(11)  # another global state: the same intervals
    second = iqm_estimates(rows, "collision_pct", reps=300), improvement_estimates(rows, "cgrl", "collision_pct", reps=300)
    assert first == second
