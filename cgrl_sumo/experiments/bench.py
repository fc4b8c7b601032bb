"""Benchmarks anyone can rerun: ``cgrl-sumo bench env|learner|render|cell``.

Speed is measured here, never asserted in tests.
"""

from __future__ import annotations

import time

import numpy as np

from cgrl_sumo.mdp.env import make_env
from cgrl_sumo.mdp.policies import make_policy
from cgrl_sumo.mdp.rollout import episode_steps, train_episode_seed


def bench_env(backend: str = "sumo", scenario: str = "left", steps: int = 2000, seed: int = 0,
              overrides: dict | None = None) -> dict:
    """Env decision steps/s under a random policy, beside raw stepping of the same episodes.

    The raw pass restarts the same simulations (same seeds, so the same traffic) and runs
    as many simulator steps with no observation, graph, reward or ego control around
    them. Both passes include the resets. ``overrides`` are scenario fields (``--set``).
    """
    env = make_env(backend=backend, scenario=scenario, **(overrides or {}))
    policy, rng = make_policy("random"), np.random.default_rng(seed)
    episodes: list[tuple[int, int]] = []  # (backend seed, decisions)
    done_steps, episode = 0, 0
    start = time.perf_counter()
    while done_steps < steps:
        length = sum(1 for _ in episode_steps(env, policy, train_episode_seed(seed, episode), rng))
        episodes.append((env.backend_seed, length))
        done_steps += length
        episode += 1
    env_time = time.perf_counter() - start

    substeps = env.scenario.env.substeps
    backend_sim = env.backend
    start = time.perf_counter()
    reset_time = 0.0
    for backend_seed, length in episodes:
        before = time.perf_counter()
        backend_sim.reset(backend_seed)
        reset_time += time.perf_counter() - before
        backend_sim.simulate_raw(length * substeps)
    raw_time = time.perf_counter() - start
    env.close()
    sim_steps = done_steps * substeps
    return {
        "backend": backend,
        "scenario": scenario,
        "decision_steps": done_steps,
        "episodes": len(episodes),
        "env_steps_per_s": done_steps / env_time,
        "raw_sim_steps_per_s": sim_steps / raw_time,
        "raw_decision_steps_per_s": done_steps / raw_time,
        "sim_steps_per_decision": substeps,
        "env_over_raw": env_time / raw_time,
        "reset_ms": reset_time / len(episodes) * 1e3,  # the backend's reset alone (restart, warm-up, the ego's entry)
    }


def _saturated_transitions(learner, count: int, rows: int, n_features: int, seed: int = 0) -> None:
    """Fills the replay buffer with graphs shaped like a saturated intersection's (the first
    release's 15 kept HVs: 8-15 present vehicles, about 30 directed edges each)."""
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
    synthetic graphs of 8-15 present vehicles instead, as the first release's kept HVs."""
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
    for name in models:
        config = make_train_config(name, {}, {"learner.batch_size": batch_size})
        learner = DQNLearner(config.model, config.learner, config.causal, rows=rows, seed=0, n_features=n_features)
        if saturated:
            _saturated_transitions(learner, 1000, rows, n_features)
        for obs, action, reward, next_obs, terminated in transitions:
            learner.buffer.add(obs, action, reward, next_obs, terminated, learner.config.gamma)
        present = learner.buffer.features[: learner.buffer.size, :, 0].sum(1)  # (size,) present rows per graph
        update_ms[name] = _time_updates(learner, batch_size, repeats)
        if pyg and not config.model.causal:
            from cgrl_sumo.experiments.pyg_baseline import PyGQNetwork

            learner.q_online = PyGQNetwork(config.model, in_features=n_features)
            learner.q_target = PyGQNetwork(config.model, in_features=n_features)
            learner.q_target.load_state_dict(learner.q_online.state_dict())
            learner.optimizer = torch.optim.Adam(learner.q_online.parameters(), lr=config.learner.lr, fused=True)
            pyg_update_ms[name] = _time_updates(learner, batch_size, max(10, repeats // 3))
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


def bench_cell(model: str = "gcn-gat-d3qn", scenario: str = "left", episodes: int = 100, eval_episodes: int = 200,
               seed: int = 0, settings: dict | None = None, env_steps: int = 2000) -> dict:
    """Where one sweep cell's time goes, on a short cell: seconds in start-up (config, learner,
    the SUMO start), env stepping, action selection, learner updates (replay sampling
    included) and the rest of the training loop, then evaluation's env stepping and greedy
    forwards. The cell runs in a temporary folder; the timers wrap the env's ``step`` and the
    learner's ``act``/``update`` for this call only. ``settings``: config fields (``learner.lr``).
    Then :func:`bench_env` for ``env_steps`` decisions (0 skips it) in the same process, so
    the training rate can be read as a fraction of the env's own (not in ``total_s``)."""
    import tempfile
    from contextlib import ExitStack
    from pathlib import Path

    import torch

    from cgrl_sumo.learn import evaluate as evaluation
    from cgrl_sumo.learn.learner import DQNLearner
    from cgrl_sumo.learn.runs import make_train_config
    from cgrl_sumo.learn.train import Trainer
    from cgrl_sumo.mdp.env import IntersectionEnv

    seconds = {k: 0.0 for k in ("startup", "env_step", "act", "update", "train_other", "eval_env_step", "eval_forward", "eval_other")}
    counts = {"decisions": 0, "updates": 0, "eval_decisions": 0}

    def timed(owner, name: str, key: str, count: str | None = None):
        original = getattr(owner, name)

        def wrapper(*args, **kwargs):
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                seconds[key] += time.perf_counter() - start
                if count:
                    counts[count] += 1

        setattr(owner, name, wrapper)
        return lambda: setattr(owner, name, original)

    with tempfile.TemporaryDirectory() as folder, ExitStack() as restore:
        start = time.perf_counter()
        config = make_train_config(model, {"scenario": scenario, "episodes": episodes, "seed": seed, "out": folder}, settings)
        trainer = Trainer.create(config, progress=False)
        seconds["startup"] = time.perf_counter() - start
        restore.callback(timed(IntersectionEnv, "step", "env_step", "decisions"))
        restore.callback(timed(DQNLearner, "act", "act"))
        restore.callback(timed(DQNLearner, "update", "update", "updates"))
        start = time.perf_counter()
        run_dir = trainer.run()
        train_wall = time.perf_counter() - start
        seconds["train_other"] = train_wall - seconds["env_step"] - seconds["act"] - seconds["update"]
        restore.close()

        def timed_greedy(q):
            policy = greedy(q)

            def act(obs, rng):
                t = time.perf_counter()
                try:
                    return policy(obs, rng)
                finally:
                    seconds["eval_forward"] += time.perf_counter() - t

            return act

        greedy = evaluation.greedy_policy
        evaluation.greedy_policy = timed_greedy
        env_before = seconds["env_step"]
        undo_step = timed(IntersectionEnv, "step", "eval_env_step", "eval_decisions")
        try:
            start = time.perf_counter()
            evaluation.evaluate(Path(run_dir), episodes=eval_episodes, progress=False)
            eval_wall = time.perf_counter() - start
        finally:
            evaluation.greedy_policy = greedy
            undo_step()
        seconds["env_step"] = env_before
        seconds["eval_other"] = eval_wall - seconds["eval_env_step"] - seconds["eval_forward"]
    result = {"model": model, "scenario": scenario, "episodes": episodes, "eval_episodes": eval_episodes,
              "torch_threads": torch.get_num_threads(), "seconds": seconds, "counts": counts,
              "total_s": sum(seconds.values()),
              "ms_per_update": 1e3 * seconds["update"] / max(1, counts["updates"]),
              "train_decisions_per_s": counts["decisions"] / train_wall}
    if env_steps:
        env = bench_env(scenario=scenario, steps=env_steps, seed=seed)["env_steps_per_s"]
        result |= {"env_steps_per_s": env, "train_over_env": result["train_decisions_per_s"] / env}
    return result
