"""The paper's experiment as one command (``cgrl-sumo sweep``): models x tasks x seeds on Ray.

Every cell is a run folder (:class:`~cgrl_sumo.train.Trainer`), trained and then evaluated
on the held-out seeds, as one Ray task: one CPU, a fresh worker process per cell
(``max_calls=1``: libsumo runs one simulation per process) and retries on worker death
(``max_retries``). A retried or rerun cell resumes from its own checkpoint; a finished cell
(its ``result.json`` written) is skipped, so rerunning the same command is idempotent. The
reference drivers (``constant``, ``gap``, ``sumo``) run once per task on the same held-out
seeds as extra cells.

Layout of the output folder::

    sweep.json            the grid; a rerun with a different grid is refused
    runs/<run name>/      one run folder per cell (config.json, episodes.csv, checkpoint.pt,
                          evaluation/, result.json)
    references/<task>__<policy>.json
    results.csv           one row per cell
    table3.md             the paper's Table III layout, mean +- 95% CI over seeds

Locally ``ray.init()`` starts a cluster of ``workers`` CPUs (default: the machine's cores);
``address`` (or ``RAY_ADDRESS``) joins an existing cluster, whose nodes must see the output
folder at the same path (shared storage) and have this package installed.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from cgrl_sumo.errors import InputError
from cgrl_sumo.models import LEARNER_PRESETS, MODELS
from cgrl_sumo.policies import REFERENCE_POLICIES

REFERENCES = ("constant",) + REFERENCE_POLICIES
RESULT = "result.json"
# Student-t 97.5% quantiles for n - 1 = 1..10 degrees of freedom (95% CI over seeds).
T_975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228)
RESULT_COLUMNS = (
    "kind", "model", "task", "seed", "backend", "collision_pct", "arrival_pct", "avg_reward", "avg_speed",
    "crossing_time", "train_episodes", "eval_episodes", "wall_time",
)
# Table III of the paper (highway-env): C.R. %, A.R., A.V. m/s per task.
PAPER_TABLE3 = {
    "gcn-dqn": ((27.40, 4.79, 7.71), (15.45, 5.48, 7.69), (12.40, 5.86, 8.60)),
    "gcn-double-dqn": ((24.65, 4.96, 7.72), (18.40, 5.27, 7.75), (12.05, 6.05, 8.45)),
    "gcn-dueling-dqn": ((23.25, 5.05, 7.70), (16.60, 5.39, 7.71), (9.80, 6.74, 8.37)),
    "gcn-d3qn": ((22.35, 5.13, 7.76), (14.20, 5.56, 7.73), (9.20, 6.98, 8.41)),
    "gat-d3qn": ((19.40, 5.25, 7.74), (17.00, 5.35, 7.78), (11.35, 6.21, 8.28)),
    "gcn-gat-d3qn": ((20.15, 5.36, 7.87), (14.45, 5.64, 7.85), (10.25, 6.46, 8.31)),
    "cgrl": ((13.50, 5.96, 7.81), (11.35, 6.12, 7.84), (7.00, 7.42, 8.46)),
}
TASK_ORDER = ("left", "straight", "right")


@dataclass(frozen=True)
class SweepSpec:
    """The grid of one sweep; saved as sweep.json."""

    models: tuple[str, ...] = MODELS
    tasks: tuple[str, ...] = TASK_ORDER
    seeds: tuple[int, ...] = (0, 1, 2)
    backend: str = "sumo"
    episodes: int = 1000  # training episodes per cell (paper: 1000)
    eval_episodes: int = 2000  # held-out test episodes per cell (paper: 2000)
    preset: str = "default"  # learner preset of every cell
    settings: tuple[str, ...] = ()  # SECTION.FIELD=VALUE applied to every cell
    references: bool = True  # also run constant, gap (and sumo on the SUMO backend) per task
    checkpoint_every: int = 50  # [episodes] a killed cell loses at most this many

    def __post_init__(self) -> None:
        from cgrl_sumo.backends import BACKENDS
        from cgrl_sumo.scenario import resolve_path

        for model in self.models:
            if model not in MODELS:
                raise InputError(f"--models: unknown model {model!r} (known: {', '.join(MODELS)})")
        for task in self.tasks:
            resolve_path(task)  # a bundled task or an existing scenario file
        if self.backend not in BACKENDS:
            raise InputError(f"--backend: unknown backend {self.backend!r} (known: {', '.join(BACKENDS)})")
        if self.preset not in LEARNER_PRESETS:
            raise InputError(f"--preset: unknown preset {self.preset!r} (known: {', '.join(LEARNER_PRESETS)})")
        if not (self.models and self.tasks and self.seeds):
            raise InputError("sweep: empty grid (give at least one model, task and seed)")
        if self.episodes < 1 or self.eval_episodes < 1:
            raise InputError("--episodes/--eval-episodes: must be >= 1")

    def to_json(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


@dataclass(frozen=True)
class Cell:
    """One unit of work: a training run (``model``, ``seed``) or a reference (``policy``)."""

    task: str
    model: str = ""
    seed: int = 0
    policy: str = ""

    @property
    def name(self) -> str:
        return f"{self.task}__{self.policy}" if self.policy else f"{self.task}__{self.model}__s{self.seed}"


def cells_of(spec: SweepSpec) -> list[Cell]:
    """Training cells first (the long ones), then the references."""
    cells = [Cell(task, model, seed) for seed in spec.seeds for task in spec.tasks for model in spec.models]
    if spec.references:
        policies = [p for p in REFERENCES if p != "sumo" or spec.backend == "sumo"]
        cells += [Cell(task, policy=policy) for task in spec.tasks for policy in policies]
    return cells


def finished_row(cell: Cell, spec: SweepSpec, out: Path) -> dict | None:
    """A finished cell's results row, read on the driver (so a rerun submits nothing for it)."""
    if cell.policy:
        path = out / "references" / f"{cell.name}.json"
    else:
        from cgrl_sumo.runs import make_train_config, run_name, scenario_of

        settings, scenario_overrides = _settings_of(spec)
        run = {"backend": spec.backend, "scenario": cell.task, "seed": cell.seed, "preset": spec.preset}
        config = make_train_config(cell.model, run, settings)
        path = out / "runs" / run_name(config, scenario_of(config, scenario_overrides)) / RESULT
    return json.loads(path.read_text()) if path.is_file() else None


def _settings_of(spec: SweepSpec) -> tuple[dict, dict]:
    from cgrl_sumo.cli import split_settings

    return split_settings(list(spec.settings), train=True)


# --------------------------------------------------------------------------- one cell


def run_cell(cell: Cell, spec: SweepSpec, out: str) -> dict:
    """Trains (or resumes) and evaluates one cell; returns its results row. Idempotent."""
    import torch

    torch.set_num_threads(1)
    out_dir = Path(out)
    if cell.policy:
        return _run_reference(cell, spec, out_dir)
    from cgrl_sumo.evaluate import evaluate
    from cgrl_sumo.runs import make_train_config
    from cgrl_sumo.train import Trainer

    settings, scenario_overrides = _settings_of(spec)
    run = {"backend": spec.backend, "scenario": cell.task, "episodes": spec.episodes, "seed": cell.seed,
           "out": str(out_dir / "runs"), "checkpoint_every": spec.checkpoint_every, "preset": spec.preset}
    config = make_train_config(cell.model, run, settings)
    trainer = Trainer.open(config, scenario_overrides, progress=False)
    result_path = trainer.run_dir / RESULT
    if result_path.is_file():
        return json.loads(result_path.read_text())
    (trainer.run_dir / "worker.pid").write_text(str(os.getpid()))  # for the kill test and for users
    trainer.run()
    if not trainer.done:  # interrupted
        raise RuntimeError(f"{trainer.run_dir}: training stopped at episode {trainer.episode}")
    start = time.perf_counter()
    report = evaluate(trainer.run_dir, episodes=spec.eval_episodes, progress=False)
    evaluation_time = time.perf_counter() - start
    row = {
        "kind": "model", "model": cell.model, "task": trainer.scenario.task, "seed": cell.seed, "backend": spec.backend,
        "collision_pct": report["collision_pct"], "arrival_pct": report["arrival_pct"],
        "avg_reward": report["avg_reward"], "avg_speed": report["avg_speed"], "crossing_time": report["crossing_time"],
        "train_episodes": trainer.episode, "eval_episodes": spec.eval_episodes,
        # training time summed over every attempt (kept in the checkpoint), plus the evaluation
        "wall_time": round(trainer.wall_time + evaluation_time, 1),
        "run_dir": str(trainer.run_dir),
    }
    _write_json(result_path, row)
    return row


def _run_reference(cell: Cell, spec: SweepSpec, out_dir: Path) -> dict:
    from cgrl_sumo.calibration import simulate_policy
    from cgrl_sumo.scenario import load_scenario

    path = out_dir / "references" / f"{cell.name}.json"
    if path.is_file():
        return json.loads(path.read_text())
    _, scenario_overrides = _settings_of(spec)
    scenario = load_scenario(cell.task)
    start = time.perf_counter()
    s = simulate_policy(scenario, cell.policy, spec.eval_episodes, 0, spec.backend, scenario_overrides, heldout=True)
    row = {
        "kind": "reference", "model": cell.policy, "task": scenario.task, "seed": "", "backend": spec.backend,
        "collision_pct": s["collision_pct"], "arrival_pct": s["arrival_pct"], "avg_reward": s["avg_reward"],
        "avg_speed": s["avg_speed"], "crossing_time": s["crossing_time"], "train_episodes": 0,
        "eval_episodes": spec.eval_episodes, "wall_time": round(time.perf_counter() - start, 1),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    _write_json(path, row)
    return row


def _write_json(path: Path, obj: Any) -> None:
    clean = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in obj.items()}
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(clean, indent=2))
    os.replace(tmp, path)


# --------------------------------------------------------------------------- the driver


def _check_grid(spec: SweepSpec, out: Path) -> None:
    """sweep.json: written on the first run; a rerun must describe the same grid."""
    path = out / "sweep.json"
    grid = spec.to_json()
    if path.is_file():
        try:
            saved = json.loads(path.read_text())["grid"]
        except (json.JSONDecodeError, KeyError, TypeError):
            raise InputError(f"{path}: sweep.json: cannot be read (not a cgrl-sumo sweep folder?)") from None
        if saved != grid:
            differs = sorted(k for k in set(saved) | set(grid) if saved.get(k) != grid.get(k))
            raise InputError(f"{path}: grid: this folder holds a different sweep (differs in {', '.join(differs)}); "
                             "use another --out or the same arguments")
        return
    if out.exists() and any(p.name != ".lock" for p in out.iterdir()):  # a driver's lock file is not content
        raise InputError(f"{out}: --out: folder is not empty and holds no sweep.json; pick a new folder")


def _write_grid(spec: SweepSpec, out: Path) -> None:
    path = out / "sweep.json"
    if not path.is_file():
        out.mkdir(parents=True, exist_ok=True)
        _write_json(path, {"grid": spec.to_json(), "created": time.strftime("%Y-%m-%dT%H:%M:%S")})


def _reachable(address: str) -> None:
    """A closed or unknown host:port is one clear line now, not minutes of Ray retries."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        if address == "auto":
            return
        raise InputError(f"--address {address}: expected HOST:PORT of a Ray head node (or auto)")
    try:
        socket.create_connection((host, int(port)), timeout=3.0).close()
    except OSError as error:
        raise InputError(f"--address {address}: no Ray head node answers there ({error.strerror or error})") from None


def _connect(address: str | None, workers: int | None) -> int:
    """Starts (or joins) the Ray cluster; returns the number of CPUs it offers."""
    import ray

    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        _reachable(address)
    try:
        if address:
            ray.init(address=address, log_to_driver=False, logging_level="ERROR")
        else:
            # "local": always a new cluster of our own, never one that another `ray start` left running
            ray.init(address="local", num_cpus=workers or os.cpu_count(), include_dashboard=False,
                     log_to_driver=False, logging_level="ERROR")
    except Exception as error:  # ray raises ConnectionError, RuntimeError or its own types
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise InputError(f"--address {address}: cannot join the Ray cluster ({first})") from None
    return int(ray.cluster_resources().get("CPU", 1))


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def run_sweep(spec: SweepSpec, out: str | Path, address: str | None = None, workers: int | None = None,
              max_retries: int = 3, progress: bool = True) -> Path:
    """Runs every unfinished cell on Ray, then writes results.csv and table3.md."""
    out = Path(out).resolve()
    _check_grid(spec, out)
    cells = cells_of(spec)
    import ray

    finished = {cell: finished_row(cell, spec, out) for cell in cells}
    done = [row for row in finished.values() if row is not None]
    todo = [cell for cell, row in finished.items() if row is None]
    cpus = _connect(address, workers)
    from cgrl_sumo.runs import FolderLock

    try:  # one driver per --out, held until this process ends (taken once Ray is up: a bad --address writes nothing)
        lock = FolderLock(out, "sweep folder")
    except InputError:
        ray.shutdown()
        raise
    # after ray.init, which installs a SIGTERM handler that dumps a stack and exits: a batch
    # scheduler's SIGTERM (Slurm, kill) takes the Ctrl-C path instead, every cell resumable
    signal.signal(signal.SIGTERM, _interrupt)
    _write_grid(spec, out)
    remote_cell = ray.remote(num_cpus=1, max_calls=1, max_retries=max_retries)(run_cell)
    start = time.perf_counter()
    pending = {remote_cell.remote(cell, spec, str(out)): cell for cell in todo}
    failed: list[tuple[Cell, str]] = []
    durations: list[float] = []
    last_print = 0.0
    if progress and done:
        print(f"sweep: {len(done)} of {len(cells)} cells finished before, {len(todo)} to run", file=sys.stderr, flush=True)
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=5.0)
            for ref in ready:
                cell = pending.pop(ref)
                try:
                    row = ray.get(ref)
                    done.append(row)
                    if row.get("wall_time"):
                        durations.append(float(row["wall_time"]))
                except Exception as error:  # a cell that failed after its retries
                    failed.append((cell, str(error).strip().splitlines()[-1] if str(error).strip() else type(error).__name__))
            now = time.perf_counter()
            if progress and (ready or now - last_print > 30):
                last_print = now
                _print_progress(len(done), len(pending), len(failed), len(cells), cpus, durations, now - start)
    except KeyboardInterrupt:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        print(f"\ninterrupted: {len(done)} of {len(cells)} cells finished; every other cell resumes from its "
              f"checkpoint when the same command runs again", file=sys.stderr)
        ray.shutdown()
        raise
    ray.shutdown()
    wall = time.perf_counter() - start
    write_results(out, spec)
    saved = json.loads((out / "sweep.json").read_text())
    saved.setdefault("runs", []).append({"finished": time.strftime("%Y-%m-%dT%H:%M:%S"), "wall_time_s": round(wall, 1),
                                         "cpus": cpus, "cells": len(cells), "failed": len(failed)})
    _write_json(out / "sweep.json", saved)
    for cell, reason in failed:
        print(f"cgrl-sumo: cell {cell.name} failed: {reason}", file=sys.stderr)
    if progress:
        print(f"sweep: {len(done)} cells done, {len(failed)} failed in {wall / 60:.1f} min; "
              f"wrote {out / 'results.csv'} and {out / 'table3.md'}", file=sys.stderr)
    lock.release()
    if failed:
        raise InputError(f"{out}: sweep: {len(failed)} cell(s) failed (rerun the same command to retry them)")
    return out


def _print_progress(done: int, pending: int, failed: int, total: int, cpus: int, durations: list[float], elapsed: float) -> None:
    running = min(pending, cpus)
    eta = ""
    if durations and pending:
        mean = sum(durations) / len(durations)
        eta = f", ETA {math.ceil(pending / cpus) * mean / 60:.0f} min (mean cell {mean:.0f} s)"
    print(f"sweep: {done}/{total} done, {running} running, {pending - running} queued, {failed} failed, "
          f"{elapsed / 60:.1f} min{eta}", file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- results


def collect(out: Path) -> list[dict]:
    rows = [json.loads(p.read_text()) for p in sorted((out / "runs").glob(f"*/{RESULT}"))]
    rows += [json.loads(p.read_text()) for p in sorted((out / "references").glob("*.json"))]
    return rows


def mean_ci(values: list[float]) -> tuple[float, float]:
    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return mean, float("nan")
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    t = T_975[n - 2] if n - 2 < len(T_975) else 1.96
    return mean, t * std / math.sqrt(n)


def write_results(out: Path, spec: SweepSpec) -> None:
    rows = collect(out)
    with open(out / "results.csv.tmp", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=RESULT_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for row in sorted(rows, key=lambda r: (r["kind"], r["model"], r["task"], str(r["seed"]))):
            writer.writerow(row)
    os.replace(out / "results.csv.tmp", out / "results.csv")
    (out / "table3.md.tmp").write_text(table3_markdown(rows, spec))
    os.replace(out / "table3.md.tmp", out / "table3.md")


def table3_markdown(rows: list[dict], spec: SweepSpec) -> str:
    """Rows the models (and references), column groups the tasks: C.R. % / A.R. / A.V."""
    tasks = [t for t in TASK_ORDER if any(r["task"] == t for r in rows)] + sorted(
        {r["task"] for r in rows} - set(TASK_ORDER))
    metrics = (("collision_pct", "C.R. %", min), ("avg_reward", "A.R.", max), ("avg_speed", "A.V. m/s", max))
    models = [m for m in spec.models if any(r["model"] == m and r["kind"] == "model" for r in rows)]
    stats: dict[tuple[str, str, str], tuple[float, float, int]] = {}
    for model in models:
        for task in tasks:
            mine = [r for r in rows if r["kind"] == "model" and r["model"] == model and r["task"] == task]
            for key, _, _ in metrics:
                if mine:
                    mean, ci = mean_ci([float(r[key]) for r in mine])
                    stats[(model, task, key)] = (mean, ci, len(mine))
    best = {}
    for task in tasks:
        for key, _, pick in metrics:
            values = [stats[(m, task, key)][0] for m in models if (m, task, key) in stats]
            if values:
                best[(task, key)] = pick(values)
    finished = sum(1 for r in rows if r["kind"] == "model")
    expected = len(spec.models) * len(spec.tasks) * len(spec.seeds)
    header = "| model | " + " | ".join(f"{task} {label}" for task in tasks for _, label, _ in metrics) + " |"
    rule = "| --- |" + " --- |" * (len(tasks) * len(metrics))
    lines = [
        f"# Table III on the {spec.backend} backend",
        "",
        f"{spec.episodes} training episodes per cell, {spec.eval_episodes} held-out test episodes, "
        f"seeds {', '.join(map(str, spec.seeds))}, learner preset `{spec.preset}`"
        + (f", settings {' '.join(spec.settings)}" if spec.settings else "")
        + f". {finished} of {expected} learner cells finished"
        + ("" if finished == expected else " (an entry without +- is one seed; rerun the same command to finish the rest)")
        + ". Mean +- 95% CI over seeds (Student t); best learner per column in bold; "
        "reference drivers below the rule (one run on the same held-out seeds).",
        "",
        header,
        rule,
    ]
    for model in models:
        cells = []
        for task in tasks:
            for key, _, _ in metrics:
                if (model, task, key) not in stats:
                    cells.append("-")
                    continue
                mean, ci, n = stats[(model, task, key)]
                digits = 1 if key == "collision_pct" else 2
                text = f"{mean:.{digits}f}" + (f" +- {ci:.{digits}f}" if n > 1 else "")
                cells.append(f"**{text}**" if abs(mean - best[(task, key)]) < 1e-9 else text)
        lines.append(f"| {model} | " + " | ".join(cells) + " |")
    references = sorted({r["model"] for r in rows if r["kind"] == "reference"}, key=lambda p: REFERENCES.index(p) if p in REFERENCES else 99)
    for policy in references:
        cells = []
        for task in tasks:
            mine = [r for r in rows if r["kind"] == "reference" and r["model"] == policy and r["task"] == task]
            for key, _, _ in metrics:
                digits = 1 if key == "collision_pct" else 2
                cells.append(f"{float(mine[0][key]):.{digits}f}" if mine else "-")
        lines.append(f"| *{policy}* (reference) | " + " | ".join(cells) + " |")
    lines += ["", "Arrival rate % (mean over seeds), which the paper does not report:", "",
              "| model | " + " | ".join(tasks) + " |", "| --- |" + " --- |" * len(tasks)]
    for model in models + references:
        cells = []
        for task in tasks:
            mine = [float(r["arrival_pct"]) for r in rows if r["model"] == model and r["task"] == task]
            cells.append(f"{sum(mine) / len(mine):.1f}" if mine else "-")
        lines.append(f"| {model} | " + " | ".join(cells) + " |")
    lines += ["", "The paper's Table III (highway-env, its own traffic; not the same task), for comparison:", "",
              "| model | " + " | ".join(f"{task} {label}" for task in TASK_ORDER for _, label, _ in metrics) + " |",
              "| --- |" + " --- |" * 9]
    for model, groups in PAPER_TABLE3.items():
        lines.append(f"| {model} | " + " | ".join(f"{v:.2f}" for group in groups for v in group) + " |")
    return "\n".join(lines) + "\n"
