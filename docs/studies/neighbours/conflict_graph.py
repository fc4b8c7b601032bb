"""How many of the HVs SUMO says constrain the ego (its leader, its junction foes: the
relevance labels) each graph rule links to the ego, and at how many ego edges.

    python docs/studies/neighbours/conflict_graph.py [--episodes 300] [--policy constant] [--tasks left straight right]

Every rule is applied to the same states (the policy's episodes on the held-out seeds of
`evaluate --seed 0`), so the counts compare directly. Prints one markdown row per task and rule.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from cgrl_sumo.mdp.env import make_env
from cgrl_sumo.mdp.graph import Road, build_graph
from cgrl_sumo.mdp.policies import make_policy
from cgrl_sumo.mdp.rollout import eval_episode_seed
from cgrl_sumo.sim.scenario import TASKS

RULES = ("paper", "radius", "conflict")


def measure(task: str, episodes: int, policy: str) -> dict[str, tuple[float, float]]:
    """{rule: (% of relevant HV rows linked to the ego, mean ego edges per state)}."""
    env = make_env(backend="sumo", scenario=task, relevance=True, graph__rule="conflict")
    graphs = {rule: dataclasses.replace(env.scenario.graph, rule=rule) for rule in RULES}
    road, act, rng = Road.of(env.scenario), make_policy(policy, env.scenario), np.random.default_rng(0)
    linked, edges = dict.fromkeys(RULES, 0), dict.fromkeys(RULES, 0)
    relevant_total = states = 0
    try:
        for i in range(episodes):
            obs, info = env.reset(seed=eval_episode_seed(0, i))
            done = False
            while not done:
                vehicles, relevant = env.backend.vehicles(), info["relevant"]
                relevant_total, states = relevant_total + int(relevant.sum()), states + 1
                for rule, graph in graphs.items():
                    ego_row = build_graph(vehicles, graph, env.scenario.env, road).adjacency[0] > 0
                    linked[rule] += int(ego_row[relevant].sum())
                    edges[rule] += int(ego_row.sum())
                obs, _, terminated, truncated, info = env.step(act(obs, rng))
                done = terminated or truncated
    finally:
        env.close()
    return {rule: (100.0 * linked[rule] / max(relevant_total, 1), edges[rule] / max(states, 1)) for rule in RULES}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--policy", default="constant")
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    args = parser.parse_args()
    print(f"| task | rule | relevant HVs linked to the ego % | ego edges per state | ({args.policy}, {args.episodes} episodes) |")
    print("| --- | --- | --- | --- | --- |")
    for task in args.tasks:
        for rule, (share, count) in measure(task, args.episodes, args.policy).items():
            print(f"| {task} | {rule} | {share:.1f} | {count:.2f} | |")


if __name__ == "__main__":
    main()
