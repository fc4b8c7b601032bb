"""One cell's work, inside its own Ray task: train (or resume) and evaluate a learner, or run a
reference driver, on the held-out seeds; its :class:`~.results.ResultRow` is written last, so
a cell with a result is finished."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from cgrl_sumo.experiments.sweep.results import IMPORTED, RESULT, ResultRow
from cgrl_sumo.experiments.sweep.spec import Cell, SweepSpec, settings_of
from cgrl_sumo.files import write_json


def finished_row(cell: Cell, spec: SweepSpec, out: Path) -> ResultRow | None:
    """A finished cell's results row, read on the driver (so a rerun submits nothing for it):
    its own result, else a row imported from the results.csv of a run elsewhere."""
    if cell.policy:
        path = out / "references" / f"{cell.name}.json"
    else:
        from cgrl_sumo.learn.runs import make_train_config, run_name, scenario_of

        settings, scenario_overrides = settings_of(spec)
        run = {"backend": spec.backend, "scenario": cell.task, "seed": cell.seed, "preset": spec.preset}
        config = make_train_config(cell.model, run, settings)
        path = out / "runs" / run_name(config, scenario_of(config, scenario_overrides)) / RESULT
    if not path.is_file():
        path = out / IMPORTED / f"{cell.name}.json"
    return ResultRow.from_json(json.loads(path.read_text())) if path.is_file() else None


def run_cell(cell: Cell, spec: SweepSpec, out: str) -> ResultRow:
    """Trains (or resumes) and evaluates one cell; returns its results row. Idempotent.
    Runs in a worker that may have run other cells before: it starts from no open simulation
    and leaves none, and sets its own thread count and seeds."""
    import gc

    import torch

    from cgrl_sumo.sim.backends.sumo import close_libsumo

    torch.set_num_threads(1)
    close_libsumo()  # left open by a cell that failed in this worker: libsumo runs one at a time
    try:
        return _run_cell(cell, spec, Path(out))
    finally:
        close_libsumo()
        gc.collect()  # the cell's replay buffer and networks, before the next cell allocates its own


def _run_cell(cell: Cell, spec: SweepSpec, out_dir: Path) -> ResultRow:
    if cell.policy:
        return _run_reference(cell, spec, out_dir)
    from cgrl_sumo.learn.evaluate import evaluate
    from cgrl_sumo.learn.runs import make_train_config
    from cgrl_sumo.learn.train import Trainer

    settings, scenario_overrides = settings_of(spec)
    run = {"backend": spec.backend, "scenario": cell.task, "episodes": spec.episodes, "seed": cell.seed,
           "out": str(out_dir / "runs"), "checkpoint_every": spec.checkpoint_every, "preset": spec.preset}
    config = make_train_config(cell.model, run, settings)
    trainer = Trainer.open(config, scenario_overrides, progress=False)
    result_path = trainer.run_dir / RESULT
    if result_path.is_file():
        return ResultRow.from_json(json.loads(result_path.read_text()))
    (trainer.run_dir / "worker.pid").write_text(str(os.getpid()))  # for the kill test and for users
    trainer.run()
    if not trainer.done:  # interrupted
        raise RuntimeError(f"{trainer.run_dir}: training stopped at episode {trainer.episode}")
    start = time.perf_counter()
    report = evaluate(trainer.run_dir, episodes=spec.eval_episodes, progress=False, workers=_evaluation_workers())
    evaluation_time = time.perf_counter() - start
    row = ResultRow(
        kind="model", model=cell.model, task=trainer.scenario.task, seed=cell.seed, backend=spec.backend,
        **_metrics(report), train_episodes=trainer.episode, eval_episodes=spec.eval_episodes,
        # training time summed over every attempt (kept in the checkpoint), plus the evaluation
        wall_time=round(trainer.wall_time + evaluation_time, 1), run_dir=str(trainer.run_dir),
        kernel=report["compute"]["kernel"] or "pure", cpu=report["compute"]["cpu"],
        demo_episodes=config.learner.demo_episodes,
    )
    write_json(result_path, row.to_json())
    return row


def _evaluation_workers() -> int:
    """2 when a CPU of the cluster stays idle (the sweep's last cells: nothing queued is
    waiting for it), else 1. The results are the same either way: each episode depends on its
    seed only, and the episodes are summarised in seed order."""
    import ray

    if not ray.is_initialized():
        return 1
    for _ in range(2):  # idle now and a second later: not a CPU between one cell and the next
        if ray.available_resources().get("CPU", 0.0) < 1.0:
            return 1
        time.sleep(1.0)
    return 2


def _metrics(summary: dict) -> dict:
    keys = ("collision_pct", "arrival_pct", "avg_reward", "avg_speed", "crossing_time")
    by_type = {f"collision_pct_{kind}": pct for kind, pct in summary.get("collision_pct_by_type", {}).items()}
    return {k: None if summary[k] != summary[k] else summary[k] for k in keys} | by_type  # NaN crossing time: None


def _run_reference(cell: Cell, spec: SweepSpec, out_dir: Path) -> ResultRow:
    from cgrl_sumo.mdp.simulate import simulate_policy
    from cgrl_sumo.sim.scenario import load_scenario

    path = out_dir / "references" / f"{cell.name}.json"
    if path.is_file():
        return ResultRow.from_json(json.loads(path.read_text()))
    _, scenario_overrides = settings_of(spec)
    scenario = load_scenario(cell.task)
    start = time.perf_counter()
    s = simulate_policy(scenario, cell.policy, spec.eval_episodes, 0, spec.backend, scenario_overrides, heldout=True)
    row = ResultRow(kind="reference", policy=cell.policy, task=scenario.task, backend=spec.backend, **_metrics(s),
                    train_episodes=0, eval_episodes=spec.eval_episodes, wall_time=round(time.perf_counter() - start, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, row.to_json())
    return row


