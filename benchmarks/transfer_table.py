"""The transfer table of issue 17: runs trained on one backend, evaluated on the other.

Reads, for each run of the sweep folders (their runs trained on either backend, the
backend read from the run's name; a grid split over several folders is merged), its own
held-out result (``result.json``, its training backend) and the report of ``cgrl-sumo
evaluate RUN --backend OTHER --episodes N`` (the newest report of the run on the other
backend), and prints one markdown table: per model and direction, C.R. / A.V. / arrival on
the training backend and on the other (with the episodes evaluated there), mean +- 95 %
t-CI over seeds.

    python benchmarks/transfer_table.py SWEEP [SWEEP ...] [--models gcn-gat-d3qn cgrl] [--task left]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cgrl_sumo.stats import mean_ci


def _other_report(run: Path, backend: str) -> dict | None:
    reports = [p for p in sorted((run / "evaluation").glob("*.json"), key=lambda p: p.stat().st_mtime)
               if json.loads(p.read_text()).get("backend") == backend]
    return json.loads(reports[-1].read_text()) if reports else None


def _cell(values: list[float], digits: int) -> str:
    if not values:
        return "-"
    mean, ci = mean_ci(values)
    return f"{mean:.{digits}f}" + (f" +- {ci:.{digits}f}" if len(values) > 1 else "")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", type=Path, nargs="+")
    parser.add_argument("--models", nargs="+", default=["gcn-gat-d3qn", "cgrl"])
    parser.add_argument("--task", default="left")
    args = parser.parse_args()
    lines = ["| model | trained on | seeds | C.R. % there | A.V. m/s there | arrival % there | evaluated on | episodes | "
             "C.R. % | A.V. m/s | arrival % |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for model in args.models:
        for trained, other in (("sumo", "highway"), ("highway", "sumo")):
            own, moved = [], []
            runs = sorted((run for sweep in args.sweeps for run in (sweep / "runs").glob(f"{trained}__{args.task}__{model}__s*")),
                          key=lambda run: run.name)
            for run in runs:
                report = _other_report(run, other)
                if (run / "result.json").is_file() and report is not None:
                    own.append(json.loads((run / "result.json").read_text()))
                    moved.append(report)
            if not own:
                print(f"no {model} run trained on {trained} has both results", file=sys.stderr)
                continue
            lines.append(f"| {model} | {trained} | {len(own)} | "
                         + " | ".join(_cell([r[k] for r in own], d) for k, d in (("collision_pct", 1), ("avg_speed", 2), ("arrival_pct", 1)))
                         + f" | {other} | {'/'.join(sorted({str(r['episodes']) for r in moved}))} | "
                         + " | ".join(_cell([r[k] for r in moved], d) for k, d in (("collision_pct", 1), ("avg_speed", 2), ("arrival_pct", 1)))
                         + " |")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
