"""One episode as frames (``cgrl-sumo render``): a named policy on a scenario, or a run's
greedy policy on the scenario it was trained on (CGRL's A_c row of the ego drawn)."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from cgrl_sumo.errors import InputError
from cgrl_sumo.mdp.env import make_env
from cgrl_sumo.mdp.render import record_episode, write_animation

SUFFIXES = (".gif", ".png", ".mp4")


class EpisodeSource(NamedTuple):
    """What an episode is played with and drawn from."""

    scenario: object  # the Scenario
    backend: str
    policy: object  # (obs, rng) -> action
    label: str
    edge_weights: object  # obs -> (N,) weights of the ego's edges to draw, or None
    env_options: dict  # make_env options (an oracle run's privileged edges)


def episode_source(run: str | Path | None = None, policy: str | None = None, scenario: str = "left",
                   backend: str | None = None, overrides: dict | None = None) -> EpisodeSource:
    """A run folder's greedy policy (on the observation it was evaluated on: an oracle run's
    privileged edges, read and drawn; CGRL's A_c row drawn), or a named policy on a scenario."""
    overrides = overrides or {}
    if run is None:
        from cgrl_sumo.mdp.policies import make_policy
        from cgrl_sumo.sim.scenario import load_scenario

        name = policy or "constant"
        loaded = load_scenario(scenario).with_overrides(**overrides)
        backend = backend or "sumo"
        return EpisodeSource(loaded, backend, make_policy(name, loaded, backend), f"{name} on {scenario}", None, {})
    import torch

    from cgrl_sumo.learn.evaluate import greedy_policy, load_policy
    from cgrl_sumo.learn.nn.layers import as_batch
    from cgrl_sumo.learn.runs import privileged_env, run_scenario

    if policy:
        raise InputError("--policy: give a run folder or --policy, not both")
    loaded_policy = load_policy(Path(run))
    q = loaded_policy.q
    edge_weights = None
    if q.vgae is not None:  # draw CGRL's A_c row of the ego
        def edge_weights(obs):
            with torch.inference_mode():
                return q.forward_with_causal(*as_batch(obs)).causal.causal_adjacency[0, 0].numpy()
    played = run_scenario(loaded_policy.saved).with_overrides(**overrides)
    backend = backend or loaded_policy.config.run.backend
    options = privileged_env(loaded_policy.config, training=False)  # the oracle's edges: its policy reads them, the frames draw them
    if options["oracle_edges"] and backend != "sumo":
        raise InputError(f"--backend {backend}: {Path(run).name} uses causal.mask=oracle, SUMO's relevance (sumo backend only)")
    return EpisodeSource(played, backend, greedy_policy(q), f"{Path(run).name} (greedy)", edge_weights, options)


def render_episode(out: str | Path, run: str | Path | None = None, policy: str | None = None, scenario: str = "left",
                   backend: str | None = None, episode_seed: int = 0, overrides: dict | None = None) -> str:
    """Plays one episode (:func:`episode_source`) and writes its frames to ``out`` (.gif, .mp4,
    or .png for the last frame); returns a one-line description. ``out`` is checked first."""
    out = Path(out)
    if out.suffix.lower() not in SUFFIXES:
        raise InputError(f"--out {out}: must end in .gif, .png (the last frame) or .mp4")
    if not out.parent.is_dir():
        raise InputError(f"--out {out}: folder {out.parent} does not exist")
    source = episode_source(run, policy, scenario, backend, overrides)
    env = make_env(backend=source.backend, scenario=source.scenario, render_mode="rgb_array",
                   ego_driver="sumo" if (run is None and policy == "sumo") else "agent", **source.env_options)
    try:
        frames, info = record_episode(env, source.policy, episode_seed, np.random.default_rng(episode_seed), source.edge_weights)
    finally:
        env.close()
    write_animation(frames, out)
    outcome = "collision" if info.get("crashed") else "arrived" if info.get("arrived") else "time out"
    return f"{source.label}, episode seed {episode_seed}: {len(frames)} frames, {outcome}; wrote {out}"
