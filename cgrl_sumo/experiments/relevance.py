"""Which neighbours does a trained network single out, against what SUMO knows?

``cgrl-sumo inspect RUN --relevance`` plays the run's greedy policy on held-out episodes of
the SUMO backend and, at every decision, scores each present HV row of the observation:

- ``a_c``: CGRL's causal adjacency ``A_c[ego, j]`` (cgrl runs; the oracle's is SUMO's labels);
- ``attention``: the GATv2 attention of the ego on ``j``, mean over heads and both GATv2
  layers (every model with a GAT encoder, cgrl included);
- ``inverse_distance``: 1 / distance to the ego, a heuristic floor.

A row not adjacent to the ego scores 0 for ``a_c`` and ``attention``. The label is SUMO's
privileged ``info["relevant"]`` (the ego's leader and its junction foes,
:meth:`SumoBackend.relevant_ids`). Reported: the ROC AUC of each score over all present
rows and over the rows adjacent to the ego, the share of relevant rows the adjacency rule
links to the ego at all, A_c's mean and spread over present edges, and A_c on the ego's own
edges alone (the row the supervised gate is trained on): its mean on relevant and on other
HVs, its spread, and the spread of the labels there (what a perfect gate's would be).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from cgrl_sumo.errors import InputError
from cgrl_sumo.files import json_clean, write_json
from cgrl_sumo.learn.nn.layers import as_batch
from cgrl_sumo.learn.runs import privileged_env, run_scenario
from cgrl_sumo.mdp.env import make_env
from cgrl_sumo.mdp.graph import kinematics
from cgrl_sumo.mdp.rollout import episode_steps, eval_episode_seed
from cgrl_sumo.stats import roc_auc

SCORES = ("a_c", "attention", "inverse_distance")


class _Rows:
    """What :func:`relevance` collects per HV row of every decision."""

    def __init__(self):
        self.scores: dict[str, list[float]] = {k: [] for k in SCORES}
        self.labels: list[bool] = []  # SUMO says the HV constrains the ego
        self.adjacent: list[bool] = []  # the HV has an edge to the ego in A
        self.edge_weights: list[float] = []  # A_c on every observed edge


def relevance(run_dir: Path, episodes: int = 200, seed: int = 0) -> dict:
    """The relevance report of one run (SUMO backend), as a dict."""
    from cgrl_sumo.learn.evaluate import load_policy

    loaded = load_policy(Path(run_dir))
    if loaded.config.run.backend != "sumo":
        raise InputError(f"{run_dir}: backend: relevance needs SUMO's ground truth (the run is on {loaded.config.run.backend!r})")
    rows = _collect_rows(loaded, episodes, seed)
    labels, adjacent = np.array(rows.labels, dtype=bool), np.array(rows.adjacent, dtype=bool)
    report = {
        "run": str(run_dir), "model": loaded.config.run.model, "trained_episodes": loaded.episode, "episodes": episodes,
        "eval_seed": seed, "hv_rows": int(labels.size), "relevant_rows": int(labels.sum()),
        "relevant_adjacent_pct": 100 * float(adjacent[labels].mean()) if labels.any() else float("nan"),
        "auc": {}, "auc_adjacent": {},
    }
    curves = {name: np.array(values) for name, values in rows.scores.items() if len(values) == labels.size}  # the model's scores
    for name, values in curves.items():
        report["auc"][name] = roc_auc(values, labels)
        report["auc_adjacent"][name] = roc_auc(values[adjacent], labels[adjacent])
    if rows.edge_weights:
        report["a_c_mean"] = float(np.mean(rows.edge_weights))
        report["a_c_std"] = float(np.std(rows.edge_weights))
    if "a_c" in curves and adjacent.any():  # the ego's edges: the adjacent rows' A_c[ego, j]
        weights, relevant = curves["a_c"][adjacent], labels[adjacent]
        report["a_c_ego"] = {
            "edges": int(weights.size), "relevant_pct": 100 * float(relevant.mean()),
            "relevant_mean": float(weights[relevant].mean()) if relevant.any() else float("nan"),
            "other_mean": float(weights[~relevant].mean()) if (~relevant).any() else float("nan"),
            "std": float(weights.std()), "label_std": float(relevant.std()),
        }
    report["_curves"] = {name: (values, labels) for name, values in curves.items()}
    return report


def _collect_rows(loaded, episodes: int, seed: int) -> _Rows:
    """Plays the greedy policy on the held-out seeds and scores every HV row of every decision."""
    from cgrl_sumo.learn.evaluate import greedy_policy

    q = loaded.q
    gat_layers = [layer for name in ("gat_a", "gat_b") if (layer := getattr(q.encoder, name, None)) is not None]
    for layer in gat_layers:
        layer.record_attention(True)
    env = make_env(backend="sumo", scenario=run_scenario(loaded.saved), **(privileged_env(loaded.config, training=False) | {"relevance": True}))
    rows, policy, rng = _Rows(), greedy_policy(q), np.random.default_rng(seed)
    oracle = privileged_env(loaded.config, training=False)["oracle_edges"]
    try:
        for episode in range(episodes):
            for step in episode_steps(env, policy, eval_episode_seed(seed, episode), rng):
                obs, relevant = step.obs, step.obs_info["relevant"]
                present = np.flatnonzero(obs["features"][1:, 0] > 0.5) + 1  # HV rows
                if present.size == 0:
                    continue
                with torch.no_grad():
                    out = q.forward_with_causal(*as_batch(obs))
                a = obs["adjacency"]
                a_c = out.causal.causal_adjacency[0].numpy() if out.causal is not None else a if oracle else None
                if a_c is not None:  # the oracle's A_c is its (privileged) adjacency
                    rows.edge_weights += list(a_c[a > 0])  # A links present rows only
                    rows.scores["a_c"] += list(a_c[0, present])
                if gat_layers:
                    attention = np.mean([layer.last_attention[0, :, 0, :].mean(0).numpy() for layer in gat_layers], axis=0)
                    rows.scores["attention"] += list(np.where(a[0, present] > 0, attention[present], 0.0))
                xy = kinematics(obs["features"], env.scenario.graph, env.scenario.env)[:, :2]  # present rows, metres
                distance = np.hypot(*(xy[present] - xy[0]).T)  # present rows come first
                rows.scores["inverse_distance"] += list(1.0 / np.maximum(distance, 0.1))
                rows.labels += list(relevant[present])
                rows.adjacent += list(a[0, present] > 0)
    finally:
        env.close()
        for layer in gat_layers:
            layer.record_attention(False)
    return rows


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
    """The report without its curves (keys starting with _), NaN as None (JSON)."""
    def without_curves(value):
        if isinstance(value, dict):
            return {k: without_curves(v) for k, v in value.items() if not str(k).startswith("_")}
        return value

    return json_clean(without_curves(report))


def write_report(report: dict, out_json: Path) -> Path:
    return write_json(out_json, public(report))


def inspect_relevance(run_dir: Path, episodes: int = 200, seed: int = 0, out: Path | None = None) -> tuple[dict, Path]:
    """``inspect --relevance``: the report of :func:`relevance`, its ROC figure at ``out``
    (default ``RUN_DIR/relevance.png``) and its JSON beside it; returns (report, figure path).
    ``out`` must be a PNG path; it is checked before any episode runs."""
    out = Path(out) if out else Path(run_dir) / "relevance.png"
    if out.suffix != ".png":
        raise InputError(f"--out {out}: must be a .png path (the JSON goes beside it)")
    report = relevance(Path(run_dir), episodes=episodes, seed=seed)
    plot_roc(report, out)
    write_report(report, out.with_suffix(".json"))
    return report, out


def format_report(report: dict) -> str:
    """The relevance report as lines: each score's AUC, A_c's mean and spread."""
    lines = [f"{report['model']}: {report['hv_rows']} HV rows over {report['episodes']} episodes, "
             f"{report['relevant_rows']} relevant (SUMO), {report['relevant_adjacent_pct']:.1f} % of them adjacent to the ego"]
    for name, auc in report["auc"].items():
        lines.append(f"  AUC {name:>16}: {auc:.3f} (adjacent rows only: {report['auc_adjacent'][name]:.3f})")
    if "a_c_mean" in report:
        lines.append(f"  A_c over present edges: mean {report['a_c_mean']:.3f}, std {report['a_c_std']:.3f}")
    if "a_c_ego" in report:
        ego = report["a_c_ego"]
        lines.append(f"  A_c on the ego's {ego['edges']} edges ({ego['relevant_pct']:.1f} % relevant): relevant "
                     f"{ego['relevant_mean']:.3f}, other {ego['other_mean']:.3f}, std {ego['std']:.3f} (the labels' {ego['label_std']:.3f})")
    return "\n".join(lines)
