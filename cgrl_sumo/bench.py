"""Benchmarks anyone can rerun: ``cgrl-sumo bench env`` and ``cgrl-sumo bench learner``.

Speed is measured here, never asserted in tests.
"""

from __future__ import annotations

import time

import numpy as np

from cgrl_sumo.env import make_env
from cgrl_sumo.rollout import scripted_policy


def bench_env(backend: str = "sumo", scenario: str = "left", steps: int = 2000, seed: int = 0) -> dict:
    """Env decision steps/s under a random policy, beside raw stepping of the same episodes.

    The raw pass restarts the same simulations (same seeds, so the same traffic) and runs
    as many simulator steps with no observation, graph, reward or ego control around
    them. Both passes include the resets.
    """
    env = make_env(backend=backend, scenario=scenario)
    policy, rng = scripted_policy("random"), np.random.default_rng(seed)
    episodes: list[tuple[int, int]] = []  # (backend seed, decisions)
    done_steps, episode = 0, 0
    start = time.perf_counter()
    while done_steps < steps:
        obs, _ = env.reset(seed=seed * 1_000_000 + episode)
        length, done = 0, False
        while not done:
            obs, _, terminated, truncated, _ = env.step(policy(obs, rng))
            length += 1
            done = terminated or truncated
        episodes.append((env.backend_seed, length))
        done_steps += length
        episode += 1
    env_time = time.perf_counter() - start

    substeps = env.scenario.env.substeps
    backend_sim = env.backend
    start = time.perf_counter()
    for backend_seed, length in episodes:
        backend_sim.reset(backend_seed)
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
    }
