"""Benchmarks anyone can rerun: ``cgrl-sumo bench env|learner|render|cell|soak``.

Speed is measured here, never asserted in tests.
"""

from __future__ import annotations

import functools
import os
import time
from pathlib import Path

import numpy as np

from cgrl_sumo.mdp.env import make_env
from cgrl_sumo.mdp.graph import CompiledGraph
from cgrl_sumo.mdp.policies import make_policy
from cgrl_sumo.mdp.rollout import LoopTimer, episode_steps, train_episode_seed


def bench_env(backend: str = "sumo", scenario: str = "left", steps: int = 2000, seed: int = 0,
              overrides: dict | None = None, rounds: int = 3) -> dict:
    """Env decision steps/s under a random policy, beside raw stepping of the same episodes.

    The raw pass restarts the same simulations (same seeds) and runs as many simulator steps
    with no observation, graph, reward or ego control around them; on SUMO the HVs the env's
    demand added enter at the same times, handed to SUMO up front (the same traffic, and
    no Python between steps). Both passes include the resets. The two passes alternate for
    ``rounds`` rounds on the same episodes and each figure is the median of its rounds, so a
    moment of machine noise moves one round, not the ratio. ``overrides`` are scenario fields
    (``--set``).
    """
    env = make_env(backend=backend, scenario=scenario, **(overrides or {}))
    substeps, backend_sim = env.scenario.env.substeps, env.backend
    env_times, raw_times, reset_times = [], [], []
    count = None  # the episodes of the first round: every later round plays the same ones
    for _ in range(max(1, rounds)):
        policy, rng = make_policy("random"), np.random.default_rng(seed)
        backend_sim.record_arrivals()
        episodes: list[tuple[int, int]] = []  # (backend seed, decisions)
        done_steps = 0
        start = time.perf_counter()
        while done_steps < steps if count is None else len(episodes) < count:
            length = sum(1 for _ in episode_steps(env, policy, train_episode_seed(seed, len(episodes)), rng))
            episodes.append((env.backend_seed, length))
            done_steps += length
        env_times.append(time.perf_counter() - start)
        count = len(episodes)
        arrivals = backend_sim.recorded_arrivals()
        start, reset_time = time.perf_counter(), 0.0
        for (backend_seed, length), added in zip(episodes, arrivals):
            before = time.perf_counter()
            backend_sim.reset(backend_seed)
            reset_time += time.perf_counter() - before
            backend_sim.simulate_raw(length * substeps, added)
        raw_times.append(time.perf_counter() - start)
        reset_times.append(reset_time / len(episodes))
    env.close()
    env_time, raw_time = float(np.median(env_times)), float(np.median(raw_times))
    return {
        "backend": backend,
        "scenario": scenario,
        "decision_steps": done_steps,
        "episodes": count,
        "rounds": len(env_times),
        "env_steps_per_s": done_steps / env_time,
        "raw_sim_steps_per_s": done_steps * substeps / raw_time,
        "raw_decision_steps_per_s": done_steps / raw_time,
        "sim_steps_per_decision": substeps,
        "env_over_raw": float(np.median(np.asarray(env_times) / np.asarray(raw_times))),
        "reset_ms": float(np.median(reset_times)) * 1e3,  # the backend's reset alone (restart, warm-up, the ego's entry)
    }


ENV_PARTS = ("sumo_steps", "restore", "around_steps", "observation", "rest")  # env_split's parts, in its order


def env_split(scenario: str = "left", steps: int = 2000, seed: int = 0, overrides: dict | None = None) -> dict:
    """Where a SUMO env's decision goes, timed from inside random-policy episodes (resets
    included): SUMO's own steps (the warm-up's and the decisions'), restoring the saved start
    state, the rest of the steps' loop (the ego's controller, the demand and the HVs it adds,
    the queries, the warm-up's loop), the observation (the vehicles' states and the graph), and
    the rest (the MDP's reward and info, gymnasium's reset, the policy, the loop), through the
    loops' own :class:`LoopTimer`, which the env and its backend charge their calls to (their
    ``timer``). Each timed call costs it about a microsecond, so the parts add up to a little
    more than ``bench env``'s rate."""
    timer = LoopTimer()
    seconds = timer.seconds
    env = make_env(backend="sumo", scenario=scenario, timer=timer, **(overrides or {}))
    compiled = isinstance(env.graph_builder, CompiledGraph)
    env.reset(seed=seed)  # starts SUMO: the first load is not a restore, and not part of the figures
    timer.seconds.clear()
    policy, rng = make_policy("random"), np.random.default_rng(seed)
    decisions = episodes = 0
    start = time.perf_counter()
    try:
        while decisions < steps:
            decisions += sum(1 for _ in episode_steps(env, policy, train_episode_seed(seed, episodes), rng))
            episodes += 1
    finally:
        total = time.perf_counter() - start
        env.close()
    parts = {"sumo_steps": seconds["sumo"], "restore": seconds["restore"],
             "around_steps": seconds["advance"] + seconds["reset"] - seconds["sumo"] - seconds["restore"],
             "observation": seconds["vehicles"] + seconds["graph"]}
    parts["rest"] = total - sum(parts.values())
    return {"scenario": scenario, "decisions": decisions, "episodes": episodes, "us_per_decision": total / decisions * 1e6,
            "parts_us": {key: parts[key] / decisions * 1e6 for key in ENV_PARTS},
            "graph_us": seconds["graph"] / decisions * 1e6, "compiled_graph": compiled}


def format_env_split(result: dict) -> str:
    parts, names = result["parts_us"], {"sumo_steps": "SUMO's steps", "restore": "restoring the start state",
                                        "around_steps": "the rest of the steps' loop", "observation": "the observation", "rest": "the rest"}
    graph = "compiled" if result["compiled_graph"] else "numpy"
    return (f"env on {result['scenario']}: {result['us_per_decision']:.0f} us a decision ({result['decisions']} decisions, "
            f"{result['episodes']} episodes, resets included): "
            + ", ".join(f"{names[key]} {parts[key]:.0f}" for key in ENV_PARTS)
            + f" (the graph {result['graph_us']:.1f}, {graph})")


def _saturated_transitions(learner, count: int, rows: int, n_features: int, seed: int = 0) -> None:
    """Fills the replay buffer with graphs shaped like a saturated intersection's (15 HVs
    kept in the scene: 8-15 present vehicles, about 30 directed edges each)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        features = np.zeros((rows, n_features), dtype=np.float32)
        n = int(rng.integers(8, rows + 1))
        features[:n] = rng.uniform(-1, 1, (n, n_features))
        features[:n, 0] = 1.0
        upper = np.triu(rng.random((rows, rows)) < 0.15, 1)
        adjacency = (upper | upper.T).astype(np.float32)
        adjacency[n:], adjacency[:, n:] = 0, 0
        obs = {"features": features, "adjacency": adjacency}
        learner.buffer.add(obs, int(rng.integers(3)), float(rng.normal()), obs, bool(rng.random() < 0.1), learner.config.gamma)


def record_transitions(backend: str, scenario: str, count: int, seed: int = 0, overrides: dict | None = None) -> list[tuple]:
    """``count`` transitions (obs, action, reward, next_obs, terminated) of random-policy
    episodes on the task (:func:`episode_steps`), the graphs a learner's replay holds there."""
    env = make_env(backend=backend, scenario=scenario, **(overrides or {}))
    policy, rng = make_policy("random"), np.random.default_rng(seed)
    transitions: list[tuple] = []
    episode = 0
    while len(transitions) < count:
        steps = episode_steps(env, policy, train_episode_seed(seed, episode), rng)
        transitions += [(s.obs, s.action, s.reward, s.next_obs, s.terminated) for s in steps][: count - len(transitions)]
        episode += 1
    env.close()
    return transitions


def _time_updates(learner, batch_size: int, repeats: int) -> float:
    """Mean ms of sample + update (forward, backward, Adam step, target sync check)."""
    for _ in range(5):  # warm-up
        learner.update(learner.buffer.sample(batch_size, learner.rng))
    start = time.perf_counter()
    for _ in range(repeats):
        learner.update(learner.buffer.sample(batch_size, learner.rng))
    return (time.perf_counter() - start) / repeats * 1e3


def bench_learner(models: list[str] | None = None, batch_size: int = 64, repeats: int = 50, pyg: bool = True, threads: int | None = None,
                  backend: str = "sumo", scenario: str = "left", saturated: bool = False, overrides: dict | None = None) -> dict:
    """ms per learner update for each model, on the trainer's thread count, beside the
    same architecture built from PyTorch Geometric's sparse layers (dev dependency).

    The replay holds 1000 transitions of random-policy episodes on the task (its rows and
    feature columns, its 1-6 present vehicles on the calibrated demand); ``saturated``:
    synthetic graphs of 8-15 present vehicles instead, as with 15 HVs kept in the scene."""
    import torch

    from cgrl_sumo.config import RunConfig
    from cgrl_sumo.learn.learner import DQNLearner
    from cgrl_sumo.learn.presets import MODELS
    from cgrl_sumo.learn.runs import make_train_config

    threads = threads or RunConfig().torch_threads
    torch.set_num_threads(threads)
    models = models or list(MODELS)
    import importlib.util
    import warnings

    if pyg and importlib.util.find_spec("torch_geometric") is None:  # a plain install has no dev extra
        warnings.warn("PyTorch Geometric is not installed (pip install 'cgrl-sumo[dev]'): timing the dense layers only", stacklevel=2)
        pyg = False
    transitions = [] if saturated else record_transitions(backend, scenario, 1000, overrides=overrides)
    rows, n_features = (15, 7) if saturated else transitions[0][0]["features"].shape
    update_ms, pyg_update_ms = {}, {}
    def filled(config, network=None) -> DQNLearner:
        """A learner whose replay holds the benchmark's graphs (``network``: its Q-networks' builder)."""
        learner = DQNLearner(config.model, config.learner, config.causal, rows=rows, seed=0, n_features=n_features, network=network)
        if saturated:
            _saturated_transitions(learner, 1000, rows, n_features)
        for obs, action, reward, next_obs, terminated in transitions:
            learner.buffer.add(obs, action, reward, next_obs, terminated, learner.config.gamma)
        return learner

    for name in models:
        config = make_train_config(name, {}, {"learner.batch_size": batch_size})
        learner = filled(config)
        present = learner.buffer.features[: learner.buffer.size, :, 0].sum(1)  # (size,) present rows per graph
        update_ms[name] = _time_updates(learner, batch_size, repeats)
        if pyg and not config.model.causal:  # the same architecture on PyTorch Geometric's sparse layers, the same optimiser
            from cgrl_sumo.experiments.pyg_baseline import PyGQNetwork

            pyg_learner = filled(config, network=functools.partial(PyGQNetwork, config.model, in_features=n_features))
            pyg_update_ms[name] = _time_updates(pyg_learner, batch_size, max(10, repeats // 3))
    return {
        "batch_size": batch_size,
        "torch_threads": threads,
        "graphs": "saturated (synthetic, 8-15 present)" if saturated else f"{scenario} on {backend} (random policy)",
        "rows": rows,
        "present_mean": float(present.mean()),
        "present_max": int(present.max()),
        "update_ms": update_ms,
        "pyg_update_ms": pyg_update_ms,
        "speedup_over_pyg": {k: pyg_update_ms[k] / update_ms[k] for k in pyg_update_ms},
        "pyg": pyg,
    }


def bench_render(backend: str = "sumo", scenario: str = "left", frames: int = 300, seed: int = 0) -> dict:
    """``render()`` frames/s (rgb_array) on the states of random-policy episodes, and the env's
    decision steps/s with and without a render mode (the frames themselves not drawn)."""
    rates = {}
    for mode in (None, "rgb_array"):
        env = make_env(backend=backend, scenario=scenario, render_mode=mode)
        policy, rng = make_policy("random"), np.random.default_rng(seed)
        steps, episode, start = 0, 0, time.perf_counter()
        while steps < frames:
            steps += sum(1 for _ in episode_steps(env, policy, train_episode_seed(seed, episode), rng))
            episode += 1
        rates[mode] = steps / (time.perf_counter() - start)
        if mode == "rgb_array":
            env.render()  # the road is drawn once, on the first frame
            start = time.perf_counter()
            for _ in range(frames):
                frame = env.render()
            render_fps = frames / (time.perf_counter() - start)
        env.close()
    return {"backend": backend, "scenario": scenario, "frame_shape": list(frame.shape), "render_fps": render_fps,
            "env_steps_per_s_render_none": rates[None], "env_steps_per_s_rgb_array": rates["rgb_array"]}


CELL_PARTS = ("startup", "env_step", "act", "learn", "train_other", "eval_env_step", "eval_forward", "eval_other")


def bench_cell(model: str = "gcn-gat-d3qn", scenario: str = "left", episodes: int = 100, eval_episodes: int = 200,
               seed: int = 0, settings: dict | None = None, env_steps: int = 2000) -> dict:
    """Where one sweep cell's time goes, on a short cell: seconds in start-up (config, learner,
    the SUMO start), env stepping, action selection, learning (the replay and the updates
    due) and the rest of the training loop, then evaluation's env stepping and greedy
    forwards. The cell runs in a temporary folder; the loops time their own parts through
    their ``timer`` (:class:`~cgrl_sumo.mdp.rollout.LoopTimer`). ``settings``: config fields
    (``learner.lr``). Then :func:`bench_env` for ``env_steps`` decisions (0 skips it) in the
    same process, so the training rate reads as a fraction of the env's own (not in ``total_s``)."""
    import tempfile
    from pathlib import Path

    import torch

    from cgrl_sumo.learn.evaluate import evaluate
    from cgrl_sumo.learn.runs import make_train_config
    from cgrl_sumo.learn.train import Trainer
    from cgrl_sumo.mdp.rollout import LoopTimer

    train, held_out = LoopTimer(), LoopTimer()
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        config = make_train_config(model, {"scenario": scenario, "episodes": episodes, "seed": seed, "out": folder}, settings)
        trainer = Trainer.create(config, progress=False)
        startup = time.perf_counter() - start
        trainer.timer = train
        start = time.perf_counter()
        run_dir = trainer.run()
        train_wall = time.perf_counter() - start
        start = time.perf_counter()
        evaluate(Path(run_dir), episodes=eval_episodes, progress=False, timer=held_out)
        eval_wall = time.perf_counter() - start
    t, e = train.seconds, held_out.seconds
    seconds = {"startup": startup, "env_step": t["env_step"], "act": t["act"], "learn": t["learn"],
               "train_other": train_wall - t["env_step"] - t["act"] - t["learn"],
               "eval_env_step": e["env_step"], "eval_forward": e["act"], "eval_other": eval_wall - e["env_step"] - e["act"]}
    counts = {"decisions": train.calls["env_step"], "updates": trainer.learner.updates, "eval_decisions": held_out.calls["env_step"]}
    result = {"model": model, "scenario": scenario, "episodes": episodes, "eval_episodes": eval_episodes,
              "torch_threads": torch.get_num_threads(), "seconds": seconds, "counts": counts,
              "total_s": sum(seconds.values()),
              "ms_per_update": 1e3 * seconds["learn"] / max(1, counts["updates"]),
              "train_decisions_per_s": counts["decisions"] / train_wall}
    if env_steps:
        env = bench_env(scenario=scenario, steps=env_steps, seed=seed)["env_steps_per_s"]
        result |= {"env_steps_per_s": env, "train_over_env": result["train_decisions_per_s"] / env}
    return result


def _rss_mb() -> float:
    """This process's resident memory [MB] (Linux /proc; NaN elsewhere)."""
    try:
        with open("/proc/self/status") as f:
            return next(int(line.split()[1]) / 1024 for line in f if line.startswith("VmRSS:"))
    except (OSError, StopIteration):
        return float("nan")


def _open_files() -> int:
    try:
        return len(os.listdir("/proc/self/fd"))
    except OSError:
        return -1


def soak(backend: str = "sumo", scenario: str = "left", resets: int = 10_000, every: int = 2000) -> dict:
    """Many resets of one env, each followed by one decision: this process's memory every
    ``every`` resets, its open files before and after, and whether the env's temporary
    folder (the SUMO routes file) is gone after ``close()``. A leak shows as memory that
    keeps growing, files that stay open or a folder left behind."""
    env = make_env(backend=backend, scenario=scenario)
    env.reset(seed=0)
    memory, files_before = [(0, _rss_mb())], _open_files()
    start = time.perf_counter()
    for k in range(1, resets + 1):
        env.reset(seed=k)
        env.step(0)
        if k % every == 0 or k == resets:
            memory.append((k, _rss_mb()))
    wall = time.perf_counter() - start
    files_after = _open_files()
    folder = env.backend.work_dir
    env.close()
    return {"backend": backend, "scenario": scenario, "resets": resets, "resets_per_s": resets / wall,
            "rss_mb": memory, "rss_growth_mb": memory[-1][1] - memory[0][1], "open_files_before": files_before,
            "open_files_after": files_after, "temp_folder_removed": folder is None or not Path(folder).exists()}


def format_soak(result: dict) -> str:
    """:func:`soak`'s result: memory along the resets, open files, the temporary folder."""
    curve = ", ".join(f"{k}: {mb:.1f}" for k, mb in result["rss_mb"])
    return (f"soak: {result['resets']} resets of one {result['backend']} env on {result['scenario']}; memory [MB] by resets "
            f"{curve} (growth {result['rss_growth_mb']:.1f} MB); open files {result['open_files_before']} -> "
            f"{result['open_files_after']}; temporary folder removed: {'yes' if result['temp_folder_removed'] else 'NO'}")


def format_env(result: dict) -> str:
    """:func:`bench_env`'s result in one line."""
    raw = "SUMO" if result["backend"] == "sumo" else result["backend"]
    return (f"env: {result['env_steps_per_s']:.0f} decision steps/s over {result['decision_steps']} steps "
            f"(median of {result['rounds']} rounds); "
            f"raw {raw}: {result['raw_sim_steps_per_s']:.0f} sim steps/s "
            f"({result['raw_decision_steps_per_s']:.0f} decisions/s, {result['sim_steps_per_decision']} sim steps each); "
            f"env cost / raw cost = {result['env_over_raw']:.2f}; a reset {result['reset_ms']:.1f} ms")


def format_cell(result: dict, env_steps: int) -> str:
    """:func:`bench_cell`'s result: the cell's rate, then each part's seconds and share."""
    s, n = result["seconds"], result["counts"]
    lines = [f"cell {result['model']} on {result['scenario']}: {result['episodes']} training + {result['eval_episodes']} held-out "
             f"episodes, {result['total_s']:.1f} s ({result['train_decisions_per_s']:.0f} training decisions/s, "
             f"{result['ms_per_update']:.2f} ms of replay and update per update)"]
    if "train_over_env" in result:  # env_steps 0 skips bench env
        lines.append(f"  training ran at {100 * result['train_over_env']:.0f} % of the env's {result['env_steps_per_s']:.0f} "
                     f"random-policy decisions/s (bench env, {env_steps} steps, measured after the cell in this process)")
    labels = {"startup": "start-up", "env_step": f"env steps ({n['decisions']})", "act": "action selection",
              "learn": f"replay and updates ({n['updates']})", "train_other": "training loop, rest",
              "eval_env_step": f"evaluation env steps ({n['eval_decisions']})", "eval_forward": "evaluation greedy forwards",
              "eval_other": "evaluation, rest"}
    lines += [f"  {labels[key]:>34}  {s[key]:7.2f} s  {100 * s[key] / result['total_s']:5.1f} %" for key in CELL_PARTS]
    return "\n".join(lines)


def format_render(result: dict) -> str:
    """:func:`bench_render`'s result in one line."""
    return (f"render: {result['render_fps']:.0f} frames/s of {tuple(result['frame_shape'])}; env "
            f"{result['env_steps_per_s_render_none']:.0f} decision steps/s with render_mode=None, "
            f"{result['env_steps_per_s_rgb_array']:.0f} with rgb_array (frames not drawn)")


def format_learner(result: dict) -> str:
    """:func:`bench_learner`'s result: ms per update per model, PyG's beside."""
    lines = [f"learner update, batch {result['batch_size']}, {result['torch_threads']} torch thread(s), graphs of "
             f"{result['graphs']}: {result['rows']} rows, {result['present_mean']:.1f} present on average "
             f"(at most {result['present_max']}):"]
    for model, ms in result["update_ms"].items():
        pyg = result["pyg_update_ms"].get(model)
        extra = f"   PyG sparse {pyg:7.2f} ms  (x{pyg / ms:.1f})" if pyg else ""
        lines.append(f"  {model:>16}  {ms:7.2f} ms{extra}")
    return "\n".join(lines)
