"""CGRL's causal VGAE (paper IV-D, eq. 19-21, 27): a variational graph auto-encoder whose
latent splits into causal and spurious parts, and the causal adjacency it decodes."""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from cgrl_sumo.config import CausalConfig
from cgrl_sumo.learn.nn.layers import DenseGCNConv, gcn_propagate, normalized_adjacency


class CausalOutputs(NamedTuple):
    """What the CGRL objective needs from one forward pass (the VGAE's output)."""

    z_causal: Tensor  # (B, N, Lc) causal part of the posterior mean
    z_spurious: Tensor  # (B, N, Ls) spurious part of the posterior mean
    z_sample: Tensor  # (B, N, L) reparameterised sample (the mean when not sampling), for the ELBO
    mu: Tensor  # (B, N, L)
    logvar: Tensor  # (B, N, L)
    edge_probability: Tensor  # (B, N, N) p_ij: sigma(z_c,i . z_c,j) (paper), or the gate's keep-probability on observed edges, 0 off them (gate)
    causal_adjacency: Tensor  # (B, N, N) A_c
    adjacency: Tensor  # (B, N, N) the observed A
    mask: Tensor  # (B, N)

    def head(self, count: int) -> CausalOutputs:
        """The outputs of the batch's first ``count`` graphs."""
        return CausalOutputs(*(field[:count] for field in self))


class CausalVGAE(nn.Module):
    r"""Variational graph auto-encoder of `Kipf & Welling (2016)
    <https://arxiv.org/abs/1611.07308>`_ with a split latent.

    .. math::
        H = \mathrm{ReLU}(\tilde{A} F W_0), \quad
        \mu = \tilde{A} H W_\mu, \quad \log\sigma^2 = \tilde{A} H W_\sigma, \quad
        Z = \mu + \sigma \odot \epsilon, \quad
        \mu = [Z_c \,|\, Z_s], \quad
        A_c = \sigma(Z_c Z_c^\top) \odot A

    (``mask="paper"``, eq. 27) or ``A_c = g \odot A`` with g the stochastic gate of
    :class:`EdgeGate` (``mask="gate"``).

    Two choices differ from the paper's text, both following the VGAE reference: Ã adds
    self-loops (eq. 20 writes D^-1/2 A D^-1/2, which would zero isolated vehicles), and
    mu and log sigma^2 have their own weights W_mu, W_sigma (eq. 21 writes one shared W_1,
    which would tie the variance to the mean). The causal and spurious features, and so
    A_c, are the posterior mean's: the sample Z serves the ELBO only. Decoding A_c from a
    sample would feed the Q-network noise of the prior's scale during training and the
    noise-free mean at evaluation, a train/test mismatch (a first 1000-episode run had
    its Q-network see sigma(z z^T) of unit-variance noise while it trained).

    Args:
        in_features: node feature width (7).
        config: latent width L, the causal share, hidden width.

    Shapes:
        features (B, N, F), adjacency (B, N, N) binary, mask (B, N) -> :class:`CausalOutputs`
        with z_causal (B, N, Lc), z_spurious (B, N, L - Lc), causal_adjacency (B, N, N)
    """

    def __init__(self, in_features: int, config: CausalConfig):
        super().__init__()
        self.config = config
        self.gcn = DenseGCNConv(in_features, config.vgae_hidden)
        self.gcn_mu = DenseGCNConv(config.vgae_hidden, config.latent)
        self.gcn_logvar = DenseGCNConv(config.vgae_hidden, config.latent)
        self.gate = EdgeGate(config.causal_dim, config.gate_hidden, config.gate_prior) if config.mask in ("gate", "supervised") else None
        self.reset_parameters()

    def reset_parameters(self) -> None:
        for layer in (self.gcn, self.gcn_mu, self.gcn_logvar):
            layer.reset_parameters()
        if self.gate is not None:
            self.gate.reset_parameters()

    def forward(self, features: Tensor, adjacency: Tensor, mask: Tensor, sample: bool | int = True,
                rows: int | None = None) -> CausalOutputs:
        """``sample``: True draws the training samples for every graph, False for none (the
        posterior mean and p_ij), an int k for the first k graphs of the batch only.
        ``rows`` (>= N): draw them as for graphs of that many rows and keep the first N, so a
        batch cropped to its present rows gets the draws of the uncropped one."""
        B, N = features.shape[:2]
        R = rows or N
        sampled = B if sample is True else int(sample)  # graphs 0 .. sampled-1 draw samples
        norm = normalized_adjacency(adjacency)  # (B, N, N)
        hidden = torch.relu(self.gcn(features, norm))  # (B, N, Hv); absent rows read nothing
        L = self.config.latent
        # mu and log sigma^2 as one propagation of the stacked weights (their GCNs share Ã and H)
        weight = torch.cat([self.gcn_mu.weight, self.gcn_logvar.weight])
        bias = torch.cat([self.gcn_mu.bias, self.gcn_logvar.bias])
        weights = mask.unsqueeze(-1).to(features.dtype)  # (B, N, 1)
        both = gcn_propagate(hidden, norm, weight, bias, weights)  # (B, N, 2L)
        mu, logvar = both[..., :L], both[..., L:].clamp(-10.0, 10.0)
        z_sample = mu
        if sampled:
            noise, uniforms = self.draws(sampled, R, mu.dtype)
            noise = noise[:, :N] * torch.exp(0.5 * logvar[:sampled])
            z_sample = torch.cat([mu[:sampled] + noise * weights[:sampled], mu[sampled:]]) if sampled < B else mu + noise * weights
        Lc = self.config.causal_dim
        z_causal, z_spurious = mu[..., :Lc], mu[..., Lc:]  # (B, N, Lc), (B, N, L - Lc); zero on absent nodes
        if self.gate is None:
            probability = torch.sigmoid(z_causal @ z_causal.transpose(1, 2))  # eq. 27
            causal_adjacency = probability * adjacency  # observed edges only
        else:  # the gate on the observed edges only (A_c and the gate's KL read nothing else)
            b, i, j = (adjacency > 0).nonzero(as_tuple=True)  # (E,) edges, ordered by graph
            logits = self.gate.edge_logits(z_causal, b, i, j)  # (E,)
            probability_e = torch.sigmoid(logits)
            kept_e = probability_e
            if sampled:  # the uniforms drawn for every (i, j) of the sampled graphs, as a dense gate would
                u = uniforms.to(adjacency.dtype)[b.clamp(max=sampled - 1), i, j]
                kept_e = torch.where(b < sampled, relaxed_bernoulli(logits, self.config.gate_temperature, u), probability_e)
            dense = adjacency.new_zeros(adjacency.shape)
            probability = dense.index_put((b, i, j), probability_e)  # 0 off the observed edges
            causal_adjacency = dense.index_put((b, i, j), kept_e * adjacency[b, i, j])
        return CausalOutputs(z_causal, z_spurious, z_sample, mu, logvar, probability, causal_adjacency, adjacency, mask)

    def fused_parameters(self) -> list[Tensor]:
        """The parameters in the order of ``fused.cpp``'s ``vgae_forward`` (gate masks only)."""
        g = self.gate
        return [self.gcn.weight, self.gcn.bias, self.gcn_mu.weight, self.gcn_mu.bias, self.gcn_logvar.weight,
                self.gcn_logvar.bias, g.target.weight, g.target.bias, g.source.weight, g.out.weight, g.out.bias]

    def fused_config(self) -> list[float]:
        """The scalars of ``fused.cpp``'s ``vgae_forward`` (its ``vcfg``)."""
        c = self.config
        return [float(c.latent), float(c.causal_dim), self.gate.norm.eps, c.gate_prior, c.gate_temperature,
                c.lambda_vgae, c.lambda_gate, c.lambda_supervised, float(c.mask == "supervised")]

    def draws(self, batch: int, rows: int, dtype: torch.dtype = torch.float32) -> tuple[Tensor, Tensor | None]:
        """The training samples' random draws for ``batch`` graphs of ``rows`` rows, in this
        order, for :meth:`forward` and the fused path alike: the latent noise and, with a gate,
        its uniforms (None for the paper's mask, which draws none).
        Shapes: -> (batch, rows, L), (batch, rows, rows)"""
        noise = torch.randn(batch, rows, self.config.latent, dtype=dtype)
        return noise, torch.rand(batch, rows, rows, dtype=dtype) if self.gate is not None else None

    def __repr__(self) -> str:
        c = self.config
        return f"{self.__class__.__name__}(hidden={c.vgae_hidden}, latent={c.latent}, causal={c.causal_dim}, mask={c.mask})"


class EdgeGate(nn.Module):
    r"""The ``gate`` mask: an edge scorer on the causal latent, in the manner of GSAT
    (`Miao et al., 2022 <https://arxiv.org/abs/2201.12987>`_).

    .. math::
        \hat z = \mathrm{LayerNorm}(z_c), \quad
        \ell_{ij} = w^\top \mathrm{ReLU}(W_t \hat z_i + W_s \hat z_j + b) + c, \quad
        p_{ij} = \sigma(\ell_{ij})

    The paper's decoder sigma(z_i . z_j) is tied to ||Z_c||: as the KL and the MI term
    shrink Z_c, every logit goes to 0 and A_c to 0.5 A, which is what a CGRL run showed.
    Normalising z_c (no affine) takes the scale out of the latent and gives it to the
    scorer's own weights; the scorer is asymmetric (target i, source j), as a message
    j -> i is. The pairwise MLP costs two (B, N, Lc) x (Lc, H) products and one
    (B, N, N, H) ReLU.

    The gates start at the prior r (the output bias is logit r).

    Shapes: z_causal (B, N, Lc) -> logits (B, N, N)
    """

    def __init__(self, causal_dim: int, hidden: int, prior: float = 0.5):
        super().__init__()
        self.prior = prior
        self.norm = nn.LayerNorm(causal_dim, elementwise_affine=False)
        self.target = nn.Linear(causal_dim, hidden)
        self.source = nn.Linear(causal_dim, hidden, bias=False)
        self.out = nn.Linear(hidden, 1)
        # reset by CausalVGAE.reset_parameters, its only owner (once, so the seeds of the
        # published runs draw the same weights)

    def reset_parameters(self) -> None:
        for layer in (self.target, self.source, self.out):
            layer.reset_parameters()
        with torch.no_grad():  # every gate starts at its prior keep-probability; the hidden layer learns from step 1
            self.out.weight.zero_()
            self.out.bias.fill_(math.log(self.prior / (1.0 - self.prior)))

    def forward(self, z_causal: Tensor) -> Tensor:
        """Logits of every pair (i, j). Shapes: (B, N, Lc) -> (B, N, N)."""
        z = self.norm(z_causal)  # (B, N, Lc)
        pair = torch.relu(self.target(z).unsqueeze(2) + self.source(z).unsqueeze(1))  # (B, N_i, N_j, H)
        return self.out(pair).squeeze(-1)  # (B, N, N)

    def edge_logits(self, z_causal: Tensor, b: Tensor, i: Tensor, j: Tensor) -> Tensor:
        """The logits of ``forward`` at the pairs (b, i, j) only, e.g. the observed edges (a
        sixth of the N^2 pairs here): the pairwise ReLU on (E, H) instead of (B, N, N, H).
        Shapes: z_causal (B, N, Lc), b, i, j (E,) -> (E,)"""
        B, N, _ = z_causal.shape
        z = self.norm(z_causal).reshape(B * N, -1)  # (B*N, Lc)
        pair = torch.relu(self.target(z).index_select(0, b * N + i) + self.source(z).index_select(0, b * N + j))  # (E, H)
        # a product and a sum, not a (E, H) x (H, 1) matmul: E changes every batch (see DenseGATv2Conv)
        return (pair * self.out.weight[0]).sum(-1) + self.out.bias

    def __repr__(self) -> str:
        return f"{self.__class__.__name__}({self.target.in_features}, hidden={self.target.out_features}, prior={self.prior})"


def relaxed_bernoulli(logits: Tensor, temperature: float, u: Tensor | None = None) -> Tensor:
    """A binary-concrete sample (Maddison et al., 2017; Jang et al., 2017) of Bernoulli(sigma(logits)):
    sigma((logits + log u - log(1 - u)) / temperature), u ~ U(0, 1) (drawn unless given).
    Differentiable in logits."""
    u = (torch.rand_like(logits) if u is None else u).clamp(1e-6, 1.0 - 1e-6)
    return torch.sigmoid((logits + torch.log(u) - torch.log1p(-u)) / temperature)


def bernoulli_kl(probability: Tensor, prior: float) -> Tensor:
    """KL(Bernoulli(p) || Bernoulli(r)) elementwise, GSAT's information constraint."""
    p = probability.clamp(1e-6, 1.0 - 1e-6)
    return p * torch.log(p / prior) + (1.0 - p) * torch.log((1.0 - p) / (1.0 - prior))


def vgae_loss(out: CausalOutputs) -> Tensor:
    """Negative ELBO (paper eq. 21, negated): weighted BCE reconstruction of A from
    sigma(z_i . z_j) over pairs of present vehicles, plus KL(q(Z) || N(0, I)).

    As in the VGAE reference, positives are up-weighted by #negatives / #positives so the
    sparse A is not reconstructed as all zeros.
    """
    z = out.z_sample  # (B, N, L)
    B, N, _ = z.shape
    present = out.mask.unsqueeze(-1) & out.mask.unsqueeze(-2)  # (B, N, N)
    pairs = (present & ~torch.eye(N, dtype=torch.bool, device=z.device)).to(z.dtype)  # 1 on pairs of present vehicles
    count = pairs.sum()
    target = out.adjacency * pairs
    positives = target.sum()
    pos_weight = ((count - positives) / positives.clamp(min=1.0)).clamp(min=1.0).detach()
    # the mean over pairs of present vehicles, as a weighted sum over all N^2 (no boolean indexing)
    bce = F.binary_cross_entropy_with_logits(z @ z.transpose(1, 2), target, pos_weight=pos_weight, reduction="none")
    reconstruction = (bce * pairs).sum() / count.clamp(min=1.0)
    # KL per graph as the VGAE reference normalises it: (1 / n) * mean over the graph's n
    # nodes. Without the 1 / n the KL outweighs the reconstruction and the posterior
    # collapses to the prior (mu -> 0, A_c -> 0.5 A), which a first CGRL run showed.
    kl_nodes = 0.5 * (out.mu.pow(2) + out.logvar.exp() - 1.0 - out.logvar).sum(-1)  # (B, N)
    present_count = out.mask.sum(1).clamp(min=1)  # (B,)
    kl = ((kl_nodes * out.mask).sum(1) / present_count**2).mean()
    return reconstruction + kl
