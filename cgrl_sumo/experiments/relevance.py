"""Which neighbours does a trained network single out, against what SUMO knows?

``cgrl-sumo inspect RUN --relevance`` plays the run's greedy policy on held-out episodes of
the SUMO backend and, at every decision, scores each present HV row of the observation:

- ``a_c``: CGRL's causal adjacency ``A_c[ego, j]`` (cgrl runs);
- ``attention``: the GATv2 attention of the ego on ``j``, mean over heads and both GATv2
  layers (every model with a GAT encoder, cgrl included);
- ``inverse_distance``: 1 / distance to the ego, a heuristic floor.

A row not adjacent to the ego scores 0 for ``a_c`` and ``attention``. The label is SUMO's
privileged ``info["relevant"]`` (the ego's leader and its junction foes,
:meth:`SumoBackend.relevant_ids`). Reported: the ROC AUC of each score over all present
rows and over the rows adjacent to the ego, the share of relevant rows the adjacency rule
links to the ego at all, and A_c's mean and spread over present edges.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import torch

from cgrl_sumo.errors import InputError
from cgrl_sumo.learn.runs import run_scenario
from cgrl_sumo.mdp.env import make_env
from cgrl_sumo.mdp.rollout import episode_steps, eval_episode_seed
from cgrl_sumo.stats import roc_auc

SCORES = ("a_c", "attention", "inverse_distance")


def relevance(run_dir: Path, episodes: int = 200, seed: int = 0) -> dict:
    """The relevance report of one run (SUMO backend), as a dict."""
    from cgrl_sumo.learn.evaluate import greedy_policy, load_policy

    q, config, saved, trained = load_policy(Path(run_dir))
    if config.run.backend != "sumo":
        raise InputError(f"{run_dir}: backend: relevance needs SUMO's ground truth (the run is on {config.run.backend!r})")
    gat_layers = [layer for name in ("gat_a", "gat_b") if (layer := getattr(q.encoder, name, None)) is not None]
    for layer in gat_layers:
        layer.keep_attention = True
    env = make_env(backend="sumo", scenario=run_scenario(saved), relevance=True)
    scores: dict[str, list[float]] = {k: [] for k in SCORES}
    labels, adjacent, edge_weights = [], [], []
    policy, rng = greedy_policy(q), np.random.default_rng(seed)
    try:
        for episode in range(episodes):
            for step in episode_steps(env, policy, eval_episode_seed(seed, episode), rng):
                obs, relevant = step.obs, step.obs_info["relevant"]
                present = np.flatnonzero(obs["features"][1:, 0] > 0.5) + 1  # HV rows
                if present.size == 0:
                    continue
                features = torch.from_numpy(obs["features"])[None]
                adjacency = torch.from_numpy(obs["adjacency"])[None]
                with torch.no_grad():
                    out = q.forward_with_causal(features, adjacency)
                a = obs["adjacency"]
                if out.causal is not None:
                    a_c = out.causal.causal_adjacency[0].numpy()
                    edge_weights += list(a_c[a > 0])  # A links present rows only
                    scores["a_c"] += list(a_c[0, present])
                if gat_layers:
                    attention = np.mean([layer.last_attention[0, :, 0, :].mean(0).numpy() for layer in gat_layers], axis=0)
                    scores["attention"] += list(np.where(a[0, present] > 0, attention[present], 0.0))
                xy = obs["features"][:, 1:3] * np.array([np.ptp(config_range) / 2 for config_range in (
                    env.scenario.env.x_range, env.scenario.env.y_range)])  # back to metres (offsets cancel)
                distance = np.hypot(*(xy[present] - xy[0]).T)
                scores["inverse_distance"] += list(1.0 / np.maximum(distance, 0.1))
                labels += list(relevant[present])
                adjacent += list(a[0, present] > 0)
    finally:
        env.close()
        for layer in gat_layers:
            layer.keep_attention, layer.last_attention = False, None
    labels_a, adjacent_a = np.array(labels, dtype=bool), np.array(adjacent, dtype=bool)
    report = {
        "run": str(run_dir), "model": config.run.model, "trained_episodes": trained, "episodes": episodes, "eval_seed": seed,
        "hv_rows": int(labels_a.size), "relevant_rows": int(labels_a.sum()),
        "relevant_adjacent_pct": 100 * float(adjacent_a[labels_a].mean()) if labels_a.any() else float("nan"),
        "auc": {}, "auc_adjacent": {},
    }
    for name, values in scores.items():
        if len(values) != labels_a.size:  # the model has no such score
            continue
        values_a = np.array(values)
        report["auc"][name] = roc_auc(values_a, labels_a)
        report["auc_adjacent"][name] = roc_auc(values_a[adjacent_a], labels_a[adjacent_a])
    if edge_weights:
        report["a_c_mean"] = float(np.mean(edge_weights))
        report["a_c_std"] = float(np.std(edge_weights))
    report["_curves"] = {name: (np.array(values), labels_a) for name, values in scores.items() if len(values) == labels_a.size}
    return report


def plot_roc(report: dict, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cgrl_sumo.experiments.plot import save_figure

    fig, ax = plt.subplots(figsize=(5, 5))
    for name, (values, labels) in report["_curves"].items():
        order = np.argsort(-values, kind="mergesort")
        hits = labels[order]
        tpr = np.concatenate(([0], np.cumsum(hits) / max(hits.sum(), 1)))
        fpr = np.concatenate(([0], np.cumsum(~hits) / max((~hits).sum(), 1)))
        ax.plot(fpr, tpr, label=f"{name} (AUC {report['auc'][name]:.2f})")
    ax.plot([0, 1], [0, 1], color="grey", lw=0.8, ls="--")
    ax.set(xlabel="false positive rate", ylabel="true positive rate",
           title=f"{report['model']}: relevant HVs (SUMO's leader and junction foes)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return save_figure(fig, out, dpi=110)


def public(report: dict) -> dict:
    """The report without its curves, NaN as None (JSON)."""
    def clean(value):
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items() if not str(k).startswith("_")}
        return None if isinstance(value, float) and not math.isfinite(value) else value

    return clean(report)


def write_report(report: dict, out_json: Path) -> Path:
    text = json.dumps(public(report), indent=2)
    tmp = Path(out_json).with_name(Path(out_json).name + ".tmp")
    tmp.write_text(text)
    tmp.replace(out_json)
    return Path(out_json)
