"""Result tables from sweeps (``cgrl-sumo table``, ``cgrl-sumo sweep compare``).

A source is ``[LABEL=]PATH[:MODEL]``: PATH a sweep folder (its finished cells, also while
it runs) or a ``results.csv`` of one (a committed table's rows), MODEL one model's rows of
it. Every mean +- CI here is :func:`cgrl_sumo.stats.format_mean_ci` over seeds (Student t,
95 %), so every table reads the same way.
"""

from __future__ import annotations

import csv
import re
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from cgrl_sumo.errors import InputError
from cgrl_sumo.stats import format_mean_ci, mean_ci

__all__ = ["Source", "compare_table", "labelled_rows", "paired_table", "parse_source", "read_rows", "summary_table", "table3_from_csv"]

METRICS = (("collision_pct", "C.R. %", 1), ("arrival_pct", "arrival %", 1), ("avg_reward", "A.R.", 2), ("avg_speed", "A.V. m/s", 2))


@dataclass(frozen=True)
class Source:
    """One labelled set of result rows."""

    label: str
    path: Path
    model: str | None = None  # only this model's rows


def parse_source(text: str) -> Source:
    """``[LABEL=]PATH[:MODEL]``; the label defaults to the text itself."""
    from cgrl_sumo.learn.presets import MODELS

    label, sep, rest = text.partition("=")
    if not sep:
        label, rest = text, text
    path, colon, model = rest.rpartition(":")
    if not colon or model not in MODELS:
        path, model = rest, ""
    return Source(label, Path(path), model or None)


def read_rows(path: Path) -> list[dict]:
    """The result rows (results.csv's columns) of a sweep folder or a results CSV."""
    if path.is_dir():
        from cgrl_sumo.experiments.sweep import collect

        if not (path / "sweep.json").is_file():
            raise InputError(f"{path}: sweep folder: no sweep.json (not a sweep)")
        return [row.csv_row() for row in collect(path)]
    if not path.is_file():
        raise InputError(f"{path}: no such sweep folder or results CSV")
    with path.open(newline="") as stream:
        rows = list(csv.DictReader(stream))
    missing = {"kind", "model", "task", "seed", "collision_pct", "avg_speed"} - set(rows[0] if rows else {})
    if missing:
        raise InputError(f"{path}: results CSV: missing column(s) {', '.join(sorted(missing))}")
    return rows


def _groups(sources: list[Source]) -> dict[tuple[str, str, str], dict[str, dict]]:
    """(label, model, task) -> {seed: row}; a label given twice (seeds split over sweeps) is one group."""
    groups: dict[tuple[str, str, str], dict[str, dict]] = {}
    for source in sources:
        for row in read_rows(source.path):
            if source.model and row["model"] != source.model:
                continue
            groups.setdefault((source.label, row["model"], row["task"]), {})[str(row["seed"])] = row
    if not groups:
        raise InputError(f"{', '.join(str(s.path) for s in sources)}: no result rows (of the models asked for)")
    return groups


def labelled_rows(sources: list[Source]) -> list[dict]:
    """The rows of every source, a model named ``LABEL:MODEL`` when the sources carry more
    than one label (two sweeps of one model stay apart); for :mod:`~cgrl_sumo.experiments.ranking`."""
    labels = {s.label for s in sources}
    rows = []
    for source in sources:
        for row in read_rows(source.path):
            if source.model and row["model"] != source.model:
                continue
            rows.append(row | ({"model": f"{source.label}:{row['model']}"} if len(labels) > 1 else {}))
    if not rows:
        raise InputError(f"{', '.join(str(s.path) for s in sources)}: no result rows (of the models asked for)")
    return rows


def summary_table(sources: list[Source]) -> str:
    """Per label, model and task: seeds, then each metric's mean +- 95 % CI over them."""
    lines = ["| label | model | task | seeds | " + " | ".join(name for _, name, _ in METRICS) + " |",
             "| --- | --- | --- | --- |" + " --- |" * len(METRICS)]
    for (label, model, task), by_seed in _groups(sources).items():
        cells = [format_mean_ci([float(r[key]) for r in by_seed.values()], digits) for key, _, digits in METRICS]
        lines.append(f"| {label} | {model} | {task} | {len(by_seed)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def paired_table(sources: list[Source], base: str) -> str:
    """Each group's C.R. and A.V. minus the ``base`` label's of the same task, paired by seed
    (the same seed trains on the same episodes and is evaluated on the same held-out ones)."""
    groups = _groups(sources)
    bases = {task: rows for (label, _, task), rows in groups.items() if label == base}
    if not bases:
        raise InputError(f"--paired {base}: no source has that label ({', '.join(sorted({g[0] for g in groups}))})")
    lines = [f"| label | model | task | pairs | C.R. minus {base}'s, points | A.V. minus {base}'s, m/s |", "| --- | --- | --- | --- | --- | --- |"]
    for (label, model, task), by_seed in groups.items():
        reference = bases.get(task, {})
        seeds = sorted(set(by_seed) & set(reference))
        if label == base or not seeds:
            continue
        diff = {key: [float(by_seed[s][key]) - float(reference[s][key]) for s in seeds] for key in ("collision_pct", "avg_speed")}
        lines.append(f"| {label} | {model} | {task} | {len(seeds)} | {format_mean_ci(diff['collision_pct'], 1)} | "
                     f"{format_mean_ci(diff['avg_speed'], 2)} |")
    return "\n".join(lines) + "\n"


def compare_table(a: Path, b: Path, names: tuple[str, str] = ("A", "B")) -> str:
    """Two runs of one grid side by side: per (kind, model, task) each run's C.R. and A.V. over
    seeds and the cells the same to the digit; above it, the cells that match and the learner
    means that lie inside each other's interval. A cell in only one run is counted, not shown."""
    rows = [{(r["kind"], r["model"], r["task"], str(r["seed"])): r for r in read_rows(path)} for path in (a, b)]
    common = sorted(set(rows[0]) & set(rows[1]), key=lambda k: (k[0], k[2], k[1], k[3]))
    if not common:
        raise InputError(f"{a}, {b}: no cell in both")
    same = {k for k in common if all(float(rows[0][k][f]) == float(rows[1][k][f]) for f in ("collision_pct", "avg_speed"))}
    groups: dict[tuple, list] = {}
    for key in common:
        groups.setdefault(key[:3], []).append(key)
    lines = [f"| kind | model | task | cells | {names[0]} C.R. % | {names[1]} C.R. % | {names[0]} A.V. m/s | {names[1]} A.V. m/s | "
             "cells the same |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    inside, differences, learner_groups = 0, [], 0
    for (kind, model, task), keys in groups.items():
        cr = [[float(r[k]["collision_pct"]) for k in keys] for r in rows]
        av = [[float(r[k]["avg_speed"]) for k in keys] for r in rows]
        if kind == "model" and len(keys) > 1:
            learner_groups += 1
            (ma, ca), (mb, cb) = mean_ci(cr[0]), mean_ci(cr[1])
            inside += abs(ma - mb) <= min(ca, cb)
        differences += [abs(x - y) for x, y in zip(*cr)]
        lines.append(f"| {kind} | {model} | {task} | {len(keys)} | {format_mean_ci(cr[0], 1)} | {format_mean_ci(cr[1], 1)} | "
                     f"{format_mean_ci(av[0], 2)} | {format_mean_ci(av[1], 2)} | {sum(k in same for k in keys)} |")
    summary = [f"{len(common)} cells in both ({len(set(rows[0]) ^ set(rows[1]))} in only one, left out); {len(same)} the same to "
               "the digit (C.R. and A.V.).",
               f"Per-cell C.R. difference: median {statistics.median(differences):.2f} points, largest {max(differences):.2f}.",
               f"{inside} of {learner_groups} (model, task) learner means over two or more seeds each inside the other's 95 % CI."]
    return "\n".join(summary) + "\n\n" + "\n".join(lines) + "\n"


def table3_from_csv(path: Path, brief: bool = False) -> str:
    """The paper's Table III layout (``table3.md``'s) from a sweep's results CSV: the grid is
    the CSV's own (its models, bundled tasks, car or mixed, seeds, backend and episode counts), every row
    checked as ``sweep --results-from`` checks it. ``brief``: C.R. and A.V. alone (the README's)."""
    from cgrl_sumo.experiments.sweep import SweepSpec, cells_of, table3_brief, table3_markdown
    from cgrl_sumo.experiments.sweep.results import read_results_csv
    from cgrl_sumo.learn.presets import MODELS
    from cgrl_sumo.sim.scenario import BUNDLED_TASKS

    rows = read_rows(Path(path))
    learners = [r for r in rows if r["kind"] == "model"]
    if not learners:
        raise InputError(f"{path}: results CSV: no learner rows")
    spec = SweepSpec(models=tuple(m for m in MODELS if any(r["model"] == m for r in learners)),
                     tasks=tuple(t for t in BUNDLED_TASKS if any(r["task"] == t for r in rows)),
                     seeds=tuple(sorted({int(r["seed"]) for r in learners})), backend=learners[0]["backend"],
                     episodes=int(learners[0]["train_episodes"]), eval_episodes=int(learners[0]["eval_episodes"]))
    found = read_results_csv(Path(path), spec, cells_of(spec))
    return (table3_brief if brief else table3_markdown)(list(found.values()), spec)


DOC_TABLE = re.compile(r"^<!-- table: (cgrl-sumo table [^\n]*?) -->\n(.*?)^<!-- end table -->$", re.M | re.S)


def doc_tables(text: str) -> list[tuple[str, str]]:
    """The published tables of a markdown text: each ``<!-- table: COMMAND -->`` marker's
    command and the text up to its ``<!-- end table -->``, which is what COMMAND prints."""
    return [(m.group(1), m.group(2)) for m in DOC_TABLE.finditer(text)]


def refresh_doc_tables(text: str, run: Callable[[str], str]) -> str:
    """``text`` with each marked table replaced by what ``run(COMMAND)`` prints today."""
    return DOC_TABLE.sub(lambda m: f"<!-- table: {m.group(1)} -->\n{run(m.group(1))}<!-- end table -->", text)
