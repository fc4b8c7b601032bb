"""The sweep's driver: starts or joins a Ray cluster, submits every unfinished cell as one
task (one CPU, workers reused from cell to cell, retries on worker death), reports progress, and
writes results.csv and table3.md."""

from __future__ import annotations

import json
import math
import signal
import sys
import time
from pathlib import Path

from cgrl_sumo.errors import InputError
from cgrl_sumo.experiments.sweep.cell import finished_row, run_cell
from cgrl_sumo.experiments.sweep.results import ResultRow, read_results_csv, write_imported, write_results
from cgrl_sumo.experiments.sweep.spec import Cell, SweepSpec, cells_of, settings_of
from cgrl_sumo.files import write_json
from cgrl_sumo.learn.cluster import connect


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
        write_json(path, {"grid": spec.to_json(), "created": time.strftime("%Y-%m-%dT%H:%M:%S")})


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def check_spec(spec: SweepSpec) -> None:
    """Every cell's inputs, before Ray starts: the ``--set`` pairs, each task's scenario with
    its overrides, and the learner config of the preset (one line naming the field)."""
    from cgrl_sumo.learn.runs import make_train_config
    from cgrl_sumo.sim.scenario import load_scenario

    settings, scenario_overrides = settings_of(spec)
    for task in spec.tasks:
        load_scenario(task).with_overrides(**scenario_overrides)
    for model in spec.models:
        make_train_config(model, {"preset": spec.preset}, settings)


def _plan(spec: SweepSpec, out: Path, cells: list[Cell], results_from: list[Path]) -> tuple[list[ResultRow], list[Cell], dict]:
    """(rows finished, cells to run, rows imported): a cell finished here keeps its own row,
    one finished elsewhere (``results_from``, every file read and checked first) counts as done."""
    imported: dict[Cell, ResultRow] = {}
    for path in results_from:
        for cell, row in read_results_csv(Path(path), spec, cells).items():
            imported.setdefault(cell, row)
    finished = {cell: finished_row(cell, spec, out) for cell in cells}
    imported = {cell: row for cell, row in imported.items() if finished[cell] is None}
    finished |= imported
    return [row for row in finished.values() if row is not None], [cell for cell, row in finished.items() if row is None], imported


def _record_run(out: Path, wall: float, cpus: int, cells: int, failed: int) -> None:
    """Appends this driver's run (its end, wall time, CPUs, cells) to sweep.json's ``runs``."""
    saved = json.loads((out / "sweep.json").read_text())
    saved.setdefault("runs", []).append({"finished": time.strftime("%Y-%m-%dT%H:%M:%S"), "wall_time_s": round(wall, 1),
                                         "cpus": cpus, "cells": cells, "failed": failed})
    write_json(out / "sweep.json", saved)


def run_sweep(spec: SweepSpec, out: str | Path, address: str | None = None, workers: int | None = None,
              max_retries: int = 3, progress: bool = True, results_from: list[Path] = ()) -> Path:
    """Runs every unfinished cell on Ray, then writes results.csv and table3.md.
    ``results_from``: results.csv files of the same grid run elsewhere (another machine, or
    an earlier run of the driver); their cells count as finished and are not rerun (a cell finished here keeps
    its own row)."""
    out = Path(out).resolve()
    check_spec(spec)
    _check_grid(spec, out)
    cells = cells_of(spec)
    done, todo, imported = _plan(spec, out, cells, results_from)
    import ray

    cpus = connect(address, workers)
    from cgrl_sumo.learn.runs import FolderLock

    try:  # one driver per --out, held until this process ends (taken once Ray is up: a bad --address writes nothing)
        lock = FolderLock(out, "sweep folder")
    except InputError:
        ray.shutdown()
        raise
    # after ray.init, which installs a SIGTERM handler that dumps a stack and exits: a batch
    # scheduler's SIGTERM (Slurm, kill) takes the Ctrl-C path instead, every cell resumable
    signal.signal(signal.SIGTERM, _interrupt)
    _write_grid(spec, out)
    write_imported(out, imported)
    if progress and imported:
        sources = ", ".join(map(str, results_from))
        print(f"sweep: {len(imported)} cell{'s' * (len(imported) != 1)} imported from {sources}", file=sys.stderr, flush=True)
    if progress and done:
        print(f"sweep: {len(done)} of {len(cells)} cells finished before, {len(todo)} to run", file=sys.stderr, flush=True)
    start = time.perf_counter()
    try:
        failed = _run_cells(todo, spec, out, done, len(cells), cpus, max_retries, progress)
    except KeyboardInterrupt:  # the tables of what finished, so an interrupted sweep's folder is current
        write_results(out, spec)
        raise
    wall = time.perf_counter() - start
    write_results(out, spec)
    _record_run(out, wall, cpus, len(cells), len(failed))
    for cell, reason in failed:
        print(f"cgrl-sumo: cell {cell.name} failed: {reason}", file=sys.stderr)
    if progress:
        print(f"sweep: {len(done)} cells done, {len(failed)} failed in {wall / 60:.1f} min; "
              f"wrote {out / 'results.csv'} and {out / 'table3.md'}", file=sys.stderr)
    lock.release()
    if failed:
        raise InputError(f"{out}: sweep: {len(failed)} cell(s) failed (rerun the same command to retry them)")
    return out


def _run_cells(todo: list[Cell], spec: SweepSpec, out: Path, done: list[ResultRow], total: int, cpus: int,
               max_retries: int, progress: bool) -> list[tuple[Cell, str]]:
    """Submits the cells as Ray tasks and waits for them all (rows appended to ``done``);
    returns the cells that failed after their retries, with the reason. Ctrl-C (or SIGTERM)
    shuts Ray down and re-raises: every cell resumes from its checkpoint on a rerun."""
    import ray

    # Workers are reused (Ray's default for tasks): a fresh process per cell cost ~3 s of start-up
    # and imports each; a cell closes its SUMO and collects its garbage before it returns.
    remote_cell = ray.remote(num_cpus=1, max_retries=max_retries)(run_cell)
    start = time.perf_counter()
    pending = {remote_cell.remote(cell, spec, str(out)): cell for cell in todo}
    failed: list[tuple[Cell, str]] = []
    durations: list[float] = []
    last_print = 0.0
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=5.0)
            for ref in ready:
                cell = pending.pop(ref)
                try:
                    row = ray.get(ref)
                    done.append(row)
                    if row.wall_time:
                        durations.append(float(row.wall_time))
                except Exception as error:  # a cell that failed after its retries
                    failed.append((cell, str(error).strip().splitlines()[-1] if str(error).strip() else type(error).__name__))
            now = time.perf_counter()
            if progress and (ready or now - last_print > 30):
                last_print = now
                _print_progress(len(done), len(pending), len(failed), total, cpus, durations, now - start)
    except KeyboardInterrupt:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        print(f"\ninterrupted: {len(done)} of {total} cells finished; every other cell resumes from its "
              f"checkpoint when the same command runs again", file=sys.stderr)
        ray.shutdown()
        raise
    ray.shutdown()
    return failed


def _print_progress(done: int, pending: int, failed: int, total: int, cpus: int, durations: list[float], elapsed: float) -> None:
    running = min(pending, cpus)
    eta = ""
    if durations and pending:
        mean = sum(durations) / len(durations)
        eta = f", ETA {math.ceil(pending / cpus) * mean / 60:.0f} min (mean cell {mean:.0f} s)"
    print(f"sweep: {done}/{total} done, {running} running, {pending - running} queued, {failed} failed, "
          f"{elapsed / 60:.1f} min{eta}", file=sys.stderr, flush=True)


