"""The causal-mask comparison on SUMO as one markdown table, from finished sweeps and the
``relevance.json`` that ``cgrl-sumo inspect RUN --relevance`` leaves in each run folder.

    python benchmarks/causal_mask_table.py "LABEL=SWEEP_DIR:MODEL" ... > table.md

One row per (label, task): C.R. %, arrival %, A.R., A.V. (mean +- 95 % t-CI over the
seeds found), then the relevance AUCs of A_c and of GATv2 attention over all present HV
rows (adjacent rows in brackets) and A_c's mean / std over present edges, means over the
runs that have a relevance report. ``benchmarks/causal_mask_sumo.sh`` runs the lot.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from cgrl_sumo.stats import mean_ci

TASKS = ("left", "straight", "right")


def _fmt(values: list[float], digits: int) -> str:
    if not values:
        return "-"
    mean, ci = mean_ci(values)
    return f"{mean:.{digits}f}" + (f" +- {ci:.{digits}f}" if len(values) > 1 else "")


def _avg(values: list[float], digits: int) -> str:
    return f"{sum(values) / len(values):.{digits}f}" if values else "-"


def _std(values: list[float]) -> str:
    """A spread that may be 1e-7 (a collapsed mask) or 0.2: two significant digits."""
    return f"{sum(values) / len(values):.2g}" if values else "-"


def rows_of(label: str, sweep: Path, model: str) -> list[str]:
    lines = []
    for task in TASKS:
        results, reports = [], []
        for run in sorted((sweep / "runs").glob(f"*__{task}__{model}__s*")):
            if (run / "result.json").is_file():
                results.append(json.loads((run / "result.json").read_text()))
            if (run / "relevance.json").is_file():
                reports.append(json.loads((run / "relevance.json").read_text()))
        if not results:
            continue
        def metric(key: str, results=results) -> list[float]:
            return [float(r[key]) for r in results]

        def auc(score: str, key: str = "auc", reports=reports) -> list[float]:
            return [r[key][score] for r in reports if r.get(key, {}).get(score) is not None]

        a_c = auc("a_c")
        lines.append(
            f"| {label} | {task} | {len(results)} | {_fmt(metric('collision_pct'), 1)} | {_avg(metric('arrival_pct'), 1)} | "
            f"{_fmt(metric('avg_reward'), 2)} | {_fmt(metric('avg_speed'), 2)} | "
            + (f"{_avg(a_c, 2)} ({_avg(auc('a_c', 'auc_adjacent'), 2)})" if a_c else "-") + " | "
            + f"{_avg(auc('attention'), 2)} ({_avg(auc('attention', 'auc_adjacent'), 2)}) | "
            + f"{_avg(auc('inverse_distance'), 2)} | "
            + (f"{_avg([r['a_c_mean'] for r in reports if 'a_c_mean' in r], 3)} / {_std([r['a_c_std'] for r in reports if 'a_c_std' in r])}"
               if a_c else "-")
            + f" | {_avg([r['relevant_adjacent_pct'] for r in reports], 1)} | {len(reports)} |"
        )
    return lines


def main() -> None:
    print("| variant | task | seeds | C.R. % | arrival % | A.R. | A.V. m/s | AUC A_c (adjacent) | AUC attention (adjacent) "
          "| AUC 1/distance | A_c mean / std | relevant HVs adjacent % | relevance runs |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for spec in sys.argv[1:]:
        label, _, rest = spec.rpartition("=")  # labels may hold "=", paths do not
        sweep, _, model = rest.rpartition(":")
        for line in rows_of(label, Path(sweep), model):
            print(line)


if __name__ == "__main__":
    main()
