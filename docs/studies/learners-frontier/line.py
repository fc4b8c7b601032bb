"""The learners' own line at one budget: why the goal's corner (<= 8 % at >= 8.0 m/s) is out
of reach at 1000 episodes. Every run of the given results is one point (C.R., A.V.) on the
same 2000 held-out episodes; pooled per model and task, whatever lever or seed made it, the
C.R. is fitted as a line in the A.V. (least squares) and read at the goal's speed, with the
95 % CI of the line there and the gap rule's front at that speed beside it:

    python docs/studies/learners-frontier/line.py docs/data/table3-sumo.csv docs/data/levers-1000-sumo.csv \
        --models gcn-gat-d3qn cgrl --tasks left straight --at 8.0 --front docs/figures

``--against CSV`` reads another set of runs (a lever's) against that line instead: each
run's C.R. minus the line's at its own A.V., and their mean with its 95 % t-CI (negative:
the lever's runs lie below the line, i.e. it moves the line rather than sliding along it):

    python docs/studies/learners-frontier/line.py docs/data/table3-sumo.csv docs/data/levers-1000-sumo.csv \
        --models gcn-gat-d3qn cgrl --tasks left straight --against docs/data/observation-levers-1000-sumo.csv

Each argument is a results CSV (a sweep's results.csv, or one in docs/data/); only the rows of
kind "model" trained for --episodes count. A line that passes above the goal's C.R. at its
speed says no lever of those measured reaches the corner at that budget.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

from cgrl_sumo.experiments.frontier import front_at, published_rule_points, rule_front
from cgrl_sumo.stats import mean_ci, t_975


def fit_line(speeds: list[float], rates: list[float], at: float) -> dict:
    """Least-squares C.R. = a + b A.V.; the line at ``at`` with the 95 % CI of its mean there,
    the slope with its CI, the intercept, and the residual standard deviation (NaN below 3 runs)."""
    x, y = np.asarray(speeds, dtype=float), np.asarray(rates, dtype=float)
    n = len(x)
    if n < 3 or np.ptp(x) == 0:
        return dict.fromkeys(("at", "at_ci", "slope", "slope_ci", "intercept", "residual"), math.nan) | {"n": n}
    sxx = float(((x - x.mean()) ** 2).sum())
    slope = float(((x - x.mean()) * (y - y.mean())).sum() / sxx)
    intercept = float(y.mean() - slope * x.mean())
    residual = math.sqrt(float(((y - intercept - slope * x) ** 2).sum()) / (n - 2))
    t = t_975(n - 2)
    return {"n": n, "at": intercept + slope * at, "at_ci": t * residual * math.sqrt(1 / n + (at - x.mean()) ** 2 / sxx),
            "slope": slope, "slope_ci": t * residual / math.sqrt(sxx), "intercept": intercept, "residual": residual}


def read_points(paths: list[Path], episodes: int, models: list[str] | None, tasks: list[str] | None, kind: str = "model"
                ) -> dict[tuple[str, str], list[tuple[float, float]]]:
    """(model, task) -> the (C.R., A.V.) of every row of ``kind`` trained for ``episodes``."""
    points: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for path in paths:
        with path.open(newline="") as f:
            for row in csv.DictReader(f):
                if row["kind"] != kind or int(row["train_episodes"]) != episodes:
                    continue
                if (models and row["model"] not in models) or (tasks and row["task"] not in tasks):
                    continue
                points.setdefault((row["model"], row["task"]), []).append((float(row["collision_pct"]), float(row["avg_speed"])))
    return points


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="+", type=Path, help="results CSVs (kind, model, task, collision_pct, avg_speed, ...)")
    parser.add_argument("--models", nargs="*", default=None)
    parser.add_argument("--tasks", nargs="*", default=None)
    parser.add_argument("--episodes", type=int, default=1000, help="only runs trained for this many episodes")
    parser.add_argument("--at", type=float, default=8.0, help="the speed to read the line at, m/s (the goal's 8.0)")
    parser.add_argument("--goal", type=float, default=8.0, help="the goal's C.R., %% (runs inside the corner are counted)")
    parser.add_argument("--front", type=Path, default=None, help="docs/figures: the gap rule's front at --at beside the line")
    parser.add_argument("--against", type=Path, default=None,
                        help="a results CSV whose runs are read against the line: C.R. minus the line's at each run's A.V.")
    parser.add_argument("--against-episodes", type=int, default=None,
                        help="the --against runs' training episodes (default: --episodes; a plain run at the same total budget)")
    parser.add_argument("--against-kind", default="model",
                        help="the kind of the --against rows to read (default model; rllib: docs/studies/rllib's RLlib runs)")
    args = parser.parse_args()
    points = read_points(args.results, args.episodes, args.models, args.tasks)
    if args.against is not None:
        episodes = args.episodes if args.against_episodes is None else args.against_episodes
        return against(points, read_points([args.against], episodes, args.models, args.tasks, args.against_kind))
    print(f"| model | task | runs | A.V. range, m/s | slope, points per m/s | C.R. of the line at {args.at:g} m/s | "
          f"residual sd, points | runs inside the corner | gap rule's front at {args.at:g} m/s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for (model, task), pts in sorted(points.items()):
        rates, speeds = [p[0] for p in pts], [p[1] for p in pts]
        line = fit_line(speeds, rates, args.at)
        inside = sum(r <= args.goal and v >= args.at for r, v in pts)
        rule = ""
        if args.front is not None and (args.front / f"frontier-{task}.md").is_file():
            rule = f"{front_at(rule_front(published_rule_points(args.front / f'frontier-{task}.md')), args.at):.1f}"
        print(f"| {model} | {task} | {line['n']} | {min(speeds):.2f}-{max(speeds):.2f} | {line['slope']:.1f} +- {line['slope_ci']:.1f} | "
              f"{line['at']:.1f} +- {line['at_ci']:.1f} | {line['residual']:.1f} | {inside} | {rule} |")


def against(points: dict, others: dict) -> None:
    """Each run of ``others`` against the line of ``points`` for its model and task."""
    print("| model | task | line from runs | runs read against it | C.R. minus the line at each run's A.V., points | mean |")
    print("| --- | --- | --- | --- | --- | --- |")
    for key, runs in sorted(others.items()):
        pts = points.get(key, [])
        if len(pts) < 3:
            continue
        line = fit_line([p[1] for p in pts], [p[0] for p in pts], 0.0)
        residuals = [rate - (line["intercept"] + line["slope"] * speed) for rate, speed in runs]
        mean, ci = mean_ci(residuals)
        print(f"| {key[0]} | {key[1]} | {len(pts)} | {len(runs)} | {', '.join(f'{r:+.1f}' for r in residuals)} | {mean:+.1f} +- {ci:.1f} |")


if __name__ == "__main__":
    main()
