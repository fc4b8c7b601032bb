"""Training runs: folder contents, exact resume, and bad input (exit 2, nothing lost)."""

import csv
import gc
import json

import pytest
import torch

from cgrl_sumo.config import CausalConfig, LearnerConfig
from cgrl_sumo.learn.presets import MODELS
from cgrl_sumo.learn.runs import load_checkpoint, make_train_config, read_run_config
from cgrl_sumo.learn.train import Trainer


def make(tmp_path, episodes, model="gcn-d3qn", **run):
    config = make_train_config(model, {"episodes": episodes, "out": str(tmp_path), "checkpoint_every": 2, "scenario": "right"} | run,
                               {"learner.learning_starts": 8, "learner.batch_size": 8, "learner.target_update": 5})
    return config


def test_resume_matches_an_uninterrupted_run(tmp_path):
    straight = Trainer.create(make(tmp_path / "a", 4), progress=False)
    straight.run()
    first = Trainer.create(make(tmp_path / "b", 2), progress=False)
    first.run()
    resumed = Trainer.resume(first.run_dir, episodes=4, progress=False)
    assert resumed.episode == 2
    resumed.run()
    a, b = straight.learner, resumed.learner
    assert (a.env_steps, a.updates, a.buffer.size) == (b.env_steps, b.updates, b.buffer.size)
    assert a.rng.random() == b.rng.random()  # the next epsilon-greedy draw
    for p, q in zip(a.q_online.parameters(), b.q_online.parameters()):
        assert torch.allclose(p, q, atol=1e-6)
    rows = lambda t: list(csv.DictReader(open(t.run_dir / "episodes.csv")))
    ra, rb = rows(straight), rows(resumed)
    assert [r["episode"] for r in rb] == ["0", "1", "2", "3"]
    assert [r["return"] for r in ra] == [r["return"] for r in rb]


def test_a_config_written_before_the_mask_option_reads_as_the_paper_mask(tmp_path, cli):
    trainer = Trainer.create(make_train_config(
        "cgrl", {"episodes": 2, "out": str(tmp_path), "scenario": "right"},
        {"learner.learning_starts": 8, "learner.batch_size": 8, "causal.mask": "paper", "causal.lambda_info": 1.0}), progress=False)
    trainer.run()
    path = trainer.run_dir / "config.json"
    saved = json.loads(path.read_text())
    del saved["train"]["causal"]["mask"], saved["train"]["causal"]["lambda_info"]
    for field in ("n_step", "gradient_steps", "collision_penalty"):
        del saved["train"]["learner"][field]
    del saved["train"]["model"]["readout"]
    path.write_text(json.dumps(saved))
    config, _ = read_run_config(trainer.run_dir)
    assert (config.causal.mask, config.causal.lambda_info) == ("paper", 1.0)
    assert (config.learner.n_step, config.learner.collision_penalty, config.model.readout) == (1, 0.0, "mean")
    assert CausalConfig().mask == "gate"  # today's default differs: the saved run keeps its own
    assert (LearnerConfig().n_step, LearnerConfig().collision_penalty) == (3, -13.0)
    done = cli("evaluate", str(trainer.run_dir), "--episodes", "2", "--json")
    assert done.returncode == 0, done.stderr  # its checkpoint (no gate weights) loads
    checkpoint = trainer.run_dir / "checkpoint.pt"
    state = torch.load(checkpoint, weights_only=False)
    del state["learner"]["buffer"]["discount"]  # a replay buffer saved before n-step
    torch.save(state, checkpoint)
    done = cli("train", "--resume", str(trainer.run_dir), "--episodes", "3", "--no-progress")
    assert done.returncode == 0, done.stderr
    assert len(list(csv.DictReader(open(trainer.run_dir / "episodes.csv")))) == 3


def test_run_folder_is_self_describing(tmp_path):
    trainer = Trainer.create(make(tmp_path, 2, model="cgrl", seed=3), progress=False)
    trainer.run()
    assert trainer.run_dir.name == "sumo__right__cgrl__s3"
    saved = json.loads((trainer.run_dir / "config.json").read_text())
    assert saved["train"]["run"]["seed"] == 3 and saved["train"]["model"]["causal"] is True
    assert saved["scenario"]["traffic"]["hv_count"] == 15 and "torch" in saved["versions"]
    header = next(csv.reader(open(trainer.run_dir / "episodes.csv")))
    for column in ("episode", "return", "length", "crashed", "arrived", "mean_speed", "mean_loss", "mean_td_loss", "epsilon", "steps",
                   "wall_time", "mi", "cmi", "sparsity", "vgae", "spread"):
        assert column in header
    state = load_checkpoint(trainer.run_dir / "checkpoint.pt")  # data only: torch's weights_only unpickler
    assert state["episode"] == 2 and state["learner"]["buffer"]["size"] == trainer.learner.env_steps
    assert saved["compute"]["path"] in ("fused", "pure") and saved["compute"]["cpu"]  # how the run computed


def test_a_checkpoint_that_would_run_code_is_refused_and_runs_nothing(tmp_path, cli):
    """A shared run folder's checkpoint.pt whose pickle calls os.system: refused in one line,
    exit 2, and the command in it never runs."""
    trainer = Trainer.create(make(tmp_path, 1), progress=False)
    trainer.run()
    marker = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            import os

            return os.system, (f"touch {marker}",)

    torch.save({"learner": Payload(), "episode": 1}, trainer.run_dir / "checkpoint.pt")
    for args in (("evaluate", str(trainer.run_dir), "--episodes", "1"), ("train", "--resume", str(trainer.run_dir))):
        done = cli(*args)
        assert done.returncode == 2 and "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert "checkpoint.pt: checkpoint: holds something other than arrays and numbers" in done.stderr
    assert not marker.exists()


def test_a_loaded_policy_runs_on_the_runs_torch_threads(tmp_path):
    """evaluate, inspect --relevance and render play a loaded policy: on the run's thread
    count (small forwards run 40-70x slower on 2 threads here), not torch's default."""
    from cgrl_sumo.learn.evaluate import load_policy

    trainer = Trainer.create(make(tmp_path, 2), progress=False)
    trainer.run()
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        loaded = load_policy(trainer.run_dir)
        assert loaded.config.run.torch_threads == 1 and torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_training_and_evaluation_leave_the_collector_as_they_found_it(tmp_path):
    """The loops freeze the set-up's objects out of the cyclic collector (gc.freeze) and
    unfreeze them after, so a process that trains and evaluates many runs (a test run, a
    notebook) can collect them again: nothing stays frozen, not even after an error."""
    from cgrl_sumo.learn.evaluate import evaluate
    from cgrl_sumo.mdp.rollout import frozen_setup

    assert gc.get_freeze_count() == 0
    trainer = Trainer.create(make(tmp_path, 2), progress=False)
    trainer.run()
    assert gc.get_freeze_count() == 0
    evaluate(trainer.run_dir, episodes=2, progress=False)
    assert gc.get_freeze_count() == 0
    with pytest.raises(RuntimeError), frozen_setup():
        assert gc.get_freeze_count() > 0
        raise RuntimeError("inside the loop")
    assert gc.get_freeze_count() == 0
    gc.freeze()  # a caller's own freeze outlives a loop inside it
    try:
        outer = gc.get_freeze_count()
        with frozen_setup():
            pass
        assert gc.get_freeze_count() >= outer > 0
    finally:
        gc.unfreeze()


def test_resume_of_a_log_with_fewer_or_other_columns(tmp_path, cli):
    trainer = Trainer.create(make(tmp_path, 2, model="cgrl"), progress=False)
    trainer.run()
    log = trainer.run_dir / "episodes.csv"
    rows = list(csv.reader(open(log)))
    assert rows[0][-2:] == ["spread", "collided_with"]
    with open(log, "w", newline="") as f:  # the log of a version before the "spread" and "collided_with" columns
        csv.writer(f).writerows([row[:-2] for row in rows])
    resumed = Trainer.resume(trainer.run_dir, episodes=3, progress=False)
    resumed.run()
    again = list(csv.DictReader(open(log)))
    assert [r["episode"] for r in again] == ["0", "1", "2"] and again[0]["spread"] == "" and again[2]["spread"] != ""
    assert again[0]["collided_with"] == "" and again[2]["collided_with"] in ("", "car")
    foreign = [["episode", "score"]] + [[r["episode"], "1"] for r in again]
    with open(log, "w", newline="") as f:
        csv.writer(f).writerows(foreign)
    done = cli("train", "--resume", str(trainer.run_dir), "--episodes", "4", "--no-progress")
    assert done.returncode == 2 and "episodes.csv: columns" in done.stderr and "Traceback" not in done.stderr
    assert list(csv.reader(open(log))) == foreign  # nothing rewritten


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
def test_cli_train_and_evaluate_every_model(tmp_path, cli, model):
    out = tmp_path / "runs"
    cli("train", "--model", model, "--episodes", "3", "--scenario", "right", "--out", str(out), "--no-progress",
        "--set", "learner.learning_starts=5", "--set", "learner.batch_size=8", check=True)
    run_dir = out / f"sumo__right__{model}__s0"
    assert (run_dir / "checkpoint.pt").is_file()
    report = json.loads(cli("evaluate", str(run_dir), "--episodes", "3", "--json", "--no-progress", check=True).stdout)
    assert set(report) >= {"collision_pct", "arrival_pct", "avg_reward", "avg_speed", "episodes", "model", "scenario", "backend"}
    assert report["model"] == model and report["episodes"] == 3 and 0 <= report["collision_pct"] <= 100
    assert (run_dir / "evaluation" / "sumo__seed0__n3.json").is_file()


@pytest.mark.slow
def test_cli_plot(tmp_path, cli):
    out = tmp_path / "runs"
    cli("train", "--model", "gcn-dqn", "--episodes", "3", "--out", str(out), "--no-progress", "--set", "learner.learning_starts=1",
        "--set", "learner.batch_size=2", check=True)
    run_dir = out / "sumo__left__gcn-dqn__s0"
    cli("plot", str(run_dir), check=True)
    png = (run_dir / "curves.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


@pytest.mark.slow
def test_bad_input_exits_2_and_loses_nothing(tmp_path, cli):
    out = tmp_path / "runs"
    done = cli("train", "--model", "gcn-dqm", "--out", str(out))
    assert done.returncode == 2 and "gcn-dqm" in done.stderr and "Traceback" not in done.stderr and not out.exists()
    done = cli("train", "--set", "learner.gamma=2", "--out", str(out))
    assert done.returncode == 2 and "learner.gamma" in done.stderr and "Traceback" not in done.stderr
    cli("train", "--model", "gcn-dqn", "--episodes", "2", "--out", str(out), "--no-progress", check=True)
    run_dir = out / "sumo__left__gcn-dqn__s0"
    before = {p.name: p.read_bytes() for p in run_dir.iterdir() if p.is_file()}
    done = cli("train", "--model", "gcn-dqn", "--episodes", "2", "--out", str(out))
    assert done.returncode == 2 and "exists" in done.stderr
    assert {p.name: p.read_bytes() for p in run_dir.iterdir() if p.is_file()} == before
    (run_dir / "checkpoint.pt").write_bytes(b"not a checkpoint")
    for args in (("evaluate", str(run_dir), "--episodes", "1"), ("train", "--resume", str(run_dir))):
        done = cli(*args)
        assert done.returncode == 2 and "checkpoint.pt" in done.stderr and "Traceback" not in done.stderr
        assert done.stderr.strip().count("\n") == 0
    assert (run_dir / "checkpoint.pt").read_bytes() == b"not a checkpoint"
    done = cli("evaluate", str(tmp_path / "nowhere"))
    assert done.returncode == 2 and "config.json" in done.stderr


@pytest.mark.slow
def test_ctrl_c_saves_a_checkpoint_and_resume_finishes(tmp_path, interruptible):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "runs"
    process = subprocess.Popen(
        [sys.executable, "-m", "cgrl_sumo.cli", "train", "--model", "gcn-dqn", "--episodes", "100000", "--out", str(out),
         "--checkpoint-every", "100000", "--no-progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=interruptible,
    )
    log = out / "sumo__left__gcn-dqn__s0" / "episodes.csv"
    deadline = time.time() + 120
    while time.time() < deadline and (not log.is_file() or len(log.read_text().splitlines()) < 4):
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 0, stderr
    assert "interrupted" in stdout and "Traceback" not in stderr
    state = torch.load(log.parent / "checkpoint.pt", weights_only=False)
    done = state["episode"]
    assert done >= 3
    resumed = Trainer.resume(log.parent, episodes=done + 2, progress=False)
    assert resumed.episode == done
    resumed.run()
    episodes = [int(r["episode"]) for r in csv.DictReader(open(log))]
    assert episodes == list(range(done + 2))


@pytest.mark.slow
def test_train_ends_with_metrics_and_next_commands(tmp_path, cli):
    out = tmp_path / "runs"
    done = cli("train", "--model", "gcn-dqn", "--episodes", "4", "--scenario", "right", "--out", str(out), "--no-progress",
               "--set", "learner.learning_starts=5", "--set", "learner.batch_size=4", check=True)
    run_dir = out / "sumo__right__gcn-dqn__s0"
    log = list(csv.DictReader(open(run_dir / "episodes.csv")))
    crashes = 100 * sum(int(r["crashed"]) for r in log) / len(log)
    assert f"last 4 training episodes: C.R. {crashes:.1f} %" in done.stdout
    assert f"cgrl-sumo evaluate {run_dir} --episodes 2000" in done.stdout and f"cgrl-sumo plot {run_dir}" in done.stdout


@pytest.mark.slow
def test_table2_preset_is_one_flag_away_and_recorded(tmp_path, cli):
    out = tmp_path / "runs"
    cli("train", "--model", "gcn-dqn", "--preset", "table2", "--episodes", "1", "--scenario", "right", "--out", str(out),
        "--no-progress", "--set", "traffic.hv_count=0", check=True)
    saved = json.loads((out / "sumo__right__gcn-dqn-table2__s0" / "config.json").read_text())
    learner = saved["train"]["learner"]
    assert saved["train"]["run"]["preset"] == "table2"
    assert (learner["lr"], learner["epsilon"], learner["epsilon_start"], learner["target_update"]) == (1e-4, 0.1, 0.1, 5000)
    assert saved["scenario_overrides"] == {"traffic__hv_count": "0"} and saved["scenario"]["traffic"]["hv_count"] == 0


@pytest.mark.slow
def test_kill_9_during_a_checkpoint_write_keeps_the_previous_one(tmp_path, cli):
    """SIGKILL while checkpoint.pt is being written: the previous checkpoint loads, and the
    resumed run logs every episode exactly once."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from cgrl_sumo.learn.runs import load_checkpoint

    out = tmp_path / "runs"
    run_dir = out / "sumo__right__gcn-dqn__s0"
    args = ["train", "--model", "gcn-dqn", "--episodes", "40", "--scenario", "right", "--out", str(out), "--no-progress",
            "--checkpoint-every", "1", "--set", "learner.learning_starts=5", "--set", "learner.batch_size=8",
            "--set", "model.hidden=512", "--set", "model.fc_hidden=1024"]  # tens of MB: a write takes a while
    train = subprocess.Popen([sys.executable, "-m", "cgrl_sumo.cli", *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    partial = run_dir / "checkpoint.pt.tmp"
    deadline = time.time() + 300
    while time.time() < deadline and train.poll() is None:
        if partial.exists() and (run_dir / "checkpoint.pt").exists():
            os.kill(train.pid, signal.SIGKILL)
            break
        time.sleep(0.001)
    train.wait(timeout=60)
    assert train.returncode == -signal.SIGKILL, "the run ended before a checkpoint write was caught"
    state = load_checkpoint(run_dir / "checkpoint.pt")  # the previous checkpoint, whole
    assert 1 <= state["episode"] < 40
    cli("train", "--resume", str(run_dir), "--no-progress", check=True)
    episodes = [int(r["episode"]) for r in csv.DictReader(open(run_dir / "episodes.csv"))]
    assert episodes == list(range(40))


def test_truncation_is_not_stored_as_termination(tmp_path):
    """Episodes cut by the duration bootstrap (terminated 0 in the buffer); arrivals do not."""
    config = make(tmp_path, 3)
    trainer = Trainer.create(config, {"traffic__hv_count": 0, "env__duration": 2.0}, progress=False)
    trainer.run()  # 2 s is too short to reach the exit: every episode is truncated
    buffer = trainer.learner.buffer
    assert buffer.size == 6 and buffer.terminated[: buffer.size].sum() == 0
    full = Trainer.create(make(tmp_path / "long", 3), {"traffic__hv_count": 0}, progress=False)
    full.run()  # 13 s on the empty junction: an episode ends by arrival (terminated) or by time (not)
    buffer, start, n = full.learner.buffer, 0, full.config.learner.n_step
    for row in csv.DictReader(open(full.run_dir / "episodes.csv")):
        end = start + int(row["length"])
        last = min(n, end - start)  # the n-step windows that reach the episode's end do not bootstrap on arrival
        assert list(buffer.terminated[start:end]) == [0.0] * (end - start - last) + [float(row["arrived"] == "1")] * last
        start = end
    assert start == buffer.size


def test_the_collision_penalty_enters_the_replay_not_the_log(tmp_path):
    """1-step, so each decision is one buffer row: per episode the stored rewards sum to the
    logged return (the scenario's reward) plus the penalty once if the episode collided."""
    config = make_train_config("gcn-d3qn", {"episodes": 12, "out": str(tmp_path), "scenario": "left"},
                               {"learner.n_step": 1, "learner.collision_penalty": -18, "learner.learning_starts": 10**6})
    trainer = Trainer.create(config, {"traffic__demand": "keep"}, progress=False)  # saturated: collisions are common
    trainer.run()
    rows, buffer, start = list(csv.DictReader(open(trainer.run_dir / "episodes.csv"))), trainer.learner.buffer, 0
    for row in rows:
        end = start + int(row["length"])
        expected = float(row["return"]) - 18.0 * int(row["crashed"])
        assert buffer.rewards[start:end].sum() == pytest.approx(expected, abs=1e-3)
        start = end
    assert start == buffer.size and any(row["crashed"] == "1" for row in rows)  # the penalty was exercised


def test_checkpoints_name_no_module_of_the_package(tmp_path):
    """A checkpoint pickles tensors, arrays and plain values only, never a cgrl_sumo class, so
    moving modules (the layered layout) cannot break the checkpoints written before it; the
    run folder's config.json names presets and fields, not modules. Resume reads both."""
    import zipfile

    run_dir = Trainer.create(make(tmp_path, 2, model="cgrl"), progress=False).run()
    with zipfile.ZipFile(run_dir / "checkpoint.pt") as archive:
        pickled = b"".join(archive.read(name) for name in archive.namelist() if name.endswith(".pkl"))
    assert pickled and b"cgrl_sumo" not in pickled
    assert "cgrl_sumo." not in (run_dir / "config.json").read_text()  # the versions key is "cgrl_sumo", no module path
    assert Trainer.resume(run_dir, episodes=3, progress=False).run() == run_dir


def test_a_run_keeps_its_observation_when_the_bundled_scenario_changes(tmp_path, cli):
    """Runs written before the bundled tasks observed in the ego frame with map features
    (config.json's scenario.graph without those fields) evaluate and resume on the paper's 7
    columns they trained on, not on today's XML."""
    config = make_train_config("gcn-dqn", {"episodes": 2, "out": str(tmp_path), "scenario": "right"},
                               {"learner.learning_starts": 4, "learner.batch_size": 4})
    trainer = Trainer.create(config, {"graph__frame": "absolute", "graph__map_features": "false", "graph__accelerations": "false"}, progress=False)
    trainer.run()
    path = trainer.run_dir / "config.json"
    saved = json.loads(path.read_text())
    saved["scenario_overrides"] = {}  # as written then: the bundled XML had no such fields
    for field in ("frame", "map_features", "conflict_scale", "intentions", "conflict_radius", "accelerations", "accel_scale"):
        del saved["scenario"]["graph"][field]
    path.write_text(json.dumps(saved))
    from cgrl_sumo.learn.runs import run_scenario
    from cgrl_sumo.mdp.graph import feature_names
    from cgrl_sumo.sim.scenario import load_scenario

    assert len(feature_names(load_scenario("right").graph)) == 11  # today's bundled observation
    assert len(feature_names(run_scenario(saved).graph)) == 7  # the run's own
    done = cli("evaluate", str(trainer.run_dir), "--episodes", "2", "--json")
    assert done.returncode == 0, done.stderr
    done = cli("train", "--resume", str(trainer.run_dir), "--episodes", "3", "--no-progress")
    assert done.returncode == 0, done.stderr


def test_a_learner_does_not_import_torch_dynamo():
    """Building a learner and running its updates keeps torch._dynamo (1.8 s of import here,
    which torch.optim.Optimizer's constructor pulls in) out of the process."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from cgrl_sumo.config import CausalConfig, LearnerConfig, ModelConfig\n"
        "from cgrl_sumo.learn.learner import DQNLearner\n"
        "learner = DQNLearner(ModelConfig(), LearnerConfig(learning_starts=0, batch_size=4), CausalConfig(), 3)\n"
        "rng = np.random.default_rng(0)\n"
        "obs = lambda: {'features': rng.normal(size=(3, 7)).astype(np.float32), 'adjacency': np.eye(3, dtype=np.float32)}\n"
        "for k in range(8):\n"
        "    learner.observe(obs(), k % 3, 1.0, obs(), False, False)\n"
        "assert learner.updates > 0\n"
        "print('torch._dynamo' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
