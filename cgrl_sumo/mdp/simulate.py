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
