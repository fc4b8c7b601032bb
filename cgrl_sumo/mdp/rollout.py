"""Running episodes with a policy and summarising them (simulate, compare, evaluate).

Seeds: training episode i of a run with seed s uses env seed ``s * 1_000_000 + i``;
evaluation episode i with evaluation seed e uses ``EVAL_SEED_BASE + e * 1_000_000 + i``.
The two ranges are disjoint for seeds below 500 (RunConfig enforces it).
"""

from __future__ import annotations

import contextlib
import gc
import math
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from cgrl_sumo.mdp.policies import Policy

EVAL_SEED_BASE = 500_000_000
SEED_STRIDE = 1_000_000


@contextlib.contextmanager
def frozen_setup():
    """For a long loop of episodes: ``gc.freeze()`` takes the objects that exist now (torch,
    SUMO, a replay buffer: ~300,000) out of the cyclic collector's passes, which the loop's
    allocations keep triggering; ``gc.unfreeze()`` after it, so a process that runs many
    loops (a test run, a notebook) can collect them again. Inside a freeze made before
    (the caller's own, or an outer loop's) it unfreezes nothing: ``gc.unfreeze()`` would
    release that one's objects too."""
    outermost = gc.get_freeze_count() == 0
    gc.freeze()
    try:
        yield
    finally:
        if outermost:
            gc.unfreeze()


def train_episode_seed(run_seed: int, episode: int) -> int:
    return run_seed * SEED_STRIDE + episode


DEMO_OFFSET = 900_000  # a run's demonstration episodes take its seeds from here on (its own episodes stay below)


def demo_episode_seed(run_seed: int, episode: int) -> int:
    """The seed of a run's demonstration episode (learner.demo_episodes): the run's own block
    of seeds, above any episode it trains on, apart from the held-out ones."""
    return run_seed * SEED_STRIDE + DEMO_OFFSET + episode


def eval_episode_seed(eval_seed: int, episode: int) -> int:
    return EVAL_SEED_BASE + eval_seed * SEED_STRIDE + episode


@dataclass(frozen=True)
class EpisodeResult:
    seed: int
    episode_return: float
    length: int  # decisions
    crashed: bool
    arrived: bool
    mean_speed: float  # [m/s] mean of the ego's speed over the episode's decisions
    crossing_time: float  # [s] ego entry to its destination edge; nan if it never got there
    wall_time: float  # [s]
    collided_with: str = ""  # the kind of road user the ego collided with (config.road_users.KINDS); "" without


class Step(NamedTuple):
    """One decision of an episode, as :func:`episode_steps` yields it."""

    obs: dict
    action: int
    reward: float
    next_obs: dict
    terminated: bool  # collision or arrival
    truncated: bool  # the episode's duration ran out (not a termination: bootstrapped)
    info: dict  # of next_obs
    obs_info: dict  # of obs (reset's info for the first step)


class LoopTimer:
    """Seconds and calls an episode loop spends in its parts (``cgrl-sumo bench cell``).

    The loops take one as ``timer`` and charge their own calls to it under a key:
    :func:`episode_steps` the policy (``act``) and the env's step (``env_step``), the trainer
    the learner's ``observe`` (``learn``: the replay and the updates due). With no timer
    (the default) nothing is timed and nothing changes."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)

    def call(self, key: str, function: Callable, *args):
        """``function(*args)``, its wall time added under ``key``."""
        start = time.perf_counter()
        try:
            return function(*args)
        finally:
            self.seconds[key] += time.perf_counter() - start
            self.calls[key] += 1


def episode_steps(env, policy: Policy, seed: int, rng: np.random.Generator, timer: LoopTimer | None = None) -> Iterator[Step]:
    """The one episode loop of the package (train, evaluate, simulate, bench, inspect):
    reset with ``seed``, then one :class:`Step` per decision until termination or
    truncation. The policy is asked lazily, so a learner may update between two steps.
    ``timer``: charges the policy's calls and the env's steps to it (:class:`LoopTimer`)."""
    obs, obs_info = env.reset(seed=seed)
    done = False
    while not done:
        if timer is None:
            action = policy(obs, rng)
            next_obs, reward, terminated, truncated, info = env.step(action)
        else:
            action = timer.call("act", policy, obs, rng)
            next_obs, reward, terminated, truncated, info = timer.call("env_step", env.step, action)
        yield Step(obs, action, float(reward), next_obs, bool(terminated), bool(truncated), info, obs_info)
        obs, obs_info, done = next_obs, info, terminated or truncated


def run_episode(env, policy: Policy, seed: int, rng: np.random.Generator, timer: LoopTimer | None = None) -> EpisodeResult:
    start = time.perf_counter()
    total, speeds, info = 0.0, [], {}
    for step in episode_steps(env, policy, seed, rng, timer):
        total += step.reward
        speeds.append(step.info["speed"])
        info = step.info
    return EpisodeResult(
        seed=seed,
        episode_return=total,
        length=len(speeds),
        crashed=bool(info["crashed"]),
        arrived=bool(info["arrived"]),
        mean_speed=float(np.mean(speeds)),
        crossing_time=math.nan if info["crossing_time"] is None else float(info["crossing_time"]),
        wall_time=time.perf_counter() - start,
        collided_with=info.get("collided_with") or "",
    )


def run_episodes(env, policy: Policy, seeds: list[int], progress: Callable[[EpisodeResult], None] | None = None,
                 timer: LoopTimer | None = None) -> list[EpisodeResult]:
    rng = np.random.default_rng(seeds[0] if seeds else 0)
    results = []
    for seed in seeds:
        results.append(run_episode(env, policy, seed, rng, timer))
        if progress:
            progress(results[-1])
    return results


def _ci95(values: np.ndarray) -> float:
    """Half-width of the normal-approximation 95% confidence interval of the mean."""
    return float(1.96 * values.std(ddof=1) / math.sqrt(len(values))) if len(values) > 1 else float("nan")


METRIC_KEYS = (
    "collision_pct", "collision_pct_ci95", "arrival_pct", "arrival_pct_ci95", "avg_reward", "avg_reward_ci95",
    "avg_speed", "avg_speed_ci95", "avg_length", "crossing_time", "steps_per_s", "collision_pct_by_type",
)


def collision_pct_by_type(results: list[EpisodeResult]) -> dict[str, float]:
    """{kind: % of the episodes whose collision was with a road user of that kind}, every
    kind of config.road_users.KINDS (their sum is the C.R.)."""
    from cgrl_sumo.config import KINDS

    n = max(len(results), 1)
    return {kind: 100 * sum(r.crashed and r.collided_with == kind for r in results) / n for kind in KINDS}


def summarize(results: list[EpisodeResult]) -> dict[str, float]:
    """The metrics of every table: rates in % (``*_pct``), with 95% CI half-widths, and the
    C.R. by the kind of road user hit (``collision_pct_by_type``)."""
    crashed = np.array([r.crashed for r in results], dtype=float)
    arrived = np.array([r.arrived for r in results], dtype=float)
    returns = np.array([r.episode_return for r in results])
    speeds = np.array([r.mean_speed for r in results])
    crossing = np.array([r.crossing_time for r in results])
    steps = sum(r.length for r in results)
    wall = sum(r.wall_time for r in results)
    crossed = crossing[~np.isnan(crossing)]
    return {
        "episodes": len(results),
        "collision_pct": 100 * float(crashed.mean()),
        "collision_pct_ci95": 100 * _ci95(crashed),
        "arrival_pct": 100 * float(arrived.mean()),
        "arrival_pct_ci95": 100 * _ci95(arrived),
        "avg_reward": float(returns.mean()),
        "avg_reward_ci95": _ci95(returns),
        "avg_speed": float(speeds.mean()),
        "avg_speed_ci95": _ci95(speeds),
        "avg_length": float(np.mean([r.length for r in results])),
        "crossing_time": float(crossed.mean()) if crossed.size else float("nan"),
        "steps_per_s": steps / wall if wall > 0 else float("nan"),
        "collision_pct_by_type": collision_pct_by_type(results),
    }
