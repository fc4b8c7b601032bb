"""Two runs of one sweep grid, side by side: is a table reproduced?

    python benchmarks/compare_sweeps.py A B [--names old new] [--out docs/x.md]

A and B are sweep folders (their finished cells, also while the sweep runs) or results.csv
files. Per model (or reference
driver) and task: each run's mean +- 95 % CI over seeds (Student t) of C.R. and A.V., the
difference of the means, and how many cells (model, task, seed) hold the same C.R. and A.V.
to the digit in both. The summary counts the cells that match exactly and the (model, task)
pairs whose C.R. means each lie inside the other's interval. Cells are matched by kind,
model, task and seed; a cell in only one run is left out and counted.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
from pathlib import Path

from cgrl_sumo.stats import mean_ci


def read_rows(source: Path) -> dict[tuple, dict]:
    """A results.csv, or a sweep folder's finished cells (also while it runs)."""
    if source.is_dir():
        from cgrl_sumo.experiments.sweep import collect

        rows = [row.csv_row() for row in collect(source)]
    elif source.is_file():
        with source.open(newline="") as stream:
            rows = list(csv.DictReader(stream))
    else:
        sys.exit(f"{source}: no such sweep folder or results.csv")
    return {(r["kind"], r["model"], r["task"], str(r["seed"])): r for r in rows}


def _pm(mean: float, ci: float, digits: int) -> str:
    return f"{mean:.{digits}f}" if ci != ci else f"{mean:.{digits}f} +- {ci:.{digits}f}"  # one cell: no interval


def compare(a: dict[tuple, dict], b: dict[tuple, dict], names: tuple[str, str]) -> str:
    common = sorted(set(a) & set(b), key=lambda k: (k[0], k[2], k[1], k[3]))
    same = [k for k in common if all(float(a[k][f]) == float(b[k][f]) for f in ("collision_pct", "avg_speed"))]
    groups = {}
    for key in common:
        groups.setdefault((key[0], key[1], key[2]), []).append(key)
    lines = [f"| kind | model | task | cells | {names[0]} C.R. % | {names[1]} C.R. % | difference | "
             f"{names[0]} A.V. m/s | {names[1]} A.V. m/s | cells the same |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    inside, differences = 0, []
    for (kind, model, task), keys in groups.items():
        cr = [[float(rows[k]["collision_pct"]) for k in keys] for rows in (a, b)]
        av = [[float(rows[k]["avg_speed"]) for k in keys] for rows in (a, b)]
        (ma, ca), (mb, cb) = mean_ci(cr[0]), mean_ci(cr[1])
        (va, wa), (vb, wb) = mean_ci(av[0]), mean_ci(av[1])
        if len(keys) > 1 and abs(ma - mb) <= min(ca, cb):
            inside += 1
        differences += [abs(x - y) for x, y in zip(*cr)]
        lines.append(f"| {kind} | {model} | {task} | {len(keys)} | {_pm(ma, ca, 1)} | {_pm(mb, cb, 1)} | {mb - ma:+.1f} | "
                     f"{_pm(va, wa, 2)} | {_pm(vb, wb, 2)} | {sum(k in same for k in keys)} |")
    learner_groups = sum(1 for g, keys in groups.items() if g[0] == "model" and len(keys) > 1)
    only = len(set(a) ^ set(b))
    summary = [f"{len(common)} cells in both runs ({only} in only one, left out); {len(same)} of them the same to the digit "
               f"(C.R. and A.V.).",
               f"Per-cell C.R. difference: median {statistics.median(differences):.2f} points, largest {max(differences):.2f}.",
               f"{inside} of {learner_groups} (model, task) learner means over two or more seeds each inside the other run's 95 % CI."]
    return "\n".join(summary) + "\n\n" + "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", type=Path)
    parser.add_argument("b", type=Path)
    parser.add_argument("--names", nargs=2, default=("A", "B"))
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    text = compare(read_rows(args.a), read_rows(args.b), tuple(args.names))
    if args.out:
        args.out.write_text(text)
    print(text, end="")


if __name__ == "__main__":
    main()
