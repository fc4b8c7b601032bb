"""RLlib's DQN (or PPO) on the project's graph network, written as an RLlib user writes it:
an AlgorithmConfig, changed like any other, a ``train()`` loop, then the trained module's
greedy policy on held-out episodes. ``pip install "cgrl-sumo[rllib]"``.

    python examples/rllib_dqn.py --model gcn-gat-d3qn --episodes 1000 --env-runners 2

``cgrl-sumo rllib`` runs the same algorithm and writes a run folder that ``evaluate`` reads.
"""

from __future__ import annotations

import argparse

import ray
import torch

from cgrl_sumo.learn.qnetwork import QNetwork
from cgrl_sumo.learn.rllib import algorithm_config, for_algorithm, q_state_dict
from cgrl_sumo.learn.runs import make_train_config, scenario_of
from cgrl_sumo.mdp.env import make_env
from cgrl_sumo.mdp.graph import feature_names
from cgrl_sumo.mdp.rollout import eval_episode_seed, run_episodes, summarize


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", default="dqn", choices=("dqn", "ppo"))
    parser.add_argument("--model", default="gcn-gat-d3qn")
    parser.add_argument("--scenario", default="left")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--env-runners", type=int, default=0, help="RLlib env-runner processes (0: sample in this one)")
    parser.add_argument("--eval-episodes", type=int, default=200)
    parser.add_argument("--learning-starts", type=int, default=None, help="DQN: env steps before the first update")
    args = parser.parse_args()

    settings = {} if args.learning_starts is None else {"learner.learning_starts": args.learning_starts}
    config = make_train_config(args.model, {"scenario": args.scenario, "episodes": args.episodes}, settings)
    scenario = scenario_of(config, {})
    ray.init(include_dashboard=False, log_to_driver=False)
    # The project's learner settings mapped onto RLlib's; from here on it is RLlib's config.
    rllib_config = algorithm_config(args.algo, config, scenario, env_runners=args.env_runners)
    rllib_config = rllib_config.reporting(metrics_num_episodes_for_smoothing=20)
    algo = rllib_config.build_algo()
    episodes = 0
    while episodes < args.episodes:
        result = algo.train()
        episodes = int(result["env_runners"]["num_episodes_lifetime"])
        print(f"{episodes} episodes, training return {result['env_runners'].get('episode_return_mean', float('nan')):.2f}")

    # The trained module as the project's QNetwork: its greedy policy on held-out episodes.
    config = for_algorithm(config, args.algo)
    q = QNetwork(config.model, config.causal, in_features=len(feature_names(scenario.graph)))
    q.load_state_dict(q_state_dict(algo.get_module()))
    q.eval()
    algo.stop()
    env = make_env(backend="sumo", scenario=scenario)
    with torch.inference_mode():
        results = run_episodes(env, lambda obs, rng: q.greedy_action(obs), [eval_episode_seed(0, i) for i in range(args.eval_episodes)])
    env.close()
    s = summarize(results)
    print(f"RLlib {args.algo.upper()} {args.model}, {episodes} training episodes, {args.eval_episodes} held-out episodes: "
          f"C.R. {s['collision_pct']:.1f} %, A.V. {s['avg_speed']:.2f} m/s")
    ray.shutdown()


if __name__ == "__main__":
    main()
