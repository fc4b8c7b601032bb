"""Greedy evaluation of a trained run on seeds disjoint from training (paper V-B3)."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from cgrl_sumo.config import TrainConfig
from cgrl_sumo.errors import InputError
from cgrl_sumo.files import write_json
from cgrl_sumo.learn.nn.fused import kernel_record
from cgrl_sumo.learn.qnetwork import QNetwork
from cgrl_sumo.learn.runs import CHECKPOINT, load_checkpoint, privileged_env, read_run_config, run_scenario, snapshot_path
from cgrl_sumo.mdp.env import make_env
from cgrl_sumo.mdp.graph import feature_names
from cgrl_sumo.mdp.rollout import METRIC_KEYS, LoopTimer, eval_episode_seed, frozen_setup, run_episodes, summarize
from cgrl_sumo.sim.scenario import Scenario


class LoadedPolicy(NamedTuple):
    """A run's greedy network and what describes it."""

    q: QNetwork  # the online Q-network, in eval mode, with the checkpoint's weights
    config: TrainConfig
    saved: dict  # config.json as written (scenario values, overrides, versions)
    episode: int  # training episodes behind the checkpoint


def load_policy(run_dir: Path, snapshot: int | None = None) -> LoadedPolicy:
    """The run's online Q-network in eval mode, its TrainConfig and config.json; from the
    snapshot after ``snapshot`` episodes (``run.snapshots``) instead of the last checkpoint.
    Sets torch's thread count to the run's ``run.torch_threads``, as training did: every
    command that plays a loaded policy (evaluate, inspect, relevance, render) runs its small
    forwards on it, not on torch's default of every core."""
    config, saved = read_run_config(run_dir)
    torch.set_num_threads(config.run.torch_threads)
    path = Path(run_dir) / CHECKPOINT if snapshot is None else snapshot_path(run_dir, snapshot)
    state = load_checkpoint(path)
    q = QNetwork(config.model, config.causal, in_features=len(feature_names(run_scenario(saved).graph)))
    try:
        q.load_state_dict(state["learner"]["q_online"])
    except (KeyError, RuntimeError) as error:
        raise InputError(f"{path}: checkpoint: does not match config.json ({str(error).splitlines()[0]})") from None
    q.eval()
    return LoadedPolicy(q, config, saved, int(state["episode"]))


def greedy_policy(q: QNetwork):
    """The network's argmax as a policy (:meth:`QNetwork.greedy_action`)."""
    return lambda obs, rng: q.greedy_action(obs)


def evaluation_scenario(saved: dict, scenario: str | None = None, overrides: dict | None = None) -> Scenario:
    """The scenario an evaluation runs on: the run's own, or ``scenario`` (a task name or XML
    path) with the run's observation (its ``<graph>``) and scenario overrides carried over,
    then ``overrides`` (``traffic__main_rate``) on top. Its observation must fit the run's
    network: the same row count and feature columns (InputError naming the scenario file
    otherwise)."""
    trained = run_scenario(saved)
    if scenario is None and not overrides:
        return trained
    base = run_scenario(saved, scenario) if scenario is not None else trained  # the run's graph and overrides carried over
    target = base.with_overrides(**overrides) if overrides else base
    if target.graph.rows != trained.graph.rows:
        raise InputError(f"{target.path}: <graph> rows: {target.graph.rows} rows, the run's network was trained on {trained.graph.rows}")
    if feature_names(target.graph) != feature_names(trained.graph):
        raise InputError(f"{target.path}: <graph> features: the observation has columns {', '.join(feature_names(target.graph))}; "
                         f"the run's network was trained on {', '.join(feature_names(trained.graph))}")
    return target


def _evaluation_name(backend: str, seed: int, episodes: int, scenario: Scenario, saved: dict, overrides: dict | None,
                     snapshot: int | None = None) -> str:
    """``<backend>__seed<S>__n<E>.json`` on the run's own scenario; a snapshot, another task
    and the overrides are part of the name, so no evaluation overwrites another."""
    parts = [f"{backend}__seed{seed}__n{episodes}"] + ([f"ep{snapshot}"] if snapshot is not None else [])
    if scenario.path != Path(saved["scenario_path"]):
        parts.append(scenario.task)
    parts += [f"{key.replace('__', '.')}={value}" for key, value in sorted((overrides or {}).items())]
    return "__".join(parts).replace("/", "_") + ".json"


def evaluation_path(run_dir: Path, saved: dict, episodes: int, seed: int = 0, backend: str | None = None,
                    snapshot: int | None = None) -> Path:
    """Where :func:`evaluate` saves the report of a run on its own scenario."""
    backend = backend or saved["train"]["run"]["backend"]
    return Path(run_dir) / "evaluation" / _evaluation_name(backend, seed, episodes, run_scenario(saved), saved, None, snapshot)


def evaluate(run_dir: Path, episodes: int = 2000, seed: int = 0, backend: str | None = None, progress: bool = True,
             workers: int = 1, scenario: str | None = None, overrides: dict | None = None, snapshot: int | None = None,
             timer: LoopTimer | None = None) -> dict:
    """C.R. (%), A.R., A.V. with 95% CIs; saved under RUN_DIR/evaluation/. ``workers`` > 1
    splits the episodes over that many processes, one SUMO each (the same episodes and the
    same results: each episode depends on its seed only); a sweep cell keeps 1.
    ``scenario`` and ``overrides`` evaluate on other traffic than training's
    (:func:`evaluation_scenario`); both are recorded in the report and its file name.
    ``snapshot`` evaluates the weights kept after that many training episodes. ``timer``
    (one worker only) charges the greedy forwards and env steps to it (:class:`LoopTimer`)."""
    run_dir = Path(run_dir)
    if workers < 1:
        raise InputError(f"--workers {workers}: must be >= 1")
    if timer is not None and workers != 1:
        raise ValueError("evaluate: a timer times this process's loop; use workers=1")
    policy = load_policy(run_dir, snapshot)
    config, saved, trained = policy.config, policy.saved, policy.episode
    target = evaluation_scenario(saved, scenario, overrides)
    backend = backend or config.run.backend
    seeds = [eval_episode_seed(seed, i) for i in range(episodes)]
    tick, close_bar = _progress(episodes, f"evaluate {run_dir.name} on {backend}", progress)
    try:
        if workers == 1:
            results = run_seeds(policy, backend, seeds, target, tick, timer)
        else:
            results = _run_seeds_in_processes(run_dir, backend, seeds, workers, target, tick, snapshot)
    finally:
        close_bar()
    s = summarize(results)
    report = {k: s[k] for k in METRIC_KEYS} | {
        "episodes": episodes,
        "model": config.run.model,
        "scenario": target.task,
        "scenario_path": str(target.path),
        "trained_scenario": saved["scenario"]["task"],
        "overrides": {key.replace("__", "."): value for key, value in (overrides or {}).items()},
        "backend": backend,
        "trained_on": config.run.backend,
        "trained_episodes": trained,
        "eval_seed": seed,
        "workers": workers,  # processes the episodes ran on (the same results on any number)
        "compute": kernel_record(),  # how this evaluation computed the network: fused or pure, the CPU
    }
    out = run_dir / "evaluation"
    out.mkdir(exist_ok=True)
    path = out / _evaluation_name(backend, seed, episodes, target, saved, overrides, snapshot)
    write_json(path, report)
    report["saved_to"] = str(path)
    return report


def _progress(episodes: int, label: str, enabled: bool):
    """(tick, close): a progress bar that shows the running C.R., or two no-ops."""
    if not enabled:
        return (lambda result: None), (lambda: None)
    from tqdm import tqdm

    bar, crashes = tqdm(total=episodes, desc=label, unit="ep", dynamic_ncols=True), []

    def tick(result):
        crashes.append(result.crashed)
        bar.update(1)
        bar.set_postfix(cr=f"{100 * np.mean(crashes):.1f}%")

    return tick, bar.close


def format_report(report: dict) -> str:
    """An :func:`evaluate` report as lines: C.R. (by the kind hit, where anything but a car was),
    arrival, A.R. and A.V. with their 95 % CIs."""
    changed = "".join(f", {k}={v}" for k, v in report["overrides"].items())
    by_type = report.get("collision_pct_by_type", {})
    if set(k for k, pct in by_type.items() if pct > 0) <= {"car"}:  # cars alone: the C.R. says it all
        by_type = {}
    return "\n".join([
        f"{report['model']} on {report['scenario']}{changed} ({report['backend']}), {report['episodes']} episodes:",
        f"  C.R. {report['collision_pct']:.2f} % +- {report['collision_pct_ci95']:.2f}"
        + ("  (" + ", ".join(f"{kind} {pct:.2f} %" for kind, pct in by_type.items()) + ")" if by_type else ""),
        f"  arrival {report['arrival_pct']:.2f} % +- {report['arrival_pct_ci95']:.2f}",
        f"  A.R. {report['avg_reward']:.3f} +- {report['avg_reward_ci95']:.3f}",
        f"  A.V. {report['avg_speed']:.3f} +- {report['avg_speed_ci95']:.3f} m/s",
        f"  saved to {report['saved_to']}",
    ])


def run_seeds(policy: LoadedPolicy, backend: str, seeds: list[int], scenario: Scenario, tick=None,
              timer: LoopTimer | None = None) -> list:
    """The greedy policy's episodes on ``seeds``, in this process (one SUMO)."""
    # no labels at evaluation: only the oracle (an upper bound, not a method) reads SUMO's relevance
    env = make_env(backend=backend, scenario=scenario, **privileged_env(policy.config, training=False))
    try:
        with frozen_setup():
            return run_episodes(env, greedy_policy(policy.q), seeds, tick, timer)
    finally:
        env.close()


def _worker_share(run_dir: str, backend: str, seeds: list[int], scenario: Scenario, snapshot: int | None) -> list:
    """One worker process's share of an evaluation (top level, so it pickles for spawn), on
    one torch thread, as the trainer's and a sweep cell's evaluation run."""
    import torch

    torch.set_num_threads(1)
    policy = load_policy(Path(run_dir), snapshot)
    return run_seeds(policy, backend, seeds, scenario)


def _run_seeds_in_processes(run_dir: Path, backend: str, seeds: list[int], workers: int, scenario: Scenario, tick,
                            snapshot: int | None = None) -> list:
    """The episodes in chunks over ``workers`` spawned processes (libsumo: one simulation per
    process), returned in the order of ``seeds``."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    size = max(1, min(250, -(-len(seeds) // (4 * workers))))  # a few chunks per worker, for the progress bar
    chunks = [seeds[i : i + size] for i in range(0, len(seeds), size)]
    results = []
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        for future in as_completed([pool.submit(_worker_share, str(run_dir), backend, chunk, scenario, snapshot) for chunk in chunks]):
            for result in future.result():
                results.append(result)
                tick(result)
    order = {s: k for k, s in enumerate(seeds)}
    return sorted(results, key=lambda r: order[r.seed])
