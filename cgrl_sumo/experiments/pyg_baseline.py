"""The same Q-network built from PyTorch Geometric's sparse layers (``bench learner``'s
baseline; needs the ``dev`` extra). Dense batches are converted to a PyG edge list with
vectorised ops, which is the cheapest way PyG can be fed, so the comparison favours PyG."""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch_geometric.nn import GATv2Conv, GCN2Conv, GCNConv, global_mean_pool

from cgrl_sumo.config import ModelConfig
from cgrl_sumo.learn.qnetwork import QHead, QOutputs


def dense_to_sparse(features: Tensor, adjacency: Tensor):
    """Present nodes and their edges as one PyG batch: (x, edge_index, batch)."""
    B, N, _ = features.shape
    mask = features[..., 0] > 0.5  # (B, N)
    new_index = torch.full((B, N), -1, dtype=torch.long)
    new_index[mask] = torch.arange(int(mask.sum()))
    b, i, j = adjacency.nonzero(as_tuple=True)
    edge_index = torch.stack([new_index[b, j], new_index[b, i]])  # source -> target
    batch = torch.arange(B).unsqueeze(1).expand(B, N)[mask]
    return features[mask], edge_index, batch


class PyGQNetwork(nn.Module):
    def __init__(self, config: ModelConfig, in_features: int = 7, n_actions: int = 3):
        super().__init__()
        self.config, H, heads = config, config.hidden, config.heads
        self.project = nn.Linear(in_features, H)
        self.norm_a = nn.LayerNorm(H)
        if config.encoder == "gcn":
            self.conv_a, self.conv_b = GCNConv(H, H), GCNConv(H, H)
        if config.encoder == "gcn-gat":
            self.conv_a = GCN2Conv(H, config.gcnii_alpha, config.gcnii_lambda, layer=1)
            self.conv_b = GCN2Conv(H, config.gcnii_alpha, config.gcnii_lambda, layer=2)
            self.norm_b = nn.LayerNorm(H)
        if config.encoder in ("gat", "gcn-gat"):
            self.gat_a, self.gat_b = GATv2Conv(H, H // heads, heads), GATv2Conv(H, H // heads, heads)
        self.head = QHead(config, n_actions)

    def forward(self, features: Tensor, adjacency: Tensor, sample: bool | int | None = None) -> Tensor:
        return self.forward_with_causal(features, adjacency).q

    def forward_with_causal(self, features: Tensor, adjacency: Tensor, sample: bool | int | None = None,
                            rows: int | None = None) -> QOutputs:
        """``sample`` and ``rows`` are accepted for the learner's calls and unused (no causal module)."""
        x, edge_index, batch = dense_to_sparse(features, adjacency)
        x = self.project(x)
        kind = self.config.encoder
        if kind == "gcn":
            x = self.conv_b(self.norm_a(torch.relu(self.conv_a(x, edge_index))), edge_index)
        elif kind == "gat":
            x = self.gat_b(self.norm_a(torch.relu(self.gat_a(x, edge_index))), edge_index)
        else:
            x0 = x
            x = self.norm_a(torch.relu(self.conv_a(x, x0, edge_index)))
            x = self.conv_b(x, x0, edge_index)
            x = self.norm_b(torch.relu(self.gat_a(x, edge_index)))
            x = self.gat_b(x, edge_index)
        embedding = global_mean_pool(x, batch, size=features.shape[0])  # (B, H)
        if self.config.readout == "ego-mean":  # row 0 (the ego, always present) is each graph's first packed node
            counts = (features[..., 0] > 0.5).sum(1)
            embedding = torch.cat([x[counts.cumsum(0) - counts], embedding], dim=1)  # (B, 2H)
        return QOutputs(self.head(embedding), None)

    def training_forward(self, features: Tensor, adjacency: Tensor, rows: int | None = None,
                         relevant: Tensor | None = None) -> tuple[Tensor, None, dict]:
        """The learner's forward on s (:meth:`QNetwork.training_forward`): Q, no causal objective."""
        return self.forward_with_causal(features, adjacency).q, None, {}
