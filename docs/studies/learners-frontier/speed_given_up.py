"""Where does a learner give up its speed? Per trained run, its held-out episodes split by
what `constant` (full speed, never brakes) does on the same episode: on the episodes where
`constant` crosses safely, any speed below its 9 m/s was given up for nothing; on those where
`constant` collides, braking was needed.

    python docs/studies/learners-frontier/speed_given_up.py RUN [RUN ...] [--episodes 2000] [--gap 3/4 --gap 4.5/4]

Prints one markdown row per run: the share of episodes `constant` survives, the learner's
C.R. and A.V. on each part, and the corner it would reach if it drove `constant`'s speed on
the safe part and kept its own driving on the rest (an episode-level bound: telling the two
parts apart at the first decision is the prediction the learner has to make). The traffic of
an episode is the same for both drivers until the ego's driving changes what the HVs do.
``--gap D/H`` adds the `gap` rule at that safe distance [m] and horizon [s] on each run's task,
as a braking driver to compare with.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from cgrl_sumo.learn.evaluate import load_policy, run_seeds
from cgrl_sumo.learn.runs import run_scenario
from cgrl_sumo.mdp.rollout import eval_episode_seed, run_episodes
from cgrl_sumo.mdp.simulate import policy_env


def _outcomes(results) -> tuple[np.ndarray, np.ndarray]:
    return np.array([r.crashed for r in results]), np.array([r.mean_speed for r in results])


def policy_outcomes(scenario, seeds: list[int], policy: str = "constant", **options) -> tuple[np.ndarray, np.ndarray]:
    chosen, env = policy_env(scenario, policy, **options)
    try:
        return _outcomes(run_episodes(env, chosen, seeds))
    finally:
        env.close()


def learner_outcomes(run_dir: Path, seeds: list[int]) -> tuple[np.ndarray, np.ndarray, object]:
    policy = load_policy(run_dir)
    scenario = run_scenario(policy.saved)
    return (*_outcomes(run_seeds(policy, "sumo", seeds, scenario)), scenario)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders (trained on SUMO)")
    parser.add_argument("--episodes", type=int, default=2000, help="held-out episodes (the seeds of evaluate --seed 0)")
    parser.add_argument("--gap", action="append", default=[], metavar="D/H", help="also the gap rule at D m / H s")
    args = parser.parse_args()
    rules = [tuple(float(v) for v in item.split("/")) for item in args.gap]
    seeds = [eval_episode_seed(0, i) for i in range(args.episodes)]
    references: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    print("| run | task | episodes | `constant` safe % | learner C.R. % | A.V. m/s | on `constant`-safe: C.R. % | A.V. m/s "
          "| on `constant`-colliding: C.R. % | A.V. m/s | with `constant`'s speed where it is safe: C.R. % | A.V. m/s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    rows, done = [], set()
    for run_dir in args.runs:
        crashed, speed, scenario = learner_outcomes(run_dir, seeds)
        rows.append((run_dir.name, crashed, speed, scenario))
        if rules and scenario.path not in done:
            done.add(scenario.path)
            for distance, horizon in rules:
                rows.append((f"gap {distance:g} m / {horizon:g} s",
                             *policy_outcomes(scenario, seeds, "gap", safe_distance=distance, horizon=horizon), scenario))
    for name, crashed, speed, scenario in rows:
        key = str(scenario.path)
        if key not in references:
            references[key] = policy_outcomes(scenario, seeds)
        c_crashed, c_speed = references[key]
        safe = ~c_crashed
        bound_crashed = np.where(safe, False, crashed)
        bound_speed = np.where(safe, c_speed, speed)
        part = lambda values, where: float(values[where].mean()) if where.any() else float("nan")  # noqa: E731
        print(f"| {name} | {scenario.task} | {len(seeds)} | {100 * safe.mean():.1f} | {100 * crashed.mean():.2f} | "
              f"{speed.mean():.2f} | {100 * part(crashed, safe):.2f} | {part(speed, safe):.2f} | "
              f"{100 * part(crashed, ~safe):.2f} | {part(speed, ~safe):.2f} | {100 * bound_crashed.mean():.2f} | "
              f"{bound_speed.mean():.2f} |", flush=True)


if __name__ == "__main__":
    main()
