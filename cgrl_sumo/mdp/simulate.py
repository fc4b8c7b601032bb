"""The general policy runner: a named scripted or reference policy on a scenario, over
training or held-out seeds, summarised (``cgrl-sumo simulate``, the sweep's reference cells,
the calibration)."""

from __future__ import annotations

from cgrl_sumo.mdp.env import make_env
from cgrl_sumo.mdp.policies import ego_driver, make_policy
from cgrl_sumo.mdp.rollout import eval_episode_seed, run_episodes, summarize, train_episode_seed
from cgrl_sumo.sim.scenario import Scenario, load_scenario


def policy_env(scenario: str | Scenario, policy: str, backend: str = "sumo", overrides: dict | None = None,
               gui: bool = False, **options):
    """A named policy and the env it drives (with the ego driver it needs): (policy, env).
    ``options`` go to the policy (``gap``: ``horizon``, ``safe_distance``)."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if overrides:
        scenario = scenario.with_overrides(**overrides)
    chosen = make_policy(policy, scenario, backend, **options)
    return chosen, make_env(backend=backend, scenario=scenario, gui=gui, ego_driver=ego_driver(policy))


def simulate_policy(scenario: str | Scenario, policy: str, episodes: int, seed: int = 0, backend: str = "sumo",
                    overrides: dict | None = None, heldout: bool = False, gui: bool = False, **options) -> dict:
    """``summarize`` of a policy's episodes; ``heldout`` uses the seeds of ``evaluate --seed``;
    ``options`` go to the policy (``gap``: ``horizon``, ``safe_distance``)."""
    chosen, env = policy_env(scenario, policy, backend, overrides, gui, **options)
    seed_of = eval_episode_seed if heldout else train_episode_seed
    try:
        results = run_episodes(env, chosen, [seed_of(seed, i) for i in range(episodes)])
    finally:
        env.close()
    return summarize(results)


def try_episodes(scenario: str | Scenario, episodes: int = 1) -> None:
    """An episode of each reference driver on a scenario: InputError where one cannot run
    (SUMO refuses to insert the ego, say): ``cgrl-sumo scenario``'s check of what it writes."""
    for policy in ("constant", "gap", "sumo"):
        simulate_policy(scenario, policy, episodes)


def format_summary(summary: dict) -> str:
    """A :func:`simulate_policy` summary as aligned lines: rates with their 95 % CIs."""
    rows = [
        ("episodes", f"{summary['episodes']}"),
        ("collision rate", f"{summary['collision_pct']:.1f} % +- {summary['collision_pct_ci95']:.1f}"),
        ("arrival rate", f"{summary['arrival_pct']:.1f} % +- {summary['arrival_pct_ci95']:.1f}"),
        ("mean return", f"{summary['avg_reward']:.3f} +- {summary['avg_reward_ci95']:.3f}"),
        ("mean ego speed", f"{summary['avg_speed']:.2f} m/s"),
        ("mean length", f"{summary['avg_length']:.2f} decisions"),
        ("crossing time", f"{summary['crossing_time']:.2f} s"),
        ("C.R. by type", "  ".join(f"{kind} {pct:.1f} %" for kind, pct in summary["collision_pct_by_type"].items())),
        ("env steps/s", f"{summary['steps_per_s']:.0f}"),
    ]
    return "\n".join(f"{name:>16}  {value}" for name, value in rows)


COMPARED = ("collision_pct", "arrival_pct", "avg_reward", "avg_speed", "avg_length", "episodes", "crossing_time", "steps_per_s")


def compare_backends(scenario: str, policy: str, episodes: int, seed: int = 0, overrides: dict | None = None) -> dict:
    """The same scripted policy on the same seeds on SUMO and highway-env: each backend's
    :data:`COMPARED` figures, and SUMO's env steps/s over highway-env's (``speed_ratio``)."""
    from cgrl_sumo.errors import InputError

    if policy == "sumo":
        raise InputError("--policy sumo: SUMO's own driver has no highway-env counterpart; compare a scripted policy")
    results = {}
    for backend in ("sumo", "highway"):
        summary = simulate_policy(scenario, policy, episodes, seed, backend, overrides)
        results[backend] = {k: summary[k] for k in COMPARED}
    return results | {"speed_ratio": results["sumo"]["steps_per_s"] / results["highway"]["steps_per_s"]}


def format_comparison(results: dict) -> str:
    """:func:`compare_backends`' figures as a two-column table."""
    labels = {"collision_pct": "collision rate [%]", "arrival_pct": "arrival rate [%]", "avg_reward": "mean return",
              "avg_speed": "mean ego speed [m/s]", "avg_length": "mean length [decisions]", "episodes": "episodes",
              "crossing_time": "crossing time [s]", "steps_per_s": "env steps/s"}
    lines = [f"{'':>24}  {'sumo':>10}  {'highway':>10}"]
    lines += [f"{labels[k]:>24}  {results['sumo'][k]:10.3f}  {results['highway'][k]:10.3f}" for k in COMPARED]
    lines.append(f"SUMO / highway-env steps per second: {results['speed_ratio']:.1f}x")
    return "\n".join(lines)
