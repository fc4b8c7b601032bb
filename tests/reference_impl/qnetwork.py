"""The graph Q-network: encoder (GCN, GAT or GCN-GAT), masked mean pooling, two FC layers,
plain or dueling head (paper IV-B, V-B2). CGRL is the GCN-GAT network whose encoder runs
on the causal adjacency of :class:`~cgrl_sumo.learn.causal.vgae.CausalVGAE`.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor, nn

from reference_impl.vgae import CausalOutputs, CausalVGAE
from cgrl_sumo.config import CausalConfig, ModelConfig
from reference_impl.layers import (
    DenseGATv2Conv,
    DenseGCN2Conv,
    DenseGCNConv,
    attention_pairs,
    masked_mean,
    node_weights,
    normalized_adjacency,
)


class GraphEncoder(nn.Module):
    """Node embeddings of one graph batch, by encoder kind.

    - ``gcn``: GCN -> ReLU+LayerNorm -> GCN.
    - ``gat``: GATv2 -> ReLU+LayerNorm -> GATv2 (heads concatenated).
    - ``gcn-gat`` (paper): GCNII -> ReLU+LayerNorm -> GCNII -> GATv2 -> ReLU+LayerNorm -> GATv2.

    All start from a linear projection of the 7 input features to ``hidden`` (GCNII needs
    x0 at the width of x).

    Shapes: features (B, N, 7), adjacency (B, N, N), mask (B, N) -> (B, N, hidden)
    """

    def __init__(self, config: ModelConfig, in_features: int = 7):
        super().__init__()
        self.kind = config.encoder
        H, heads = config.hidden, config.heads
        self.project = nn.Linear(in_features, H)
        self.norm_a = nn.LayerNorm(H)
        if self.kind == "gcn":
            self.conv_a, self.conv_b = DenseGCNConv(H, H), DenseGCNConv(H, H)
        if self.kind == "gcn-gat":
            self.conv_a = DenseGCN2Conv(H, config.gcnii_alpha, config.gcnii_lambda, layer=1)
            self.conv_b = DenseGCN2Conv(H, config.gcnii_alpha, config.gcnii_lambda, layer=2)
        if self.kind in ("gat", "gcn-gat"):
            self.gat_a = DenseGATv2Conv(H, H // heads, heads)
            self.gat_b = DenseGATv2Conv(H, H // heads, heads)
        if self.kind == "gcn-gat":
            self.norm_b = nn.LayerNorm(H)

    def forward(self, features: Tensor, adjacency: Tensor, mask: Tensor) -> Tensor:
        m = node_weights(mask, features.dtype)  # (B, N, 1), converted once for every layer
        x = self.project(features) * m  # (B, N, H)
        if self.kind == "gcn":
            norm = normalized_adjacency(adjacency)
            x = self.norm_a(torch.relu(self.conv_a(x, norm, m))) * m
            return self.conv_b(x, norm, m)
        pairs = attention_pairs(adjacency)  # shared by both GATv2 layers
        if self.kind == "gat":
            x = self.norm_a(torch.relu(self.gat_a(x, adjacency, m, pairs))) * m
            return self.gat_b(x, adjacency, m, pairs)
        norm = normalized_adjacency(adjacency)
        x0 = x
        x = self.norm_a(torch.relu(self.conv_a(x, x0, norm, m))) * m
        x = self.conv_b(x, x0, norm, m)
        x = self.norm_b(torch.relu(self.gat_a(x, adjacency, m, pairs))) * m
        return self.gat_b(x, adjacency, m, pairs)


class QOutputs(NamedTuple):
    """Q-values and, for CGRL, what its objective needs from the same forward pass."""

    q: Tensor  # (B, n_actions)
    causal: CausalOutputs | None  # None for the six baselines


class QHead(nn.Module):
    """Two fully connected layers with ReLU, then a plain or dueling head (paper eq. 14).

    Shapes: graph embedding (B, hidden), or (B, 2 hidden) with the ego-mean readout -> Q (B, n_actions)
    """

    def __init__(self, config: ModelConfig, n_actions: int = 3):
        super().__init__()
        self.dueling = config.dueling
        F_ = config.fc_hidden
        width = config.hidden * (2 if config.readout == "ego-mean" else 1)
        self.fc = nn.Sequential(nn.Linear(width, F_), nn.ReLU(), nn.Linear(F_, F_), nn.ReLU())
        if config.dueling:
            self.value, self.advantage = nn.Linear(F_, 1), nn.Linear(F_, n_actions)
        else:
            self.head = nn.Linear(F_, n_actions)

    def forward(self, embedding: Tensor) -> Tensor:
        latent = self.fc(embedding)  # (B, F)
        if not self.dueling:
            return self.head(latent)
        advantage = self.advantage(latent)  # (B, A)
        return self.value(latent) + advantage - advantage.mean(1, keepdim=True)  # Q = V + A - mean_a A


class QNetwork(nn.Module):
    """Q(s, .) for the three actions from the graph observation.

    ``forward`` returns Q of shape (B, n_actions); ``forward_with_causal`` returns
    :class:`QOutputs`, Q plus the :class:`CausalOutputs` of a CGRL network (None for the
    others), each method one return type. The causal adjacency is decoded from the VGAE's
    posterior mean, in training and evaluation alike; the reparameterised sample (training
    mode only) enters the ELBO.

    Shapes: features (B, N, 7), adjacency (B, N, N) -> (B, n_actions)
    """

    def __init__(self, config: ModelConfig, causal: CausalConfig | None = None, in_features: int = 7, n_actions: int = 3):
        super().__init__()
        self.config = config
        self.vgae = None
        if config.causal:
            self.vgae = CausalVGAE(in_features, causal or CausalConfig())
        self.encoder = GraphEncoder(config, in_features)
        self.head = QHead(config, n_actions)

    def forward(self, features: Tensor, adjacency: Tensor) -> Tensor:
        return self.forward_with_causal(features, adjacency).q

    def forward_with_causal(self, features: Tensor, adjacency: Tensor) -> QOutputs:
        mask = features[..., 0] > 0.5  # (B, N) presence column
        causal = None
        if self.vgae is not None:
            causal = self.vgae(features, adjacency, mask, sample=self.training)
            adjacency = causal.causal_adjacency
        nodes = self.encoder(features, adjacency, mask)  # (B, N, H)
        embedding = masked_mean(nodes, mask)  # (B, H)
        if self.config.readout == "ego-mean":
            embedding = torch.cat([nodes[:, 0], embedding], dim=1)  # (B, 2H): row 0 is the ego
        q = self.head(embedding)  # (B, A)
        return QOutputs(q, causal)
