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
    assert result["rounds"] == 3  # the env and raw passes alternate, medians reported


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


@pytest.mark.slow
def test_a_run_made_from_its_own_experiment_file_repeats_to_the_bit(tmp_path, cli):
    """Every run writes its resolved configuration as RUN/config.toml; train --config reads it
    back to the same run: the same episodes.csv to the digit."""
    import csv

    experiment = tmp_path / "exp.toml"
    experiment.write_text('[run]\nmodel = "gcn-dqn"\nscenario = "right"\nepisodes = 3\nseed = 2\n\n'
                          "[learner]\nlearning_starts = 8\nbatch_size = 8\n\n[traffic]\nmain_rate = 0.12\n")
    cli("train", "--config", str(experiment), "--out", str(tmp_path / "a"), "--no-progress", check=True)
    (first,) = (tmp_path / "a").iterdir()
    cli("train", "--config", str(first / "config.toml"), "--out", str(tmp_path / "b"), "--no-progress", check=True)
    (second,) = (tmp_path / "b").iterdir()
    assert first.name == second.name == "sumo__right__gcn-dqn__s2"
    logs = [[{k: v for k, v in row.items() if k != "wall_time"} for row in csv.DictReader((run / "episodes.csv").open())]
            for run in (first, second)]
    assert logs[0] == logs[1] and len(logs[0]) == 3
    saved = json.loads((second / "config.json").read_text())
    assert saved["train"]["learner"]["batch_size"] == 8 and saved["scenario_overrides"] == {"traffic__main_rate": "0.12"}


def test_a_bad_experiment_file_is_one_line_and_writes_nothing(tmp_path, cli):
    bad = tmp_path / "bad.toml"
    bad.write_text('# an experiment\n\n[learner]\nlr = "fast"\n')
    for command in (("train", "--out", str(tmp_path / "runs")), ("sweep", "--out", str(tmp_path / "sweep"))):
        done = cli(*command, "--config", str(bad))
        assert done.returncode == 2 and done.stderr.strip() == f"cgrl-sumo: error: {bad}: line 4: learner.lr: cannot read 'fast' as float"
    assert not (tmp_path / "runs").exists() and not (tmp_path / "sweep").exists()
    wrong = tmp_path / "wrong.toml"
    wrong.write_text("[sweep]\nmodels = [\"cgrl\"]\nseeds = [0, 1]\nepisodez = 5\n")
    done = cli("sweep", "--config", str(wrong), "--out", str(tmp_path / "sweep"))
    assert done.returncode == 2 and "line 4: sweep.episodez: unknown field" in done.stderr


@pytest.mark.unit
def test_the_example_experiment_files_read():
    from pathlib import Path

    from cgrl_sumo.config import SCENARIO_SECTIONS, CausalConfig, LearnerConfig, ModelConfig, RunConfig, read_experiment
    from cgrl_sumo.experiments.sweep import SweepSpec

    examples = Path(__file__).resolve().parents[1] / "examples"
    assert read_experiment(examples / "main-job.toml", {"run": RunConfig, "learner": LearnerConfig} | SCENARIO_SECTIONS)["run"]["model"] == "cgrl"
    grid = read_experiment(examples / "table3.toml", {"sweep": SweepSpec, "model": ModelConfig, "causal": CausalConfig})["sweep"]
    assert len(grid["models"]) * len(grid["tasks"]) * len(grid["seeds"]) == 63
