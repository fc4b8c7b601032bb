"""The metrics every table prints (rollout.summarize) on hand-made episodes, and evaluate()
on a real run folder: held-out seeds, the JSON it writes, NaN as null."""

import json
import math

import numpy as np
import pytest

from cgrl_sumo.errors import InputError
from cgrl_sumo.mdp.rollout import EVAL_SEED_BASE, EpisodeResult, eval_episode_seed, summarize, train_episode_seed


def _episode(crashed=False, arrived=False, ret=1.0, length=5, speed=8.0, crossing=math.nan, wall=0.5):
    return EpisodeResult(seed=0, episode_return=ret, length=length, crashed=crashed, arrived=arrived, mean_speed=speed,
                         crossing_time=crossing, wall_time=wall)


@pytest.mark.unit
def test_summarize_known_answers():
    results = [_episode(crashed=True, ret=-2.0, length=3, speed=6.0), _episode(arrived=True, ret=4.0, length=7, crossing=6.5),
               _episode(arrived=True, ret=4.0, length=7, crossing=7.5), _episode(ret=2.0, length=3)]
    s = summarize(results)
    assert s["episodes"] == 4 and s["collision_pct"] == 25.0 and s["arrival_pct"] == 50.0
    assert s["avg_reward"] == 2.0 and s["avg_length"] == 5.0 and s["avg_speed"] == 7.5
    assert s["crossing_time"] == 7.0  # over the episodes that crossed only
    crashed = np.array([1.0, 0, 0, 0])
    assert s["collision_pct_ci95"] == pytest.approx(100 * 1.96 * crashed.std(ddof=1) / 2)  # normal approximation
    assert s["steps_per_s"] == pytest.approx(20 / 2.0)


@pytest.mark.unit
def test_summarize_degenerate_cases():
    one = summarize([_episode()])
    assert math.isnan(one["collision_pct_ci95"]) and math.isnan(one["crossing_time"])  # one episode, none crossed
    assert summarize([_episode(wall=0.0)])["steps_per_s"] != summarize([_episode(wall=0.0)])["steps_per_s"]  # NaN, not inf


@pytest.mark.unit
def test_training_and_evaluation_seeds_are_disjoint():
    assert train_episode_seed(499, 999_999) < EVAL_SEED_BASE <= eval_episode_seed(0, 0)
    assert eval_episode_seed(1, 0) == EVAL_SEED_BASE + 1_000_000


def test_evaluate_writes_its_report(tmp_path):
    from cgrl_sumo.learn.evaluate import evaluate
    from cgrl_sumo.learn.runs import make_train_config
    from cgrl_sumo.learn.train import Trainer

    config = make_train_config("gcn-dqn", {"scenario": "right", "episodes": 2, "out": str(tmp_path)},
                               {"learner.learning_starts": 2, "learner.batch_size": 2})
    run_dir = Trainer.create(config, progress=False).run()
    report = evaluate(run_dir, episodes=3, seed=1, progress=False)
    assert report["episodes"] == 3 and report["eval_seed"] == 1 and report["trained_episodes"] == 2
    assert 0.0 <= report["collision_pct"] <= 100.0 and report["model"] == "gcn-dqn"
    saved = json.loads((run_dir / "evaluation" / "sumo__seed1__n3.json").read_text())
    assert saved["collision_pct"] == report["collision_pct"]
    assert all(not (isinstance(v, float) and math.isnan(v)) for v in saved.values())  # NaN written as null
    split = evaluate(run_dir, episodes=3, seed=1, progress=False, workers=2)  # two processes, one SUMO each
    for key in ("collision_pct", "arrival_pct", "avg_reward", "avg_speed", "avg_length", "crossing_time"):
        assert split[key] == report[key] or (math.isnan(split[key]) and math.isnan(report[key])), key
    with pytest.raises(InputError, match="--workers"):
        evaluate(run_dir, episodes=3, workers=0, progress=False)


def test_evaluate_on_other_traffic_records_it_and_refuses_a_misfit(tmp_path, cli):
    """evaluate --scenario/--set: another task and demand, named in the report and its file;
    the run's own overrides (its graph options) carry over; an unknown field or a scenario
    whose observation does not fit the network is one line, exit 2, nothing written."""
    from cgrl_sumo.learn.evaluate import evaluate
    from cgrl_sumo.learn.runs import make_train_config
    from cgrl_sumo.learn.train import Trainer

    config = make_train_config("gcn-dqn", {"scenario": "left", "episodes": 2, "out": str(tmp_path)},
                               {"learner.learning_starts": 2, "learner.batch_size": 2})
    run_dir = Trainer.create(config, {"graph__frame": "ego"}, progress=False).run()
    own = evaluate(run_dir, episodes=4, progress=False)
    busy = evaluate(run_dir, episodes=4, progress=False, scenario="straight", overrides={"traffic__main_rate": "0.4"})
    assert busy["scenario"] == "straight" and busy["trained_scenario"] == "left" and busy["overrides"] == {"traffic.main_rate": "0.4"}
    files = sorted(p.name for p in (run_dir / "evaluation").iterdir())
    assert files == ["sumo__seed0__n4.json", "sumo__seed0__n4__straight__traffic.main_rate=0.4.json"]
    assert json.loads((run_dir / "evaluation" / files[0]).read_text())["collision_pct"] == own["collision_pct"]  # not overwritten
    from cgrl_sumo.learn.evaluate import evaluation_scenario
    from cgrl_sumo.learn.runs import read_run_config

    _, saved = read_run_config(run_dir)
    assert evaluation_scenario(saved, "straight").graph.frame == "ego"  # the run's graph options carry over
    assert evaluation_scenario(saved, None, {"traffic__main_rate": "0.4"}).traffic.main_rate == 0.4

    before = sorted((run_dir / "evaluation").iterdir())
    for setting, message in (("traffic.bogus=1", "traffic.bogus: unknown field"),
                             ("graph.intentions=true", "<graph> features"),
                             ("graph.rows=10", "<graph> rows: 10 rows")):
        done = cli("evaluate", str(run_dir), "--episodes", "2", "--no-progress", "--set", setting)
        assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
    assert sorted((run_dir / "evaluation").iterdir()) == before


@pytest.mark.slow
def test_snapshots_feed_budget_curves(tmp_path, cli):
    """run.snapshots keeps the online weights after those episodes; evaluate(snapshot=K) acts
    with them (not the final ones); `cgrl-sumo budget` evaluates each once and reuses it."""
    import torch

    from cgrl_sumo.learn.evaluate import evaluate, load_policy
    from cgrl_sumo.learn.runs import make_train_config, snapshot_path
    from cgrl_sumo.learn.train import Trainer

    config = make_train_config("gcn-dqn", {"scenario": "right", "episodes": 6, "out": str(tmp_path), "snapshots": (2, 4)},
                               {"learner.learning_starts": 2, "learner.batch_size": 2})
    run_dir = Trainer.create(config, progress=False).run()
    assert sorted(p.name for p in (run_dir / "snapshots").iterdir()) == ["episode-000002.pt", "episode-000004.pt"]
    early, final = load_policy(run_dir, 2), load_policy(run_dir)
    assert early.episode == 2 and final.episode == 6
    weight = lambda policy: next(iter(policy.q.state_dict().values()))
    assert not torch.equal(weight(early), weight(final))  # trained on between the two
    saved = torch.load(snapshot_path(run_dir, 2), weights_only=False)["learner"]["q_online"]
    assert all(torch.equal(saved[k], v) for k, v in early.q.state_dict().items())
    report = evaluate(run_dir, episodes=2, progress=False, snapshot=2)
    assert report["trained_episodes"] == 2 and report["saved_to"].endswith("sumo__seed0__n2__ep2.json")

    out = tmp_path / "figures" / "budget.png"
    done = cli("budget", str(run_dir), "--episodes", "2", "--out", str(out))
    assert done.returncode == 0, done.stderr
    table = out.with_suffix(".md").read_text()
    assert [line.split(" | ")[2] for line in table.splitlines() if line.startswith("| gcn-dqn")] == ["2", "4", "6"]
    assert "after 4 episodes" in done.stderr and "after 2 episodes" not in done.stderr  # ep2 was evaluated above
    again = cli("budget", str(run_dir), "--episodes", "2", "--out", str(out))
    assert again.returncode == 0 and "held-out episodes" not in again.stderr
    bad = cli("budget", str(tmp_path / "figures"), "--out", str(tmp_path / "b.png"))
    assert bad.returncode == 2 and "neither a run" in bad.stderr and not (tmp_path / "b.png").exists()
    other = Trainer.create(make_train_config("gcn-double-dqn", {"scenario": "straight", "episodes": 2, "out": str(tmp_path)},
                                             {"learner.learning_starts": 2, "learner.batch_size": 2}), progress=False).run()
    for flag, name, left in (("--tasks", "right", "| gcn-dqn | right"), ("--models", "gcn-double-dqn", "| gcn-double-dqn | straight")):
        kept = cli("budget", str(run_dir), str(other), "--episodes", "2", flag, name, "--out", str(tmp_path / "k.png"))
        assert kept.returncode == 0 and (tmp_path / "k.png").is_file(), kept.stderr
        rows = [line for line in (tmp_path / "k.md").read_text().splitlines() if line.startswith("| gcn")]
        assert rows and all(line.startswith(left) for line in rows), rows  # the other run's rows are left out
    for flag, name in (("--tasks", "left"), ("--models", "cgrl")):
        none = cli("budget", str(run_dir), "--episodes", "2", flag, name, "--out", str(tmp_path / "n.png"))
        assert none.returncode == 2 and f"{flag}: no run of '{name}'" in none.stderr and "Traceback" not in none.stderr
        assert len(none.stderr.strip().splitlines()) == 1 and not (tmp_path / "n.png").exists()


def test_budget_curves_keep_a_learner_with_demonstrations_apart_from_the_plain_one(tmp_path, cli):
    from cgrl_sumo.learn.runs import make_train_config
    from cgrl_sumo.learn.train import Trainer

    small = {"learner.learning_starts": 2, "learner.batch_size": 2}
    runs = [Trainer.create(make_train_config("gcn-dqn", {"scenario": "right", "episodes": 2, "out": str(tmp_path / name)},
                                             small | extra), progress=False).run()
            for name, extra in (("plain", {}), ("demos", {"learner.demo_episodes": 2, "learner.demo_pretrain": 2}))]
    done = cli("budget", *map(str, runs), "--episodes", "2", "--out", str(tmp_path / "b.png"), "--csv", str(tmp_path / "b.csv"))
    assert done.returncode == 0, done.stderr
    labels = [line.split(" | ")[0] for line in (tmp_path / "b.md").read_text().splitlines() if line.startswith("| gcn")]
    assert sorted(labels) == ["| gcn-dqn", "| gcn-dqn + 2 demonstrations"]
    again = cli("budget", "--results-from", str(tmp_path / "b.csv"), "--out", str(tmp_path / "again.png"))  # no run read
    assert again.returncode == 0 and (tmp_path / "again.md").read_text() == (tmp_path / "b.md").read_text()
    (tmp_path / "bad.csv").write_text("run,model\nx,y\n")
    bad = cli("budget", "--results-from", str(tmp_path / "bad.csv"), "--out", str(tmp_path / "bad.png"))
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "bad.csv" in bad.stderr and not (tmp_path / "bad.png").exists()
