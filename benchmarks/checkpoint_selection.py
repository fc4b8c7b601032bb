"""Would picking a checkpoint by validation help the 1000-episode learners? Per run with
weight snapshots (``--set run.snapshots="700 800 900"``), every snapshot and the last
checkpoint are evaluated on validation episodes (``evaluate --seed 1``, disjoint from the
held-out ``--seed 0``) and on the held-out episodes. The checkpoint with the best validation
score is then read on the held-out episodes beside the last one, which is what Table III
reports. The score is the return the learner optimises: the paper's A.R. plus
``learner.collision_penalty`` times the collision rate (SB3's EvalCallback keeps its best
model by mean return the same way).

    python benchmarks/checkpoint_selection.py SWEEP_OR_RUN ... [--validation 500] [--episodes 2000] [--workers 2]

Prints, per run, each checkpoint's validation and held-out C.R. / A.V. (the chosen one
starred). Then, per model and task, the held-out means of the last and of the chosen
checkpoints and their paired difference (mean +- 95 % t-CI over runs). Each evaluation is
cached in the run's evaluation/ folder.
"""

from __future__ import annotations

import argparse

from cgrl_sumo.experiments.budget import budget_points, run_folders
from cgrl_sumo.learn.runs import read_run_config
from cgrl_sumo.stats import mean_ci


def _score(row: dict, penalty: float) -> float:
    return row["avg_reward"] + penalty * row["collision_pct"] / 100.0


def _fmt(values: list[float], digits: int) -> str:
    mean, ci = mean_ci(values)
    return f"{mean:.{digits}f}" + ("" if ci != ci else f" +- {ci:.{digits}f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="run folders or sweep folders")
    parser.add_argument("--validation", type=int, default=500, help="validation episodes per checkpoint (evaluation seed 1)")
    parser.add_argument("--episodes", type=int, default=2000, help="held-out episodes per checkpoint (evaluation seed 0)")
    parser.add_argument("--workers", type=int, default=1)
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
    print("\n| model | task | runs | last: C.R. % | A.V. m/s | chosen: C.R. % | A.V. m/s | chosen - last: C.R. | A.V. |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for (model, task), rows in pairs.items():
        col = lambda which, key, rows=rows: [pair[which][key] for pair in rows]
        diff = lambda key, rows=rows: [b[key] - a[key] for a, b in rows]
        print(f"| {model} | {task} | {len(rows)} | {_fmt(col(0, 'collision_pct'), 2)} | {_fmt(col(0, 'avg_speed'), 2)} | "
              f"{_fmt(col(1, 'collision_pct'), 2)} | {_fmt(col(1, 'avg_speed'), 2)} | {_fmt(diff('collision_pct'), 2)} | "
              f"{_fmt(diff('avg_speed'), 2)} |")


if __name__ == "__main__":
    main()
