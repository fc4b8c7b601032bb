"""A constructed task on which a causal mask either selects or does not: the probe behind
``tests/causal/test_gate.py`` and ``docs/studies/mask-collapse/constructed.py``.

The ego (row 0) is linked to every present HV of a star graph; an HV *matters* when its
heading feature (column 5, cos) is positive, and the return is the sum of the relevant HVs'
vx (column 3). The others' vx is noise of the same size, so a Q-network that fits the
return has a reason to pass messages from some neighbours and not from others. The probe
trains a CGRL Q-network on that return (plus, with ``beta > 0``, the causal objective as
configured) and reports how well ``A_c[ego, j]`` separates the two kinds of HV.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from cgrl_sumo.config import CausalConfig, ModelConfig
from cgrl_sumo.learn.causal.objective import causal_objective
from cgrl_sumo.learn.qnetwork import QNetwork
from cgrl_sumo.stats import roc_auc

ROWS = 15


def star_task(batch: int, rng: np.random.Generator) -> tuple[Tensor, Tensor, np.ndarray, Tensor]:
    """features (B, 15, 7), adjacency (B, 15, 15), relevant (B, 15) bool, return (B,)."""
    features = np.zeros((batch, ROWS, 7), np.float32)
    adjacency = np.zeros((batch, ROWS, ROWS), np.float32)
    relevant = np.zeros((batch, ROWS), bool)
    target = np.zeros(batch, np.float32)
    for b in range(batch):
        n = int(rng.integers(4, ROWS + 1))
        features[b, :n, 0] = 1
        features[b, 1:n, 1:] = rng.uniform(-1, 1, (n - 1, 6))
        features[b, 0, 5] = 1  # the ego heads along +x
        relevant[b, 1:n] = features[b, 1:n, 5] > 0
        target[b] = (features[b, 1:n, 3] * relevant[b, 1:n]).sum()
        adjacency[b, 0, 1:n] = adjacency[b, 1:n, 0] = 1
    return torch.from_numpy(features), torch.from_numpy(adjacency), relevant, torch.from_numpy(target)


def probe_mask(config: CausalConfig, beta: float = 1.0, steps: int = 300, seed: int = 0, lr: float = 1e-3) -> dict[str, float]:
    """Trains on the star task and scores A_c on 256 fresh graphs: AUC of A_c[ego, j]
    for relevant vs other HVs, the gap of their means, the spread (std) and mean of A_c
    over observed edges, the fit's MSE, and the causal latent's mean norm and spread across
    vehicles (both near 0 when Z_c has collapsed)."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    q = QNetwork(ModelConfig(causal=True), config)
    optimiser = torch.optim.Adam(q.parameters(), lr=lr)
    for _ in range(steps):
        features, adjacency, _, target = star_task(64, rng)
        out = q.forward_with_causal(features, adjacency)
        loss = (out.q[:, 0] - target).pow(2).mean()  # only Q(s, 0) carries the return
        if beta > 0:
            objective, _ = causal_objective(out.causal, out.q.detach().argmax(1), config)
            loss = loss + beta * objective
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    q.eval()
    features, adjacency, relevant, target = star_task(256, np.random.default_rng(10_000 + seed))
    with torch.no_grad():
        out = q.forward_with_causal(features, adjacency)
    ego_row = out.causal.causal_adjacency[:, 0].numpy()  # (B, 15) A_c[ego, j]
    hvs = adjacency[:, 0].numpy() > 0
    edges = out.causal.causal_adjacency.numpy()[adjacency.numpy() > 0]
    present = features[..., 0] > 0.5
    z_causal = out.causal.z_causal[present]  # (nodes, Lc)
    return {
        "auc": roc_auc(ego_row[hvs], relevant[hvs]),
        "gap": float(ego_row[hvs & relevant].mean() - ego_row[hvs & ~relevant].mean()),
        "a_c_std": float(edges.std()),
        "a_c_mean": float(edges.mean()),
        "mse": float((out.q[:, 0] - target).pow(2).mean()),
        "z_c_norm": float(z_causal.norm(dim=1).mean()),  # how far the causal latent is from 0
        "z_c_spread": float(z_causal.std(0).mean()),  # how much it varies across vehicles
    }
