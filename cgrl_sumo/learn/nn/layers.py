"""Dense batched graph layers for small padded graphs.

Graphs here have at most 15 nodes, so one batch of B graphs is a dense ``(B, N, F)``
feature tensor, a ``(B, N, N)`` adjacency (binary, or weighted for CGRL's causal
adjacency) and a ``(B, N)`` presence mask. Dense batched matmuls beat sparse message
passing by 3-10x at this size (see ``cgrl-sumo bench learner``); each layer is checked
numerically against its PyTorch Geometric counterpart in ``tests/nn/``.

Conventions: adjacencies carry no self-loops (layers add them); absent nodes have no
edges, so present nodes never read from them; a layer given a mask zeroes the outputs of
absent nodes. Masks are (B, N) bool or, precomputed once per forward, (B, N, 1) float
(:func:`node_weights`); ``mask=None`` skips the zeroing, which a stack of layers needs only
once, at its end, since no present node reads an absent one.

Speed: a learner update runs a few thousand small ops, so each layer is written in as few
as the maths allows (fused products, ``baddbmm`` for residuals, one softmax per
attention layer); ``cgrl-sumo bench learner`` measures it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from cgrl_sumo.learn.nn.fused import FusedGATv2, fused_usable


def as_batch(obs: dict) -> tuple[Tensor, Tensor]:
    """An env observation as a batch of one graph, without copying: features (1, N, F),
    adjacency (1, N, N) views of the observation's arrays."""
    return torch.from_numpy(obs["features"])[None], torch.from_numpy(obs["adjacency"])[None]


def normalized_adjacency(adjacency: Tensor) -> Tensor:
    """Ã = D^-1/2 (A + I) D^-1/2 with D_ii = sum_j (A + I)_ij (Kipf & Welling, eq. 2).

    Works for weighted A (PyG's ``gcn_norm`` with ``edge_weight``). Every node gets its
    self-loop, absent ones too, so no degree is zero.

    Shapes: adjacency (B, N, N) -> (B, N, N).
    """
    N = adjacency.shape[-1]
    eye = torch.eye(N, dtype=adjacency.dtype, device=adjacency.device)
    a_hat = adjacency + eye  # (B, N, N)
    d_inv_sqrt = a_hat.sum(-1).rsqrt()  # (B, N)
    return d_inv_sqrt.unsqueeze(-1) * a_hat * d_inv_sqrt.unsqueeze(-2)


def node_weights(mask: Tensor, dtype: torch.dtype) -> Tensor:
    """A presence mask as float weights: (B, N) bool -> (B, N, 1). A (B, N, 1) float mask
    passes through, so a network converts it once and hands it to every layer."""
    return mask if mask.dim() == 3 else mask.unsqueeze(-1).to(dtype)


def masked_mean(x: Tensor, mask: Tensor) -> Tensor:
    """Mean over present nodes (paper eq. 13, restricted to the graph's vehicles).

    Shapes: x (B, N, F), mask (B, N) -> (B, F). A graph with no present node gives 0.
    """
    weights = node_weights(mask, x.dtype)  # (B, N, 1)
    return (weights.transpose(1, 2) @ x).squeeze(1) / weights.sum(1).clamp(min=1.0)


class DenseGCNConv(nn.Module):
    r"""Graph convolution of `Kipf & Welling (2017) <https://arxiv.org/abs/1609.02907>`_,
    batched and dense.

    .. math::
        X' = \tilde{A} X W^\top + b, \qquad \tilde{A} = D^{-1/2}(A + I)D^{-1/2}

    Matches ``torch_geometric.nn.GCNConv`` (``lin.weight`` -> ``weight``, ``bias``).

    Args:
        in_channels: input width F.
        out_channels: output width F'.
        bias: learn the additive bias b (default True).

    Shapes:
        x (B, N, F), norm_adjacency (B, N, N) from :func:`normalized_adjacency`,
        mask (B, N) or None -> (B, N, F')
    """

    def __init__(self, in_channels: int, out_channels: int, bias: bool = True):
        super().__init__()
        self.in_channels, self.out_channels = in_channels, out_channels
        self.weight = nn.Parameter(torch.empty(out_channels, in_channels))
        self.bias = nn.Parameter(torch.empty(out_channels)) if bias else None
        self.reset_parameters()

    def reset_parameters(self) -> None:
        nn.init.xavier_uniform_(self.weight)
        if self.bias is not None:
            nn.init.zeros_(self.bias)

    def forward(self, x: Tensor, norm_adjacency: Tensor, mask: Tensor | None = None) -> Tensor:
        return gcn_propagate(x, norm_adjacency, self.weight, self.bias, mask)

    def __repr__(self) -> str:
        return f"{self.__class__.__name__}({self.in_channels}, {self.out_channels})"


def gcn_propagate(x: Tensor, norm_adjacency: Tensor, weight: Tensor, bias: Tensor | None, mask: Tensor | None) -> Tensor:
    """Ã X W^T + b in two ops (one mm, one baddbmm); :class:`DenseGCNConv`'s maths, for
    layers that stack several weights into one product (the VGAE's mu and log sigma^2).

    Shapes: x (B, N, F), norm_adjacency (B, N, N), weight (F', F), bias (F',) -> (B, N, F')
    """
    projected = x @ weight.T  # (B, N, F')
    out = norm_adjacency @ projected if bias is None else torch.baddbmm(bias, norm_adjacency, projected)
    return out if mask is None else out * node_weights(mask, out.dtype)


class DenseGCN2Conv(nn.Module):
    r"""GCNII layer of `Chen et al. (2020) <https://arxiv.org/abs/2007.02133>`_ (paper eq. 9),
    batched and dense.

    .. math::
        X' = \big((1-\alpha)\tilde{A}X + \alpha X^{(0)}\big)\big((1-\beta_l) I + \beta_l W\big),
        \qquad \beta_l = \log(\lambda / l + 1)

    Matches ``torch_geometric.nn.GCN2Conv(channels, alpha, theta=lambda, layer=l,
    shared_weights=True)`` (``weight1`` -> ``weight``; no bias, as there). The identity
    mapping is folded into one matrix, (1 - beta) I + beta W, so the layer is one baddbmm
    and one mm.

    Args:
        channels: width of x and of the initial features x0.
        alpha: initial-residual fraction alpha.
        theta: lambda of the identity mapping.
        layer: depth l of this layer (1-based).

    Shapes:
        x (B, N, C), x0 (B, N, C), norm_adjacency (B, N, N), mask (B, N) or None -> (B, N, C)
    """

    def __init__(self, channels: int, alpha: float, theta: float, layer: int):
        super().__init__()
        self.channels, self.alpha, self.theta, self.layer = channels, alpha, theta, layer
        self.beta = math.log(theta / layer + 1.0)
        self.weight = nn.Parameter(torch.empty(channels, channels))
        # (1 - beta) I, cast with the module (.double()) but not in its state_dict
        self.register_buffer("kept_identity", (1.0 - self.beta) * torch.eye(channels), persistent=False)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        nn.init.xavier_uniform_(self.weight)

    def forward(self, x: Tensor, x0: Tensor, norm_adjacency: Tensor, mask: Tensor | None = None) -> Tensor:
        h = torch.baddbmm(x0, norm_adjacency, x, beta=self.alpha, alpha=1.0 - self.alpha)  # (1-a) Ã x + a x0
        mapping = torch.add(self.kept_identity, self.weight, alpha=self.beta)  # (1 - beta) I + beta W
        out = h @ mapping  # (B, N, C)
        return out if mask is None else out * node_weights(mask, out.dtype)

    def __repr__(self) -> str:
        return f"{self.__class__.__name__}({self.channels}, alpha={self.alpha}, beta={self.beta:.3f})"


class AttentionPairs(NamedTuple):
    """The (target i, source j) pairs attention is computed on: edges plus a self-loop on
    every node (absent ones too, so no softmax row is empty), flattened over the batch."""

    target: Tensor  # (E,) b * N + i
    source: Tensor  # (E,) b * N + j
    log_weight: Tensor | None  # (E,) log w_ij; None for a binary adjacency (every weight 1)
    rowptr: Tensor  # (B * N + 1,) offsets of each target's pairs (they are sorted by target)


def attention_pairs(adjacency: Tensor, weighted: bool = True) -> AttentionPairs:
    """Pairs of :class:`DenseGATv2Conv`, computed once per batch and shared by its layers
    (whatever their head count). ``weighted=False`` promises a binary adjacency and skips
    the log-weights.

    Shapes: adjacency (B, N, N) binary or weighted.
    """
    B, N, _ = adjacency.shape
    eye = torch.eye(N, dtype=torch.bool, device=adjacency.device)
    weights = adjacency.masked_fill(eye, 1.0).reshape(-1)  # self-loops of weight 1
    slot = (weights > 0).nonzero().squeeze(1)  # (E,)
    target = slot // N
    source = target - target % N + slot % N
    log_weight = torch.log(weights.index_select(0, slot).clamp(min=1e-12)) if weighted else None
    rowptr = torch.zeros(B * N + 1, dtype=torch.long, device=slot.device)
    rowptr[1:] = torch.bincount(target, minlength=B * N).cumsum(0)
    return AttentionPairs(target, source, log_weight, rowptr)


def _logit_slots(pairs: AttentionPairs, N: int, heads: int) -> Tensor:
    """Each pair's place in the pure path's (B, heads, N, W) logit tensor, per head:
    ((b * heads + h) * N + i) * W + j, from target = b N + i and source = b N + j.
    Shapes: -> (E, heads)"""
    W = logit_width(N)
    b, i, j = pairs.target // N, pairs.target % N, pairs.source % N
    per_head = torch.arange(heads, device=b.device) * (N * W)  # (heads,)
    return (b * (heads * N * W) + i * W + j).unsqueeze(1) + per_head


def logit_width(nodes: int) -> int:
    """Row width of the attention logits: N rounded up to a multiple of 16 (the columns
    past N stay -inf): torch's CPU softmax runs a last axis of 16 in whole vector lanes and
    one of 15 slower."""
    return -(-nodes // 16) * 16


class DenseGATv2Conv(nn.Module):
    r"""GATv2 attention of `Brody et al. (2022) <https://arxiv.org/abs/2105.14491>`_
    (paper eq. 10-12), batched and dense, heads concatenated.

    .. math::
        e_{ij} = a^\top \mathrm{LeakyReLU}(W_r x_i + W_l x_j), \quad
        \alpha_{ij} = \frac{w_{ij} \exp e_{ij}}{\sum_{k \in N(i) \cup \{i\}} w_{ik} \exp e_{ik}}, \quad
        x'_i = \Big\Vert_{m=1}^{M} \sum_j \alpha^{(m)}_{ij} W^{(m)}_l x_j + b

    With a binary adjacency (w_ij = 1 on edges and self-loops) this is exactly
    ``torch_geometric.nn.GATv2Conv(in, out, heads, concat=True)`` (``lin_l``, ``lin_r``,
    ``att``, ``bias`` copy across). With CGRL's weighted causal adjacency the weights
    enter as a prior on the attention, ``log w_ij`` added to the logits: an edge of
    weight 0 is absent, weights rescale attention smoothly and get gradients; the
    self-loop keeps weight 1.

    Args:
        in_channels: input width F.
        out_channels: width per head C.
        heads: number of heads M; the output is M * C wide.
        negative_slope: LeakyReLU slope (0.2 as PyG).
        fused: use the fused C++ kernel when it is built and x is float32 (fused.py); False:
            pure PyTorch always.

    Shapes:
        x (B, N, F), adjacency (B, N, N) without self-loops, mask (B, N) or None -> (B, N, M*C);
        ``pairs`` from :func:`attention_pairs` (computed from adjacency when not given)
    """

    def __init__(self, in_channels: int, out_channels: int, heads: int = 1, negative_slope: float = 0.2, fused: bool = True):
        super().__init__()
        self.in_channels, self.out_channels, self.heads = in_channels, out_channels, heads
        self.negative_slope = negative_slope
        self.lin_l = nn.Linear(in_channels, heads * out_channels)
        self.lin_r = nn.Linear(in_channels, heads * out_channels)
        self.att = nn.Parameter(torch.empty(heads, out_channels))
        self.bias = nn.Parameter(torch.empty(heads * out_channels))
        self.keep_attention = False  # keep the last forward's attention (B, H, N, N) (pure path): record_attention
        self.fused = fused
        self.last_attention: Tensor | None = None
        self.reset_parameters()

    def record_attention(self, on: bool) -> None:
        """Keep each forward's attention in ``last_attention`` (on the pure path, which
        computes it), or stop keeping it and drop the last one."""
        self.keep_attention, self.last_attention = on, None

    def reset_parameters(self) -> None:
        for lin in (self.lin_l, self.lin_r):
            nn.init.xavier_uniform_(lin.weight)
            nn.init.zeros_(lin.bias)
        nn.init.xavier_uniform_(self.att)
        nn.init.zeros_(self.bias)

    def forward(self, x: Tensor, adjacency: Tensor, mask: Tensor | None = None, pairs: AttentionPairs | None = None) -> Tensor:
        B, N, _ = x.shape
        H, C = self.heads, self.out_channels
        pairs = pairs if pairs is not None else attention_pairs(adjacency)
        # W_l x and W_r x as one product (B*N, 2HC): sources j | targets i
        both = F.linear(x.reshape(B * N, -1), torch.cat([self.lin_l.weight, self.lin_r.weight]),
                        torch.cat([self.lin_l.bias, self.lin_r.bias]))
        if self.fused and not self.keep_attention and fused_usable(x):  # the same maths in one C++ pass (fused.py)
            log_weight = pairs.log_weight if pairs.log_weight is not None else x.new_empty(0)
            out = FusedGATv2.apply(both, self.att, pairs.rowptr, pairs.source, log_weight, self.negative_slope)
            out = out.view(B, N, H * C) + self.bias
            return out if mask is None else out * node_weights(mask, out.dtype)
        x_l, x_r = both[:, : H * C], both[:, H * C :]
        # Scores only on the ~40 (i, j) pairs a graph has, not all N^2 = 225: at this size
        # the pairwise LeakyReLU dominates the cost, so it runs on pairs only; they are
        # scattered into a dense (B, H, N_i, N_j) logit tensor (-inf off the graph) for one
        # softmax over sources (the contiguous last axis) and a batched matmul.
        pair = F.leaky_relu(x_r.index_select(0, pairs.target) + x_l.index_select(0, pairs.source), self.negative_slope)  # (E, HC)
        # e_h = <att_h, pair_h> as a product and a sum, not a matmul: E changes every batch,
        # and a BLAS product of a new shape (E, 4) x (4, 64) in the backward took up to 4 ms
        scores = (pair.view(-1, H, C) * self.att).sum(-1)  # (E, H)
        if pairs.log_weight is not None:
            scores = scores + pairs.log_weight.unsqueeze(-1)
        W = logit_width(N)
        slots = _logit_slots(pairs, N, H)  # only this path needs them: the fused one reads rowptr
        logits = scores.new_full((B * H * N * W,), float("-inf")).index_put((slots.view(-1),), scores.view(-1))
        attention = torch.softmax(logits.view(B, H, N, W), dim=-1)[..., :N]  # (B, H, N_i, N_j)
        if self.keep_attention:  # for inspection (inspect --relevance), off in training
            self.last_attention = attention.detach()
        values = x_l.reshape(B, N, H, C).transpose(1, 2)  # (B, H, N_j, C)
        out = (attention @ values).transpose(1, 2).reshape(B, N, H * C) + self.bias  # heads concatenated
        return out if mask is None else out * node_weights(mask, out.dtype)

    def __repr__(self) -> str:
        return f"{self.__class__.__name__}({self.in_channels}, {self.out_channels}, heads={self.heads})"
