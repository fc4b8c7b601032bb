"""Would picking a checkpoint by validation help the 1000-episode learners? Per run with
weight snapshots (``--set run.snapshots="700 800 900"``), every snapshot and the last
checkpoint are evaluated on validation episodes (``evaluate --seed 1``, disjoint from the
held-out ``--seed 0``) and on the held-out episodes. The checkpoint with the best validation
score is then read on the held-out episodes beside the last one, which is what Table III
reports. The score is the return the learner optimises: the paper's A.R. plus
``learner.collision_penalty`` times the collision rate (SB3's EvalCallback keeps its best
model by mean return the same way). ``--averaged`` adds two policies built from all of a run's
checkpoints at once, read on the same held-out episodes: the greedy action of their mean
Q-values (an ensemble of the checkpoints) and the network with their mean weights.

    python benchmarks/checkpoint_selection.py SWEEP_OR_RUN ... [--validation 500] [--episodes 2000] [--workers 2] [--averaged]

Prints, per run, each checkpoint's validation and held-out C.R. / A.V. (the chosen one
starred). Then, per model and task, the held-out means of the last and of the chosen
checkpoints and their paired difference (mean +- 95 % t-CI over runs). Each evaluation is
cached in the run's evaluation/ folder.
"""

from __future__ import annotations

import argparse
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import torch

from cgrl_sumo.experiments.budget import budget_points, checkpoints, run_folders
from cgrl_sumo.learn.evaluate import load_policy, run_seeds
from cgrl_sumo.learn.qnetwork import greedy_inputs
from cgrl_sumo.learn.runs import read_run_config, run_scenario
from cgrl_sumo.mdp.rollout import eval_episode_seed
from cgrl_sumo.stats import format_mean_ci as _fmt


class MeanQ:
    """The greedy action of several networks' mean Q-values (as QNetwork.greedy_action)."""

    def __init__(self, networks):
        self.networks = networks

    def greedy_action(self, obs: dict) -> int:
        features, adjacency = greedy_inputs(obs)
        with torch.inference_mode():
            return int(sum(q(features, adjacency, sample=False) for q in self.networks).argmax(1))


def averaged_policy(run_dir: Path, how: str):
    """The run's checkpoints (snapshots and last) as one policy: "mean-q" or "mean-weights"."""
    policies = [load_policy(run_dir, snapshot) for snapshot in checkpoints(run_dir)]
    last = policies[-1]
    if how == "mean-q":
        return last._replace(q=MeanQ([p.q for p in policies]))
    states = [p.q.state_dict() for p in policies]
    last.q.load_state_dict({k: sum(state[k] for state in states) / len(states) for k in states[0]})
    return last


def _averaged_share(job: tuple[str, str, list[int]]) -> list[tuple[bool, float]]:
    run_dir, how, seeds = job
    policy = averaged_policy(Path(run_dir), how)
    return [(r.crashed, r.mean_speed) for r in run_seeds(policy, policy.config.run.backend, seeds, run_scenario(policy.saved))]


def averaged_points(runs: list[Path], episodes: int, workers: int) -> dict[tuple[str, str], dict]:
    """(run, how) -> held-out C.R. and A.V. of the averaged policies, the episodes split over
    ``workers`` processes (one SUMO each)."""
    seeds = [eval_episode_seed(0, i) for i in range(episodes)]
    chunks = [seeds[i::workers] for i in range(workers)]
    points = {}
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        for run in runs:
            for how in ("mean-q", "mean-weights"):
                outcomes = [o for part in pool.map(_averaged_share, [(str(run), how, c) for c in chunks]) for o in part]
                points[(run.name, how)] = {"collision_pct": 100.0 * float(np.mean([c for c, _ in outcomes])),
                                           "avg_speed": float(np.mean([v for _, v in outcomes]))}
    return points


def _score(row: dict, penalty: float) -> float:
    return row["avg_reward"] + penalty * row["collision_pct"] / 100.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="run folders or sweep folders")
    parser.add_argument("--validation", type=int, default=500, help="validation episodes per checkpoint (evaluation seed 1)")
    parser.add_argument("--episodes", type=int, default=2000, help="held-out episodes per checkpoint (evaluation seed 0)")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--averaged", action="store_true", help="add the mean-Q and mean-weight policies of each run's checkpoints")
    args = parser.parse_args()
    runs = run_folders(args.runs)
    validation = budget_points(runs, args.validation, workers=args.workers, seed=1)
    held_out = {(r["run"], r["trained_episodes"]): r for r in budget_points(runs, args.episodes, workers=args.workers)}
    penalties = {run.name: read_run_config(run)[0].learner.collision_penalty for run in runs}
    print("| run | checkpoint (episodes) | validation score | validation C.R. % | A.V. m/s | held-out C.R. % | A.V. m/s |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    pairs: dict[tuple[str, str], list[tuple[dict, dict]]] = {}  # (model, task) -> (last, chosen) held-out rows
    for run in runs:
        mine = sorted((r for r in validation if r["run"] == run.name), key=lambda r: r["trained_episodes"])
        chosen = max(mine, key=lambda r: _score(r, penalties[run.name]))
        for r in mine:
            test = held_out[(run.name, r["trained_episodes"])]
            star = " *" if r is chosen else ""
            print(f"| {run.name} | {r['trained_episodes']}{star} | {_score(r, penalties[run.name]):.3f} | {r['collision_pct']:.2f} | "
                  f"{r['avg_speed']:.2f} | {test['collision_pct']:.2f} | {test['avg_speed']:.2f} |")
        last = held_out[(run.name, mine[-1]["trained_episodes"])]
        pairs.setdefault((last["model"], last["task"]), []).append((last, held_out[(run.name, chosen["trained_episodes"])]))
    averaged = averaged_points(runs, args.episodes, max(1, args.workers)) if args.averaged else {}
    if averaged:
        print("\n| run | policy | held-out C.R. % | A.V. m/s |")
        print("| --- | --- | --- | --- |")
        for (name, how), point in averaged.items():
            print(f"| {name} | {how} | {point['collision_pct']:.2f} | {point['avg_speed']:.2f} |")
    print("\n| model | task | runs | last: C.R. % | A.V. m/s | chosen: C.R. % | A.V. m/s | chosen - last: C.R. | A.V. |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for (model, task), rows in pairs.items():
        col = lambda which, key, rows=rows: [pair[which][key] for pair in rows]
        diff = lambda key, rows=rows: [b[key] - a[key] for a, b in rows]
        print(f"| {model} | {task} | {len(rows)} | {_fmt(col(0, 'collision_pct'), 2)} | {_fmt(col(0, 'avg_speed'), 2)} | "
              f"{_fmt(col(1, 'collision_pct'), 2)} | {_fmt(col(1, 'avg_speed'), 2)} | {_fmt(diff('collision_pct'), 2)} | "
              f"{_fmt(diff('avg_speed'), 2)} |")
    if averaged:
        print("\n| model | task | runs | policy | C.R. % | A.V. m/s | minus last: C.R. | A.V. |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- |")
        for (model, task), rows in pairs.items():
            for how in ("mean-q", "mean-weights"):
                points = [(averaged[(last["run"], how)], last) for last, _ in rows]
                values = lambda key, points=points: [p[key] for p, _ in points]
                minus = lambda key, points=points: [p[key] - last[key] for p, last in points]
                print(f"| {model} | {task} | {len(rows)} | {how} | {_fmt(values('collision_pct'), 2)} | {_fmt(values('avg_speed'), 2)} | "
                      f"{_fmt(minus('collision_pct'), 2)} | {_fmt(minus('avg_speed'), 2)} |")


if __name__ == "__main__":
    main()
