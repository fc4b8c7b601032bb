"""The CLI run for real in subprocesses, with tiny budgets."""

import json


def test_help_for_every_command(cli):
    top = cli("--help", check=True).stdout
    for command in ("build-net", "simulate", "bench", "train", "evaluate", "plot", "inspect", "compare"):
        assert command in top
        assert "usage" in cli(command, "--help", check=True).stdout


def test_simulate_json(cli):
    done = cli("simulate", "--scenario", "right", "--policy", "accelerate", "--episodes", "3", "--hv-count", "0", "--json", check=True)
    result = json.loads(done.stdout)
    assert set(result) >= {"collision_pct", "arrival_pct", "avg_reward", "avg_speed", "avg_length", "episodes"}
    assert result["episodes"] == 3 and result["arrival_pct"] == 100.0 and result["collision_pct"] == 0.0


def test_simulate_table(cli):
    out = cli("simulate", "--policy", "random", "--episodes", "2", check=True).stdout
    assert "collision rate" in out and "mean return" in out


def test_bench_env_json(cli):
    result = json.loads(cli("bench", "env", "--steps", "50", "--json", check=True).stdout)
    assert result["decision_steps"] >= 50 and result["sim_steps_per_decision"] == 10
    assert result["env_steps_per_s"] > 0 and result["raw_sim_steps_per_s"] > 0


def test_bench_learner_json(cli):
    result = json.loads(cli("bench", "learner", "--models", "gcn-dqn", "cgrl", "--repeats", "2", "--batch-size", "8", "--json", check=True).stdout)
    assert set(result["update_ms"]) == {"gcn-dqn", "cgrl"} and all(v > 0 for v in result["update_ms"].values())
    assert set(result["pyg_update_ms"]) == {"gcn-dqn"}  # CGRL has no PyG twin
    assert result["torch_threads"] == 1 and result["batch_size"] == 8
