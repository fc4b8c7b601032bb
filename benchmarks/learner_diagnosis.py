"""Why the learners stay near `constant` (docs/RESULTS.md, "Why the learners stayed at
constant"): three measurements on one task, each printed as a markdown table.

1. ``front``: the gap-acceptance rule over a grid of (safe distance, horizon): is there a
   policy on the agent's own observation that collides less than `constant` *and* earns
   more of the paper's return? (If so, "go" is not return-optimal and a learner that stays
   at `constant` has failed to learn, not been told to go.)
2. ``probe``: the Q-network's architecture (gcn-gat, mean readout) trained supervised to
   predict, from one decision's observation, whether `constant` collides later in that
   episode: what the encoder can represent, with no RL in the way. Held-out ROC AUC per
   decision.
3. ``runs``: for trained runs, on fresh `constant` episodes, the ROC AUC with which
   Q(s, go) and the advantage Q(s, go) - Q(s, decelerate) rank the episodes that collide,
   and how often the greedy action is to decelerate.

    python benchmarks/learner_diagnosis.py front --task left --episodes 300
    python benchmarks/learner_diagnosis.py probe --task left --episodes 3000
    python benchmarks/learner_diagnosis.py runs RUN [RUN ...] --episodes 1000
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import numpy as np
import torch

from cgrl_sumo.config import ModelConfig
from cgrl_sumo.learn.evaluate import load_policy
from cgrl_sumo.learn.qnetwork import QNetwork
from cgrl_sumo.mdp.env import make_env
from cgrl_sumo.mdp.policies import GapAcceptance
from cgrl_sumo.mdp.rollout import (
    episode_steps,
    eval_episode_seed,
    run_episodes,
    summarize,
    train_episode_seed,
)
from cgrl_sumo.sim.control import DECELERATE
from cgrl_sumo.sim.scenario import load_scenario
from cgrl_sumo.stats import roc_auc

PROBE_SEED = 7  # training-seed stream of the probe's episodes (no run trains on seed 7's stream here)


def front(task: str, episodes: int, distances: list[float], horizons: list[float]) -> None:
    scenario = load_scenario(task)
    env = make_env(backend="sumo", scenario=scenario)
    print("| safe distance m | horizon s | C.R. % | arrival % | A.R. | A.V. m/s |")
    print("| --- | --- | --- | --- | --- | --- |")
    try:
        for distance, horizon in itertools.product(distances, horizons):
            policy = GapAcceptance(scenario, horizon=horizon, safe_distance=distance)
            s = summarize(run_episodes(env, policy, [eval_episode_seed(0, i) for i in range(episodes)]))
            print(f"| {distance:g} | {horizon:g} | {s['collision_pct']:.1f} | {s['arrival_pct']:.1f} "
                  f"| {s['avg_reward']:.2f} | {s['avg_speed']:.2f} |", flush=True)
    finally:
        env.close()


def constant_decisions(task: str, episodes: int, offset: int = 0) -> tuple[np.ndarray, ...]:
    """Every decision of `constant` episodes: features, adjacency, whether the episode
    collided, and the decision's index."""
    env = make_env(backend="sumo", scenario=load_scenario(task))
    features, adjacency, crashed, index = [], [], [], []
    rng = np.random.default_rng(0)
    try:
        for e in range(episodes):
            steps = list(episode_steps(env, lambda obs, rng: 0, train_episode_seed(PROBE_SEED, offset + e), rng))
            for k, step in enumerate(steps):
                features.append(step.obs["features"])
                adjacency.append(step.obs["adjacency"])
                crashed.append(float(steps[-1].info["crashed"]))
                index.append(k)
    finally:
        env.close()
    return np.asarray(features), np.asarray(adjacency, dtype=np.float32), np.asarray(crashed), np.asarray(index)


def probe(task: str, episodes: int, epochs: int) -> None:
    torch.set_num_threads(1)
    features, adjacency, crashed, index = constant_decisions(task, episodes)
    split = int(0.8 * len(crashed))  # by decision order: the last fifth of the episodes is held out
    f, a, y = torch.from_numpy(features), torch.from_numpy(adjacency), torch.from_numpy(crashed).float()
    torch.manual_seed(0)
    net = QNetwork(ModelConfig(encoder="gcn-gat"), n_actions=1)
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    start = time.perf_counter()
    for _ in range(epochs):
        for batch in torch.randperm(split).split(64):
            loss = torch.nn.functional.binary_cross_entropy_with_logits(net(f[batch], a[batch])[:, 0], y[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    with torch.no_grad():
        scores = net(f[split:], a[split:])[:, 0].numpy()
    held_y, held_k = crashed[split:], index[split:]
    print(f"{len(crashed)} decisions of {episodes} `constant` episodes ({100 * crashed.mean():.1f} % in episodes "
          f"that collide), {epochs} epochs, {time.perf_counter() - start:.0f} s")
    print("| decision | held-out decisions | ROC AUC |")
    print("| --- | --- | --- |")
    print(f"| all | {len(held_y)} | {roc_auc(scores, held_y):.3f} |")
    for k in range(4):
        m = held_k == k
        print(f"| {k} | {int(m.sum())} | {roc_auc(scores[m], held_y[m]):.3f} |")


def runs(paths: list[str], task: str, episodes: int) -> None:
    torch.set_num_threads(1)
    features, adjacency, crashed, index = constant_decisions(task, episodes, offset=100_000)
    print("| run | decision | AUC of -Q(go) | Q(go): collide / not | AUC of -(Q(go) - Q(decelerate)) | greedy decelerates % |")
    print("| --- | --- | --- | --- | --- | --- |")
    for path in paths:
        q_net = load_policy(Path(path)).q
        with torch.no_grad():
            q = q_net(torch.from_numpy(features), torch.from_numpy(adjacency)).numpy()
        go = q[:, :DECELERATE].max(1)  # constant and accelerate both hold 9 m/s at the top rung
        name = f"{Path(path).parent.parent.name}/{Path(path).name}"  # SWEEP/RUN: run names repeat across sweeps
        for k in range(3):
            m = index == k
            collide = crashed[m] == 1
            print(f"| {name} | {k} | {roc_auc(-go[m], crashed[m]):.3f} | {go[m][collide].mean():.2f} / {go[m][~collide].mean():.2f} "
                  f"| {roc_auc(q[m, DECELERATE] - go[m], crashed[m]):.3f} | {100 * (q[m].argmax(1) == DECELERATE).mean():.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("front", "probe", "runs"))
    parser.add_argument("runs", nargs="*", help="run folders (for `runs`)")
    parser.add_argument("--task", default="left")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--distances", type=float, nargs="+", default=[2.0, 3.0, 4.5])
    parser.add_argument("--horizons", type=float, nargs="+", default=[1.5, 2.5, 4.0])
    args = parser.parse_args()
    if args.what == "front":
        front(args.task, args.episodes, args.distances, args.horizons)
    elif args.what == "probe":
        probe(args.task, args.episodes, args.epochs)
    else:
        runs(args.runs, args.task, args.episodes)


if __name__ == "__main__":
    main()
