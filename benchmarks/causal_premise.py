"""The table of issue 18: does choosing the right neighbours help? One row per variant and
task, over the seeds of its sweep: C.R., A.V., arrival (the sweep's 2000 held-out episodes,
mean +- 95 % t-CI over seeds), and from `inspect --relevance` on 200 held-out episodes per
run: the AUC of A_c against SUMO's relevance labels over all HV rows and over the rows
adjacent to the ego, the share of relevant HVs adjacent to the ego, A_c's mean and spread
over all edges, and on the ego's edges alone: its mean on relevant / other HVs, its spread and
the labels' (a perfect gate's spread there).

    python benchmarks/causal_premise.py "backbone, box=sweeps/a:gcn-gat-d3qn" "gate, box=sweeps/a:cgrl" ... [--episodes 200]
    python benchmarks/causal_premise.py ... --paired LABEL --no-relevance     # C.R., A.V., arrival and the pairs only
    python benchmarks/causal_premise.py ... --paired LABEL --no-relevance --front CACHE   # and how far beyond the rule's front
    python benchmarks/causal_premise.py ... --paired LABEL --no-relevance --front docs/figures   # the same, from the published front

Each argument is LABEL=SWEEP_FOLDER, or LABEL=SWEEP_FOLDER:MODEL for one model's rows of it;
SWEEP_FOLDER may also be a results CSV of the same columns without its runs (a published
table, docs/table3-sumo.csv: no relevance columns then). A label given more than once (seeds
0-2 in one sweep, 3-5 in another) is one variant. ``--paired LABEL`` adds, per task,
each variant's C.R. and A.V. minus LABEL's, paired by seed (same seeds, same held-out episodes), with
its 95 % t-CI. ``--front CACHE`` (a `cgrl-sumo frontier` rule cache, computed where missing)
adds each variant's distance to the `gap` rule's front, C.R. minus the front's C.R. at the
run's own A.V. (negative: beyond it), per seed and paired.

Each run's relevance report is cached as RUN/evaluation/relevance__n<E>.json.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from cgrl_sumo.experiments.relevance import public, relevance
from cgrl_sumo.experiments.sweep.results import collect
from cgrl_sumo.files import write_json
from cgrl_sumo.stats import format_mean_ci as _fmt


def _relevance(run_dir: Path, episodes: int) -> dict:
    path = run_dir / "evaluation" / f"relevance__n{episodes}.json"
    if path.is_file():  # a report written before the ego-edge figures is redone if the run has an A_c
        report = json.loads(path.read_text())
        if "a_c_ego" in report or "a_c_mean" not in report:
            return report
    report = public(relevance(run_dir, episodes=episodes))
    write_json(path, report)
    return report


def _rows(source: Path) -> list[dict]:
    """A published results CSV's rows (no runs), or a sweep folder's finished cells
    (:func:`~cgrl_sumo.experiments.sweep.results.collect`, so a stopped sweep counts too),
    as strings like the CSV's."""
    if not source.exists():
        print(f"causal_premise.py: {source}: no such sweep folder or results CSV", file=sys.stderr)
        raise SystemExit(2)
    if source.is_file():
        with source.open() as stream:
            return list(csv.DictReader(stream))
    return [{k: "" if v is None else str(v) for k, v in row.csv_row().items()} for row in collect(source)]


def _ego(reports: list[dict], key: str, digits: int) -> str:
    """Mean +- CI over runs of one figure of A_c on the ego's edges (n/a for a model without A_c)."""
    return _fmt([rep["a_c_ego"][key] for rep in reports if rep.get("a_c_ego")], digits)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", nargs="+", help="LABEL=SWEEP_FOLDER or LABEL=SWEEP_FOLDER:MODEL")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--models", nargs="*", default=None, help="only these models' rows (default: all)")
    parser.add_argument("--tasks", nargs="*", default=None, help="only these tasks (default: all)")
    parser.add_argument("--paired", default=None, help="LABEL: C.R. and A.V. differences to this variant, paired by seed")
    parser.add_argument("--front", type=Path, default=None,
                        help="a frontier rule cache, or docs/figures (its published frontier tables): "
                             "add C.R. minus the gap rule's front at each run's A.V.")
    parser.add_argument("--no-relevance", action="store_true",
                        help="C.R., A.V. and arrival only: no inspect --relevance of each run (its columns stay empty)")
    args = parser.parse_args()
    groups: dict[tuple[str, str], list[dict]] = {}  # (variant, task) -> its rows
    for item in args.sweeps:  # a label given twice (seeds 0-2 and 3-5 in two folders) is one variant
        label, _, folder = item.rpartition("=")
        folder, _, only = folder.partition(":")
        models = [only] if only else args.models
        for r in _rows(Path(folder)):
            if r["kind"] == "model" and (models is None or r["model"] in models) and (args.tasks is None or r["task"] in args.tasks):
                name = label if only else f"{label}: {r['model']}"
                groups.setdefault((name, r["task"]), []).append(r)
    print("| variant | task | seeds | C.R. % | A.V. m/s | arrival % | AUC A_c, all HV rows | AUC A_c, adjacent | "
          "relevant adjacent % | A_c mean | A_c spread | ego edges: A_c relevant / other | ego edges: spread (labels') |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    collision: dict[tuple[str, str], dict[str, tuple[float, float]]] = {}  # (variant, task) -> seed -> (C.R. %, A.V.)
    for (name, task), mine in groups.items():
        collision[(name, task)] = {r["seed"]: (float(r["collision_pct"]), float(r["avg_speed"])) for r in mine}
        # a published table's rows have no runs here; a sweep's cells name theirs
        reports = [] if args.no_relevance else [
            _relevance(Path(r["run_dir"]), args.episodes) for r in mine if r.get("run_dir") and Path(r["run_dir"]).is_dir()]
        auc = [rep["auc"].get("a_c") for rep in reports]
        auc_adj = [rep["auc_adjacent"].get("a_c") for rep in reports]
        print(f"| {name} | {task} | {len(mine)} | {_fmt([float(r['collision_pct']) for r in mine])} | "
              f"{_fmt([float(r['avg_speed']) for r in mine], 2)} | {_fmt([float(r['arrival_pct']) for r in mine])} | "
              f"{_fmt(auc, 2)} | {_fmt(auc_adj, 2)} | {_fmt([rep['relevant_adjacent_pct'] for rep in reports])} | "
              f"{_fmt([rep.get('a_c_mean') for rep in reports], 2)} | {_fmt([rep.get('a_c_std') for rep in reports], 3)} | "
              f"{_ego(reports, 'relevant_mean', 2)} / {_ego(reports, 'other_mean', 2)} | "
              f"{_ego(reports, 'std', 3)} ({_ego(reports, 'label_std', 3)}) |", flush=True)

    beyond = _beyond(collision, args.front) if args.front else {}  # (variant, task) -> seed -> C.R. - front
    if beyond:
        print("\nC.R. minus the gap rule's front at the run's A.V. (negative: beyond it), per seed:\n")
        print("| variant | task | seeds | beyond, points | per seed |")
        print("| --- | --- | --- | --- | --- |")
        for (label, task), by_seed in beyond.items():
            print(f"| {label} | {task} | {len(by_seed)} | {_fmt(list(by_seed.values()))} | "
                  + ", ".join(f"{v:+.1f}" for _, v in sorted(by_seed.items())) + " |")
    if args.paired:
        print(f"\nC.R. and A.V. minus {args.paired}'s, paired by seed (mean +- 95 % t-CI):\n")
        print("| variant | task | seeds | C.R. difference, points | A.V. difference, m/s |" + (" beyond difference, points |" if beyond else ""))
        print("| --- | --- | --- | --- | --- |" + (" --- |" if beyond else ""))
        for (label, task), by_seed in collision.items():
            base = collision.get((args.paired, task))
            if label == args.paired or not base:
                continue
            seeds = [seed for seed in by_seed if seed in base]
            if seeds:
                extra = ""
                if beyond:
                    extra = f" {_fmt([beyond[(label, task)][k] - beyond[(args.paired, task)][k] for k in seeds])} |"
                print(f"| {label} | {task} | {len(seeds)} | {_fmt([by_seed[k][0] - base[k][0] for k in seeds])} | "
                      f"{_fmt([by_seed[k][1] - base[k][1] for k in seeds], 2)} |" + extra)


def _beyond(collision: dict, cache: Path) -> dict:
    """Each run's C.R. minus the gap rule's front at its A.V. (NaN outside the front's speeds).
    ``cache`` is a frontier rule cache, or a folder of published ``frontier-<task>.md`` tables
    (docs/figures), whose gap rows are the same points to two decimals."""
    from cgrl_sumo.experiments.frontier import _points_of, front_at, published_rule_points, rule_front, rule_points

    tasks = sorted({task for _, task in collision})
    if any(cache.glob("frontier-*.md")):  # published tables: never computed into (a cache is a folder of its own)
        missing = [task for task in tasks if not (cache / f"frontier-{task}.md").is_file()]
        if missing:
            raise SystemExit(f"causal_premise.py: --front {cache}: no frontier-{missing[0]}.md")
        fronts = {task: rule_front(published_rule_points(cache / f"frontier-{task}.md")) for task in tasks}
    else:
        fronts = {task: rule_front(_points_of(rows)[0]) for task, rows in rule_points(tasks, 2000, cache).items()}
    return {key: {seed: cr - front_at(fronts[key[1]], speed) for seed, (cr, speed) in by_seed.items()}
            for key, by_seed in collision.items()}


if __name__ == "__main__":
    main()
