"""Stable-Baselines3 on the intersection, as SB3's own scripts do it: DQN on one env, an
EvalCallback on a second env in the same process (it runs SUMO through TraCI), then a video
of the trained policy.

    python examples/sb3_dqn.py --timesteps 20000 --out sb3-left

SB3's MultiInputPolicy flattens the graph observation into an MLP; the graph networks of the
paper are this package's own learner (cgrl-sumo train).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium
from gymnasium.wrappers import RecordVideo
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.monitor import Monitor

import cgrl_sumo  # registers cgrl_sumo/Intersection-v0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="left")
    parser.add_argument("--timesteps", type=int, default=20_000)
    parser.add_argument("--eval-freq", type=int, default=2_000)
    parser.add_argument("--out", type=Path, default=Path("sb3-left"))
    args = parser.parse_args()
    train_env = gymnasium.make(cgrl_sumo.ENV_ID, scenario=args.scenario)
    eval_env = Monitor(gymnasium.make(cgrl_sumo.ENV_ID, scenario=args.scenario))
    callback = EvalCallback(eval_env, eval_freq=args.eval_freq, n_eval_episodes=5, best_model_save_path=str(args.out),
                            log_path=str(args.out), verbose=0)
    model = DQN("MultiInputPolicy", train_env, learning_starts=min(1000, args.timesteps // 2), seed=0, verbose=0)
    model.learn(total_timesteps=args.timesteps, callback=callback)
    model.save(args.out / "dqn")
    eval_env.close()
    train_env.close()
    print(f"evaluations at steps {list(callback.evaluations_timesteps)}: mean return {callback.last_mean_reward:.2f}")

    video = RecordVideo(gymnasium.make(cgrl_sumo.ENV_ID, scenario=args.scenario, render_mode="rgb_array"), str(args.out / "video"),
                        episode_trigger=lambda episode: True, disable_logger=True)
    obs, _ = video.reset(seed=0)
    done = False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, _ = video.step(int(action))
        done = terminated or truncated
    video.close()
    print(f"wrote {args.out / 'dqn.zip'}, {args.out / 'evaluations.npz'} and {args.out / 'video'}")


if __name__ == "__main__":
    main()
