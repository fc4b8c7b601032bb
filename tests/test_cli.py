"""The CLI run for real in subprocesses, with tiny budgets."""

import json

import pytest

COMMANDS = ("build-net", "simulate", "render", "bench", "train", "evaluate", "plot", "inspect", "compare", "sweep")


@pytest.mark.unit
@pytest.mark.parametrize("command", COMMANDS)
def test_help_for_every_command(command, capsys):
    """In-process: the parser alone (the subprocess path is the one test below)."""
    from cgrl_sumo.cli import build_parser

    with pytest.raises(SystemExit) as done:
        build_parser().parse_args([command, "--help"])
    assert done.value.code == 0 and f"usage: cgrl-sumo {command}" in capsys.readouterr().out


def test_top_level_help_in_a_subprocess(cli):
    top = cli("--help", check=True).stdout
    assert all(command in top for command in COMMANDS)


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
    assert result["env_steps_per_s"] > 0 and result["raw_sim_steps_per_s"] > 0 and result["reset_ms"] > 0


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_bench_env_names_the_backend_it_stepped(cli):
    out = cli("bench", "env", "--backend", "highway", "--steps", "20", check=True).stdout
    assert "raw highway:" in out and "SUMO" not in out


@pytest.mark.slow
def test_bench_learner_json(cli):
    result = json.loads(cli("bench", "learner", "--models", "gcn-dqn", "cgrl", "--repeats", "2", "--batch-size", "8", "--json", check=True).stdout)
    assert set(result["update_ms"]) == {"gcn-dqn", "cgrl"} and all(v > 0 for v in result["update_ms"].values())
    assert set(result["pyg_update_ms"]) == {"gcn-dqn"}  # CGRL has no PyG twin
    assert result["torch_threads"] == 1 and result["batch_size"] == 8


@pytest.mark.slow
def test_demand_sweep_writes_rows_and_figure(cli, tmp_path):
    figure = tmp_path / "demand.png"
    done = cli("simulate", "--demand-sweep", "0.05", "0.2", "--policies", "constant", "gap", "--episodes", "3",
               "--tasks", "left", "right", "--figure", str(figure), "--calibrated", "0.1", "--json", check=True)
    rows = json.loads(done.stdout)
    assert [(r["task"], r["main_rate"], r["policy"]) for r in rows] == [
        (t, rate, p) for t in ("left", "right") for rate in (0.05, 0.2) for p in ("constant", "gap")]
    assert all(r["minor_rate"] == pytest.approx(r["main_rate"] / 2) for r in rows)  # the scenario's ratio
    assert figure.stat().st_size > 10_000


@pytest.mark.parametrize("args,words", [
    (["--set", "traffic.main_rate=-1"], ["traffic.main_rate", ">= 0"]),
    (["--set", "traffic.hv_count=-2"], ["hv_count", ">= 0"]),
    (["--set", "traffic.arm_rates=q_in=0.3"], ["arm_rates", "q_in"]),
    (["--set", "nosection"], ["--set", "SECTION.FIELD=VALUE"]),
    (["--demand-sweep", "0.1", "--policies", "sumo", "--backend", "highway"], ["sumo only"]),
])
def test_bad_demand_is_one_line_and_writes_nothing(cli, tmp_path, args, words):
    figure = tmp_path / "demand.png"
    extra = ["--demand-sweep", "0.1", "--figure", str(figure)] if "--demand-sweep" not in args else ["--figure", str(figure)]
    done = cli("simulate", "--episodes", "2", *args, *extra)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert all(w in done.stderr for w in words), done.stderr
    assert not figure.exists()
