"""Issue 8's learner goal as one table: per sweep, model and task, the mean over seeds of
C.R., arrival, A.R. and A.V. (+- 95 % t-interval), and C.R. against `constant`'s on the
same 2000 held-out episodes.

    python benchmarks/learner_goal.py --references sweeps/table3/references \\
        "defaults=sweeps/learn-default" "Table II=sweeps/table2-3seeds"
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cgrl_sumo.experiments.sweep import collect
from cgrl_sumo.sim.scenario import TASKS as TASK_ORDER
from cgrl_sumo.stats import mean_ci


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", nargs="+", help="LABEL=SWEEP_DIR")
    parser.add_argument("--references", required=True, help="folder of TASK__constant.json (a sweep's references/)")
    args = parser.parse_args()
    constant = {t: json.loads((Path(args.references) / f"{t}__constant.json").read_text()) for t in TASK_ORDER}
    print("| learner | model | task | seeds | C.R. % | `constant` C.R. % | difference (points) | arrival % | A.R. | A.V. m/s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for item in args.sweeps:
        label, _, folder = item.partition("=")
        rows = [r.to_json() for r in collect(Path(folder)) if r.kind == "model"]
        for model in sorted({r["model"] for r in rows}, key=lambda m: (m != "gcn-gat-d3qn", m)):
            for task in TASK_ORDER:
                mine = [r for r in rows if r["model"] == model and r["task"] == task]
                if not mine:
                    continue
                cr, cr_ci = mean_ci([r["collision_pct"] for r in mine])
                arrival, _ = mean_ci([r["arrival_pct"] for r in mine])
                reward, reward_ci = mean_ci([r["avg_reward"] for r in mine])
                speed, speed_ci = mean_ci([r["avg_speed"] for r in mine])
                base = constant[task]["collision_pct"]
                print(f"| {label} | {model} | {task} | {len(mine)} | {cr:.1f} +- {cr_ci:.1f} | {base:.1f} | {cr - base:+.1f} "
                      f"| {arrival:.1f} | {reward:.2f} +- {reward_ci:.2f} | {speed:.2f} +- {speed_ci:.2f} |")


if __name__ == "__main__":
    main()
