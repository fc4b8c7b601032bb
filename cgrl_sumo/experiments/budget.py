"""Budget curves: held-out C.R. and A.V. against training episodes, from the
weight snapshots a run keeps (``--set run.snapshots="250 500 1000 2000"``) and its final
checkpoint. Each point is an ordinary ``evaluate`` of one snapshot (saved in the run's
``evaluation/`` folder as ``<backend>__seed0__n<E>__ep<K>.json``, so a rerun reuses it).

``cgrl-sumo budget SWEEP_OR_RUN ... --episodes 2000 --out docs/figures/budget-left.png``
writes the figure and a markdown table beside it (``--csv`` the points too, which
``--results-from`` draws again without the runs): per model and task, the mean over its
runs (seeds) at each budget, the band their min-max. ``--tasks`` / ``--models`` keep the runs
of those tasks / models only (one figure per task from a sweep of several).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from cgrl_sumo.errors import InputError
from cgrl_sumo.files import write_text


def run_folders(paths: list[str]) -> list[Path]:
    """Run folders: the given ones, or every run of a sweep folder."""
    runs = []
    for item in paths:
        path = Path(item)
        if (path / "sweep.json").is_file():
            runs += sorted(p.parent for p in (path / "runs").glob("*/config.json"))
        elif (path / "config.json").is_file():
            runs.append(path)
        else:
            raise InputError(f"{path}: run folder: neither a run (config.json) nor a sweep (sweep.json)")
    if not runs:
        raise InputError(f"{paths[0]}: sweep: holds no runs yet")
    return runs


def select_runs(runs: list[Path], tasks: list[str] | None = None, models: list[str] | None = None) -> list[Path]:
    """The runs of those tasks and models (all when None); a name no run has is an InputError."""
    from cgrl_sumo.learn.runs import read_run_config

    if not tasks and not models:
        return runs
    found = []
    for run_dir in runs:
        config, saved = read_run_config(run_dir)
        found.append((run_dir, saved["scenario"]["task"], config.run.model))
    for flag, names, column in (("--tasks", tasks, 1), ("--models", models, 2)):
        have = sorted({row[column] for row in found})
        for name in names or ():
            if name not in have:
                raise InputError(f"{flag}: no run of {name!r} among the runs given (they have {', '.join(have)})")
    return [run_dir for run_dir, task, model in found if (not tasks or task in tasks) and (not models or model in models)]


def checkpoints(run_dir: Path) -> list[int | None]:
    """The snapshots a run kept, then None for its last checkpoint."""
    snaps = sorted(int(p.stem.removeprefix("episode-")) for p in (run_dir / "snapshots").glob("episode-*.pt"))
    return snaps + [None]


def budget_points(runs: list[Path], episodes: int, workers: int = 1, progress: bool = True, seed: int = 0) -> list[dict]:
    """One row per (run, budget): evaluated now unless its report exists. ``seed``: the
    evaluation seed (0, the held-out episodes; another for validation episodes)."""
    from cgrl_sumo.learn.evaluate import evaluate, evaluation_path
    from cgrl_sumo.learn.runs import load_checkpoint, read_run_config

    rows = []
    for run_dir in runs:
        config, saved = read_run_config(run_dir)
        final = int(load_checkpoint(run_dir / "checkpoint.pt")["episode"])
        for snapshot in checkpoints(run_dir):
            trained = final if snapshot is None else snapshot
            if snapshot is not None and snapshot >= final:
                continue  # the last checkpoint is the same weights
            path = evaluation_path(run_dir, saved, episodes, seed=seed, snapshot=snapshot)
            if path.is_file():
                report = json.loads(path.read_text())
            else:
                if progress:
                    print(f"budget: {run_dir.name} after {trained} episodes: {episodes} episodes of evaluation seed {seed}",
                          file=sys.stderr, flush=True)
                report = evaluate(run_dir, episodes=episodes, seed=seed, progress=False, workers=workers, snapshot=snapshot)
            demos = config.learner.demo_episodes
            rows.append({"run": run_dir.name, "model": config.run.model, "task": saved["scenario"]["task"], "seed": config.run.seed,
                         "label": f"{config.run.model} + {demos} demonstrations" if demos else config.run.model,
                         "demo_episodes": demos, "trained_episodes": trained, "collision_pct": report["collision_pct"],
                         "arrival_pct": report["arrival_pct"], "avg_speed": report["avg_speed"], "avg_reward": report["avg_reward"],
                         "eval_episodes": episodes})
    return rows


def _groups(rows: list[dict]) -> dict[tuple[str, str], dict[int, list[dict]]]:
    """{(label, task): {own training episodes: rows}}; a label is the model, and the
    demonstration episodes a run learned from beside its own (learner.demo_episodes)."""
    groups: dict[tuple[str, str], dict[int, list[dict]]] = {}
    for r in rows:
        groups.setdefault((r["label"], r["task"]), {}).setdefault(r["trained_episodes"], []).append(r)
    return groups


def budget_table(rows: list[dict]) -> str:
    lines = ["# Budget curves", "", f"Held-out C.R. / A.V. / arrival ({rows[0]['eval_episodes']} episodes, the seeds of "
             "`evaluate --seed 0`) against the run's own training episodes (a run that also learned from demonstration "
             "episodes names them in its label); mean over runs, min-max beside.", "",
             "| model | task | training episodes | runs | C.R. % | C.R. min-max | A.V. m/s | arrival % |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (model, task), by_budget in _groups(rows).items():
        for trained in sorted(by_budget):
            group = by_budget[trained]
            cr = [r["collision_pct"] for r in group]
            mean = lambda key, group=group: sum(r[key] for r in group) / len(group)
            lines.append(f"| {model} | {task} | {trained} | {len(group)} | {sum(cr) / len(cr):.2f} | {min(cr):.2f}-{max(cr):.2f} | "
                         f"{mean('avg_speed'):.2f} | {mean('arrival_pct'):.1f} |")
    return "\n".join(lines) + "\n"


def plot_budget(rows: list[dict], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    from cgrl_sumo.experiments.plot import save_figure

    fig, (ax_cr, ax_av) = plt.subplots(1, 2, figsize=(11, 4))
    ticks: set[int] = set()
    for (model, task), by_budget in _groups(rows).items():
        budgets = sorted(by_budget)
        ticks.update(budgets)
        for ax, key in ((ax_cr, "collision_pct"), (ax_av, "avg_speed")):
            values = [[r[key] for r in by_budget[b]] for b in budgets]
            mean = [sum(v) / len(v) for v in values]
            line, = ax.plot(budgets, mean, marker="o", label=f"{model}, {task} ({max(len(v) for v in values)} runs)")
            ax.fill_between(budgets, [min(v) for v in values], [max(v) for v in values], color=line.get_color(), alpha=0.15)
    ax_cr.set(xlabel="training episodes", ylabel="held-out C.R. %", xscale="log", title="C.R. against budget")
    ax_av.set(xlabel="training episodes", ylabel="held-out A.V. m/s", xscale="log", title="A.V. against budget")
    for ax in (ax_cr, ax_av):
        ax.grid(alpha=0.3)
        ax.set_xticks(sorted(ticks), [str(t) for t in sorted(ticks)])  # the budgets themselves, not 10^k
        ax.xaxis.set_minor_formatter(NullFormatter())
    ax_cr.legend(fontsize=7)
    return save_figure(fig, out, dpi=110)


POINT_COLUMNS = ("run", "model", "task", "seed", "label", "demo_episodes", "trained_episodes", "collision_pct", "arrival_pct",
                 "avg_speed", "avg_reward", "eval_episodes")
NUMERIC = {"seed": int, "demo_episodes": int, "trained_episodes": int, "eval_episodes": int, "collision_pct": float,
           "arrival_pct": float, "avg_speed": float, "avg_reward": float}


def write_points(rows: list[dict], path: Path) -> None:
    """The budget points, one row per (run, budget), as ``--results-from`` reads them back."""
    import csv
    import io

    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=POINT_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: r[k] for k in POINT_COLUMNS} for r in rows)
    write_text(Path(path), text.getvalue())


def read_points(path: Path, tasks: list[str] | None = None, models: list[str] | None = None) -> list[dict]:
    """Rows written by :func:`write_points` (those of ``tasks`` / ``models`` only when given);
    one line naming the file and what is wrong with it otherwise."""
    import csv

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: --results-from: no such file")
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        missing = [c for c in POINT_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise InputError(f"{path}: --results-from: no column {missing[0]!r} (budget --csv writes them)")
        rows = []
        for k, row in enumerate(reader, start=2):
            try:
                rows.append({c: NUMERIC[c](row[c]) if c in NUMERIC else row[c] for c in POINT_COLUMNS})
            except ValueError:
                raise InputError(f"{path}: line {k}: not a budget point ({row})") from None
    rows = [r for r in rows if (not tasks or r["task"] in tasks) and (not models or r["model"] in models)]
    if not rows:
        raise InputError(f"{path}: --results-from: no budget point of these tasks and models")
    return rows


def budget(paths: list[str], out: Path, episodes: int = 2000, workers: int = 1, progress: bool = True,
           tasks: list[str] | None = None, models: list[str] | None = None, csv_out: Path | None = None,
           results_from: Path | None = None) -> Path:
    """Evaluates every snapshot of the runs (or sweeps; those of ``tasks`` / ``models`` only
    when given) and writes the figure and its table; ``csv_out``: the points too (one row per
    run and budget). ``results_from``: draw from such a CSV instead, evaluating nothing."""
    if workers < 1 or episodes < 1:
        raise InputError("--workers/--episodes: must be >= 1")
    if results_from is not None:
        rows = read_points(results_from, tasks, models)
    else:
        rows = budget_points(select_runs(run_folders(paths), tasks, models), episodes, workers, progress)
    if csv_out is not None:
        write_points(rows, csv_out)
    out = Path(out)
    figure = plot_budget(rows, out)
    write_text(out.with_suffix(".md"), budget_table(rows))
    return figure
