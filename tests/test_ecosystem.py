"""The env with the tools people already use: frames, RecordVideo, Stable-Baselines3,
TensorBoard, gymnasium's seeding contract; one writer per run folder; evaluation's weights."""

import os
import subprocess
import sys
import time
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import cgrl_sumo
from cgrl_sumo.learn.runs import make_train_config
from cgrl_sumo.learn.train import Trainer


@pytest.mark.parametrize("backend", ["sumo", "highway"])
def test_rgb_array_frames(make, backend):
    env = make(backend=backend, scenario="left", render_mode="rgb_array")
    assert env.metadata["render_modes"] == ["rgb_array", "human"] and env.metadata["render_fps"] > 0
    env.reset(seed=3)
    first = env.render()
    assert first.dtype == np.uint8 and first.shape == (480, 480, 3)
    env.step(0)
    second = env.render()
    assert second.shape == first.shape and not np.array_equal(first, second)  # the vehicles moved
    ego = (second[..., 0] > 200) & (second[..., 1] < 60) & (second[..., 2] < 60)  # the red ego box
    assert ego.sum() > 20


def test_no_render_mode_draws_nothing(make):
    env = make(scenario="left")
    env.reset(seed=0)
    assert env.render_mode is None and env.render() is None and env._renderer is None and not env._last


def test_unknown_render_mode_is_a_value_error():
    with pytest.raises(ValueError, match="allowed: None, 'rgb_array', 'human'"):
        cgrl_sumo.make_env(scenario="left", render_mode="ansi")


def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gymnasium.make(cgrl_sumo.ENV_ID, scenario="left", render_mode="rgb_array"), str(tmp_path),
                      episode_trigger=lambda episode: True, disable_logger=True)
    try:
        env.reset(seed=1)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(0)
            done = terminated or truncated
    finally:
        env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_stable_baselines3_make_vec_env_subprocess(tmp_path):
    """SB3's own make_vec_env with SubprocVecEnv (it passes render_mode="rgb_array"), and a
    few hundred DQN steps on it; in a subprocess, as SB3's workers are (one libsumo each)."""
    pytest.importorskip("stable_baselines3")
    code = """
import cgrl_sumo, numpy as np
from stable_baselines3 import DQN
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv
if __name__ == "__main__":
    env = make_vec_env(cgrl_sumo.ENV_ID, n_envs=2, seed=0, vec_env_cls=SubprocVecEnv, env_kwargs={"scenario": "left"})
    env.reset()
    frames = env.get_images()
    assert len(frames) == 2 and frames[0].shape == (480, 480, 3), [f.shape for f in frames]
    model = DQN("MultiInputPolicy", env, learning_starts=50, buffer_size=1000, seed=0, device="cpu")
    model.learn(total_timesteps=300)
    print("steps", model.num_timesteps)
    env.close()
"""
    script = tmp_path / "train_sb3.py"  # a script, as users run it: SB3's forkserver workers preload __main__
    script.write_text(code)
    logs = tmp_path / "sb3-logs"  # SB3's logger writes a folder per learn(), in the system's temp dir unless told
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600, cwd=tmp_path,
                          env={**os.environ, "SB3_LOGDIR": str(logs)})
    assert done.returncode == 0, done.stderr[-2000:]
    assert int(done.stdout.split("steps")[-1]) >= 300


def _trajectory(env, seed, steps=40):
    obs, _ = env.reset(seed=seed)
    out = [obs["features"].copy()]
    for t in range(steps):
        obs, _, terminated, truncated, _ = env.step(t % 3)
        out.append(obs["features"].copy())
        if terminated or truncated:
            obs, _ = env.reset()
    return np.stack(out)


def test_an_explicit_seed_wins_over_the_constructors():
    """reset(seed=3) gives the same episode whether or not resets came before it (gymnasium's
    check_env among them), and the constructor's seed never applies after an explicit one."""
    from gymnasium.utils.env_checker import check_env

    trajectories = []
    for history in ("none", "resets", "check_env"):
        env = cgrl_sumo.make_env(scenario="left", seed=0)
        try:
            if history == "resets":
                env.reset()
                env.reset(seed=11)
            if history == "check_env":
                check_env(env, skip_render_check=True)
            trajectories.append(_trajectory(env, 3))
        finally:
            env.close()
    assert np.array_equal(trajectories[0], trajectories[1]) and np.array_equal(trajectories[0], trajectories[2])


def test_sumo_binaries_without_the_venv_on_path(tmp_path):
    """sumo, sumo-gui and netconvert come from inside the eclipse-sumo package when PATH does
    not have the venv's bin (an IDE or scheduler running .venv/bin/python directly)."""
    programs = ("sumo", "sumo-gui", "netconvert")  # every PATH entry holding one goes (the venv's bin, any other)
    path = os.pathsep.join(p for p in os.environ.get("PATH", "").split(os.pathsep)
                           if p and not any((Path(p) / name).exists() for name in programs))
    code = """
import shutil
from cgrl_sumo.sim.network import sumo_binary
assert shutil.which("sumo") is None, shutil.which("sumo")
for name in ("sumo", "sumo-gui", "netconvert"):
    print(sumo_binary(name))
from cgrl_sumo.sim.backends.sumo import SumoBackend
from cgrl_sumo.sim.scenario import load_scenario
backend = SumoBackend(load_scenario("left"), traci=True)
backend.reset(7)
backend.advance(9.0)
print("vehicles", len(backend.vehicles().ids))
backend.close()
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PATH=path), cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "eclipse" in done.stdout or "site-packages/sumo/bin" in done.stdout
    assert "vehicles" in done.stdout


def test_tensorboard_scalars_of_a_run(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    config = make_train_config("cgrl", {"scenario": "right", "episodes": 6, "out": str(tmp_path)},
                               {"learner.learning_starts": 10, "learner.batch_size": 8})
    trainer = Trainer.create(config, progress=False)
    run_dir = trainer.run()
    Trainer.resume(run_dir, episodes=9, progress=False).run()  # a second event file beside the first
    assert len(list(run_dir.glob("events.out.tfevents.*"))) == 2
    events = EventAccumulator(str(run_dir))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {"train/return", "train/collision_pct_last100", "train/arrival_pct_last100", "train/td_loss", "train/epsilon",
            "train/updates_per_s", "causal/ac_mean", "causal/ac_spread"} <= tags
    returns = events.Scalars("train/return")
    assert [e.step for e in returns] == list(range(1, 10))
    import pandas as pd

    log = pd.read_csv(run_dir / "episodes.csv")
    np.testing.assert_allclose([e.value for e in returns], log["return"], rtol=1e-5)


def _train_command(out, episodes=40):
    return [sys.executable, "-m", "cgrl_sumo.cli", "train", "--scenario", "right", "--model", "gcn-dqn",
            "--episodes", str(episodes), "--out", str(out), "--no-progress"]


def test_two_trains_started_together_one_runs(tmp_path):
    first = subprocess.Popen(_train_command(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)
    second = subprocess.Popen(_train_command(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out2, err2 = second.communicate(timeout=600)
    out1, err1 = first.communicate(timeout=600)
    codes = sorted([first.returncode, second.returncode])
    assert codes == [0, 2], (err1[-500:], err2[-500:])
    loser = err2 if second.returncode == 2 else err1
    assert "in use by process" in loser or "exists already" in loser
    assert len(loser.strip().splitlines()) == 1
    (run_dir,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    import pandas as pd

    episodes = pd.read_csv(run_dir / "episodes.csv")["episode"].tolist()
    assert episodes == list(range(40))  # every episode once


@pytest.mark.slow
def test_resume_while_training_and_after_kill_9(tmp_path, cli):
    training = subprocess.Popen(_train_command(tmp_path, episodes=400), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not list(tmp_path.glob("*/checkpoint.pt")):
        time.sleep(0.2)
    (run_dir,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    lines_before = (run_dir / "episodes.csv").read_text().count("\n")
    busy = cli("train", "--resume", str(run_dir), "--no-progress")
    assert busy.returncode == 2 and f"in use by process {training.pid}" in busy.stderr
    assert len(busy.stderr.strip().splitlines()) == 1
    assert (run_dir / "episodes.csv").read_text().count("\n") >= lines_before  # nothing truncated by the refused resume
    training.kill()  # kill -9: the OS drops the lock
    training.wait()
    resumed = cli("train", "--resume", str(run_dir), "--episodes", "30", "--no-progress")
    assert resumed.returncode == 0, resumed.stderr


def test_two_sweep_drivers_on_one_out(tmp_path):
    from cgrl_sumo.errors import InputError
    from cgrl_sumo.learn.runs import FolderLock

    holder = FolderLock(tmp_path / "sweep", "sweep folder")  # a driver holding --out
    code = f"""
from cgrl_sumo.cli import main
raise SystemExit(main(["sweep", "--models", "gcn-dqn", "--tasks", "right", "--seeds", "1", "--episodes", "2",
                       "--eval-episodes", "2", "--out", {str(tmp_path / 'sweep')!r}]))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    holder.release()
    assert done.returncode == 2, done.stderr[-1000:]
    assert f"sweep folder: in use by process {os.getpid()}" in done.stderr
    first = FolderLock(tmp_path / "x")  # flock is per open file: a second lock in one process is refused too
    with pytest.raises(InputError, match=f"in use by process {os.getpid()}"):
        FolderLock(tmp_path / "x")
    first.release()
    FolderLock(tmp_path / "x").release()


def test_evaluation_uses_the_trained_weights(tmp_path, monkeypatch):
    """The network evaluate acts with is the checkpoint's: Q = (0, 5, 0) everywhere, a value
    no initialisation draws, so dropping the state-dict load fails this test."""
    import torch

    from cgrl_sumo.learn import evaluate as evaluation

    config = make_train_config("gcn-dqn", {"scenario": "right", "episodes": 3, "out": str(tmp_path)})
    trainer = Trainer.create(config, progress=False)
    with torch.no_grad():
        for p in trainer.learner.q_online.parameters():
            p.zero_()
        trainer.learner.q_online.head.head.bias.copy_(torch.tensor([0.0, 5.0, 0.0]))
    trainer.save_checkpoint()
    trainer.lock.release()
    networks, actions = [], []
    real_greedy = evaluation.greedy_policy

    def recording(net):
        networks.append(net)
        policy = real_greedy(net)
        return lambda obs, rng: actions.append(policy(obs, rng)) or actions[-1]

    monkeypatch.setattr(evaluation, "greedy_policy", recording)
    evaluation.evaluate(trainer.run_dir, episodes=2, progress=False)
    (net,) = networks
    with torch.no_grad():
        q = net(torch.rand(4, 15, trainer.learner.buffer.features.shape[-1]), torch.zeros(4, 15, 15))
    assert torch.allclose(q, torch.tensor([[0.0, 5.0, 0.0]]).expand(4, 3))
    assert actions and set(actions) == {1}  # accelerate at every decision: the checkpoint's policy


def test_render_cli(tmp_path, cli):
    done = cli("render", "--policy", "gap", "--scenario", "left", "--episode-seed", "6", "--out", str(tmp_path / "ep.gif"))
    assert done.returncode == 0, done.stderr
    from PIL import Image

    gif = Image.open(tmp_path / "ep.gif")
    assert gif.n_frames >= 3 and gif.size == (480, 480)
    for args, words in ((["--policy", "nope"], ["--policy", "nope"]), ([str(tmp_path / "missing")], ["missing", "config.json"])):
        bad = cli("render", *args, "--out", str(tmp_path / "bad.gif"))
        assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and all(w in bad.stderr for w in words), bad.stderr
        assert not (tmp_path / "bad.gif").exists()


def test_human_mode_draws_at_reset_and_step(make, monkeypatch):
    """render_mode="human" shows each frame (here on matplotlib's non-interactive backend)."""
    import matplotlib

    matplotlib.use("Agg")
    shown = []
    env = make(scenario="left", render_mode="human")
    monkeypatch.setattr(env, "_show", lambda frame: shown.append(frame.shape))
    env.reset(seed=2)
    env.step(0)
    assert env.render() is None and shown == [(480, 480, 3)] * 3


def test_sb3_dqn_trains_with_an_evaluation_callback_on_a_second_env_in_one_process():
    """SB3's standard script: DQN on one env, EvalCallback on another, in one process (the
    second runs on TraCI), each evaluation an episode of the second env."""
    import gymnasium
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.monitor import Monitor

    train_env = gymnasium.make(cgrl_sumo.ENV_ID, scenario="left")
    eval_env = Monitor(gymnasium.make(cgrl_sumo.ENV_ID, scenario="left"))
    try:
        callback = EvalCallback(eval_env, eval_freq=20, n_eval_episodes=2, verbose=0)
        DQN("MultiInputPolicy", train_env, learning_starts=10, verbose=0, seed=0).learn(total_timesteps=60, callback=callback)
        assert callback.n_calls == 60 and callback.last_mean_reward != -float("inf")  # evaluated (its initial value is -inf)
        assert eval_env.unwrapped.backend.traci and not train_env.unwrapped.backend.traci
    finally:
        eval_env.close()
        train_env.close()
