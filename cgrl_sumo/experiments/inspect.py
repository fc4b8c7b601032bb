"""``cgrl-sumo inspect``: one state's observed adjacency A beside CGRL's causal adjacency
A_c, drawn over the vehicles' positions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from cgrl_sumo.errors import InputError
from cgrl_sumo.learn.evaluate import greedy_policy, load_policy
from cgrl_sumo.learn.nn.layers import as_batch
from cgrl_sumo.learn.runs import run_scenario
from cgrl_sumo.mdp.env import make_env
from cgrl_sumo.mdp.graph import kinematics
from cgrl_sumo.mdp.rollout import episode_steps


def _positions(features: np.ndarray, scenario) -> np.ndarray:
    """Feature columns x, y back to metres, absent rows at the origin. Shapes: (N, F) -> (N, 2)."""
    xy = np.zeros((features.shape[0], 2))
    present = kinematics(features, scenario.graph, scenario.env)[:, :2]
    xy[: len(present)] = present  # present rows come first
    return xy


def _mask_label(config) -> str:
    """How A_c was decoded, as the figure should say it."""
    labels = {"gate": "gate(Z_c) * A, GSAT-style edge gate", "supervised": "gate(Z_c) * A, gate trained on SUMO's relevance labels",
              "paper": "sigmoid(Z_c Z_c^T) * A, the paper's mask"}
    return labels[config.causal.mask]


def _state_at(q, backend: str, scenario, episode_seed: int, step: int) -> dict:
    """The observation before decision ``step`` of the greedy policy's episode (or its last)."""
    env = make_env(backend=backend, scenario=scenario)
    obs = None
    try:
        for k, played in enumerate(episode_steps(env, greedy_policy(q), episode_seed, np.random.default_rng(0))):
            obs = played.obs  # the state before decision k
            if k == step or played.terminated or played.truncated:
                break
    finally:
        env.close()
    return obs


def inspect_state(run_dir: Path, episode_seed: int = 0, step: int = 2, out: Path | None = None) -> Path:
    """Plays the greedy policy for ``step`` decisions from ``episode_seed`` and draws A and A_c."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    run_dir = Path(run_dir)
    loaded = load_policy(run_dir)
    q, config, saved = loaded.q, loaded.config, loaded.saved
    if q.vgae is None:
        raise InputError(f"{run_dir}: model: {config.run.model} has no causal adjacency (inspect needs a cgrl run)")
    scenario = run_scenario(saved)
    obs = _state_at(q, config.run.backend, scenario, episode_seed, step)
    features, adjacency = as_batch(obs)
    with torch.no_grad():
        causal = q.vgae(features, adjacency, features[..., 0] > 0.5, sample=False)
    a = adjacency[0].numpy()
    a_c = causal.causal_adjacency[0].numpy()
    present = obs["features"][:, 0] > 0.5
    xy = _positions(obs["features"], scenario)

    fig, axes = plt.subplots(1, 2, figsize=(11, 5.2))
    for ax, matrix, title in ((axes[0], a, "observed adjacency A"), (axes[1], a_c, f"causal adjacency A_c ({_mask_label(config)})")):
        width = 2 * scenario.net.lane_width  # one lane each way
        for corner, size in (((-40, -width / 2), (80, width)), ((-width / 2, -40), (width, 80))):
            ax.add_patch(Rectangle(corner, *size, color="0.88", zorder=0))
        for i in range(len(matrix)):
            for j in range(i + 1, len(matrix)):
                if matrix[i, j] > 0:
                    ax.plot(*zip(xy[i], xy[j]), color="tab:blue", alpha=float(min(1.0, 0.15 + 0.85 * matrix[i, j])),
                            linewidth=0.5 + 3 * float(matrix[i, j]), zorder=1)
        ax.scatter(xy[present][1:, 0], xy[present][1:, 1], s=60, color="tab:gray", zorder=2, label="HVs")
        ax.scatter(xy[0, 0], xy[0, 1], s=90, color="tab:red", zorder=3, label="ego")
        for k in np.flatnonzero(present):
            ax.annotate(str(k), xy[k], textcoords="offset points", xytext=(4, 4), fontsize=7)
        ax.set(xlim=(-40, 40), ylim=(-40, 40), aspect="equal", title=title, xlabel="x [m] (east)", ylabel="y [m] (north)")
    axes[0].legend(loc="lower left", fontsize=8)
    kept = a_c[a > 0].sum() / max(a.sum(), 1.0)
    fig.suptitle(f"{run_dir.name}: episode seed {episode_seed}, decision {step}; ||A_c||1/||A||1 = {kept:.2f}")
    fig.tight_layout()
    out = Path(out) if out else run_dir / f"inspect_seed{episode_seed}_step{step}.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
