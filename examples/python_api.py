"""The Python API in one script: make the env, drive an episode with the gap rule, train a
model for a few episodes and evaluate its greedy policy on held-out episodes.

    python examples/python_api.py --episodes 200 --out runs-api
"""

from __future__ import annotations

import argparse

import numpy as np

import cgrl_sumo
from cgrl_sumo.learn.evaluate import evaluate
from cgrl_sumo.learn.runs import make_train_config
from cgrl_sumo.learn.train import Trainer
from cgrl_sumo.mdp.policies import make_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="left")
    parser.add_argument("--model", default="gcn-gat-d3qn")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument("--out", default="runs-api")
    args = parser.parse_args()

    env = cgrl_sumo.make_env(backend="sumo", scenario=args.scenario)
    gap = make_policy("gap", env.scenario)  # the gap-acceptance rule on the agent's own observation
    obs, info = env.reset(seed=0)
    rng, total, done = np.random.default_rng(0), 0.0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(gap(obs, rng))
        total, done = total + reward, terminated or truncated
    env.close()  # libsumo: one simulation per process; the trainer opens its own
    print(f"gap rule, episode seed 0: return {total:.2f}, {'collision' if info['crashed'] else 'no collision'}")

    config = make_train_config(args.model, {"scenario": args.scenario, "episodes": args.episodes, "out": args.out})
    trainer = Trainer.create(config, progress=False)
    run_dir = trainer.run()
    report = evaluate(run_dir, episodes=args.eval_episodes, progress=False)
    print(f"{args.model} after {args.episodes} episodes, {args.eval_episodes} held-out episodes: "
          f"C.R. {report['collision_pct']:.1f} %, A.V. {report['avg_speed']:.2f} m/s ({run_dir})")


if __name__ == "__main__":
    main()
