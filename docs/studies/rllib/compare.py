"""RLlib's DQN on the graph encoder against the project's own learner: the same model, task,
budget and held-out episodes; C.R., A.V. and training wall time per seed.

Each run is a ``cgrl-sumo`` command in its own process (one libsumo each), run one after
another so that no two share the cores: the project's ``train`` + ``evaluate``, then
``cgrl-sumo rllib`` with 0 env runners (sampling in the learner's process) on every seed,
and with each further ``--runners`` count on the first seed. A finished run is not rerun.

    python docs/studies/rllib/compare.py /tmp/rllib-study --csv docs/data/rllib-dqn-left.csv
    python docs/studies/rllib/compare.py --results-from docs/data/rllib-dqn-left.csv
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

from cgrl_sumo.stats import format_mean_ci

# The sweep's results columns (kind "model": the project's learner, "rllib": RLlib's DQN; train_episodes
# the budget asked for), then what this comparison adds: the episodes RLlib ran, env steps, runners, time.
COLUMNS = ("kind", "model", "task", "seed", "backend", "collision_pct", "arrival_pct", "avg_speed", "train_episodes",
           "eval_episodes", "episodes_run", "env_steps", "env_runners", "train_s")
LEARNERS = {"model": "cgrl-sumo", "rllib": "RLlib DQN"}


def cli(*args: str) -> None:
    print("$ cgrl-sumo " + " ".join(args), flush=True)
    subprocess.run([sys.executable, "-m", "cgrl_sumo.cli", *args], check=True)


def evaluation(run_dir: Path, episodes: int) -> dict:
    path = run_dir / "evaluation" / f"sumo__seed0__n{episodes}.json"
    if not path.is_file():
        cli("evaluate", str(run_dir), "--episodes", str(episodes), "--workers", "2", "--no-progress")
    return json.loads(path.read_text())


def row(kind: str, runners: int | str, seed: int, run_dir: Path, budget: int, eval_episodes: int) -> dict:
    from cgrl_sumo.learn.runs import load_checkpoint

    report = evaluation(run_dir, eval_episodes)
    if kind == "model":
        state = load_checkpoint(run_dir / "checkpoint.pt")
        episodes, train_s = int(state["episode"]), float(state["wall_time"])
        steps = int(state["learner"]["env_steps"])
    else:
        record = json.loads((run_dir / "rllib.json").read_text())
        episodes, train_s, steps = record["episodes"], record["wall_time"], record["env_steps"]
    return {"kind": kind, "model": report["model"], "task": report["scenario"], "seed": seed, "backend": report["backend"],
            "collision_pct": round(report["collision_pct"], 2), "arrival_pct": round(report["arrival_pct"], 2),
            "avg_speed": round(report["avg_speed"], 3), "train_episodes": budget, "eval_episodes": eval_episodes,
            "episodes_run": episodes, "env_steps": steps, "env_runners": runners, "train_s": round(train_s, 1)}


def run(out: Path, model: str, task: str, seeds: list[int], episodes: int, eval_episodes: int, runners: list[int]) -> list[dict]:
    rows = []
    for seed in seeds:
        ours = out / "ours" / f"sumo__{task}__{model}__s{seed}"
        if not (ours / "checkpoint.pt").is_file() or _episodes(ours) < episodes:
            cli("train", "--model", model, "--scenario", task, "--seed", str(seed), "--episodes", str(episodes),
                "--out", str(out / "ours"), "--no-progress", *(["--resume", str(ours)] if (ours / "config.json").is_file() else []))
        rows.append(row("model", "", seed, ours, episodes, eval_episodes))
    for count in runners:
        for seed in seeds if count == runners[0] else seeds[:1]:
            parent = out / f"rllib-r{count}"
            cli("rllib", "--model", model, "--scenario", task, "--seed", str(seed), "--episodes", str(episodes), "--out", str(parent),
                "--env-runners", str(count), "--no-progress")
            rows.append(row("rllib", count, seed, parent / f"sumo__{task}__{model}__s{seed}__rllib-dqn", episodes, eval_episodes))
    return rows


def _episodes(run_dir: Path) -> int:
    from cgrl_sumo.learn.runs import load_checkpoint

    return int(load_checkpoint(run_dir / "checkpoint.pt")["episode"])


def table(rows: list[dict]) -> str:
    """Mean +- 95 % CI over seeds, a line per learner and runner count."""
    lines = ["| learner | env runners | seeds | episodes | C.R. % | A.V. m/s | training wall time s |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((LEARNERS[r["kind"]], str(r["env_runners"])), []).append(r)
    for (learner, runners), group in groups.items():
        def values(key: str, group: list[dict] = group) -> list[float]:
            return [float(r[key]) for r in group]

        lines.append(f"| {learner} | {runners or '-'} | {len(group)} | {format_mean_ci(values('episodes_run'), 0)} | "
                     f"{format_mean_ci(values('collision_pct'), 2)} | {format_mean_ci(values('avg_speed'), 2)} | "
                     f"{format_mean_ci(values('train_s'), 0)} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", help="folder of the runs (outside the repository)")
    parser.add_argument("--model", default="gcn-gat-d3qn")
    parser.add_argument("--task", default="left")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--eval-episodes", type=int, default=2000)
    parser.add_argument("--runners", nargs="+", type=int, default=[0, 1, 2], help="RLlib env-runner counts (the first on every seed)")
    parser.add_argument("--csv", default=None, help="write the rows here")
    parser.add_argument("--results-from", default=None, metavar="CSV", help="print the table of rows written before; run nothing")
    args = parser.parse_args()
    if args.results_from:
        with open(args.results_from, newline="") as f:
            rows = list(csv.DictReader(f))
    else:
        if not args.out:
            parser.error("give the runs' folder, or --results-from")
        rows = run(Path(args.out), args.model, args.task, args.seeds, args.episodes, args.eval_episodes, args.runners)
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
    print(table(rows))


if __name__ == "__main__":
    main()
