"""How fast was the ego going when it collided? Per backend, a policy's collisions by the
ego's speed at the collision, on the held-out episodes.

    python benchmarks/collision_speeds.py [--task left] [--policy gap --distance 4.5 --horizon 4]
                                          [--episodes 300] [--backends sumo highway]

A collision at (near) standstill is an HV running into an ego that has already braked: a
rule that brakes for danger cannot avoid those, however cautious. The share of such
collisions says how much of a C.R. any braking policy on the observation can remove.
"""

from __future__ import annotations

import argparse

import numpy as np

from cgrl_sumo.mdp.rollout import episode_steps, eval_episode_seed
from cgrl_sumo.mdp.simulate import policy_env

BINS = (0.0, 1.0, 3.0, 6.0, 99.0)  # [m/s] the ego's speed at the collision


def collision_speeds(backend: str, task: str, policy: str, episodes: int, **options) -> tuple[list[float], int]:
    """The ego's speed at each collision, and the episodes run."""
    chosen, env = policy_env(task, policy, backend, **options)
    rng = np.random.default_rng(0)
    speeds = []
    try:
        for i in range(episodes):
            last = None
            for step in episode_steps(env, chosen, eval_episode_seed(0, i), rng):
                last = step
            if last.info["crashed"]:
                speeds.append(float(last.info["speed"]))
    finally:
        env.close()
    return speeds, episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="left")
    parser.add_argument("--policy", default="gap")
    parser.add_argument("--distance", type=float, default=4.5, help="[m] gap: safe distance")
    parser.add_argument("--horizon", type=float, default=4.0, help="[s] gap: horizon")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--backends", nargs="+", default=["sumo", "highway"])
    args = parser.parse_args()
    options = {"safe_distance": args.distance, "horizon": args.horizon} if args.policy == "gap" else {}
    labels = [f"{a:g}-{b:g}" if b < 99 else f">= {a:g}" for a, b in zip(BINS, BINS[1:])]
    print(f"{args.policy} {options or ''} on {args.task}, {args.episodes} held-out episodes (the seeds of `evaluate --seed 0`)\n")
    print("| backend | C.R. % | collisions | " + " | ".join(f"ego at {label} m/s" for label in labels) + " |")
    print("| --- | --- | --- | " + " | ".join("---" for _ in labels) + " |")
    for backend in args.backends:
        speeds, n = collision_speeds(backend, args.task, args.policy, args.episodes, **options)
        counts, _ = np.histogram(speeds, bins=BINS)
        shares = " | ".join(f"{c} ({100 * c / max(len(speeds), 1):.0f} %)" for c in counts)
        print(f"| {backend} | {100 * len(speeds) / n:.1f} | {len(speeds)} | {shares} |", flush=True)


if __name__ == "__main__":
    main()
