"""CGRL's causal objective (paper eq. 29), added to the TD loss with weight beta:

    lambda_info (-I(Z_c; A* | Z_s) + I(Z_c; Z_s)) + lambda_1 L_VGAE + R(A_c)

with lambda_info = 1 in the paper, and R the mask's regulariser: the paper's
lambda_2 ||A_c||_1 / ||A||_1 (``mask="paper"``) or, for the ``gate`` mask, GSAT's
information constraint lambda_gate * mean over observed edges of
KL(Bernoulli(p_ij) || Bernoulli(r)), or for the ``supervised`` mask lambda_supervised *
the BCE of the ego's gates to SUMO's relevance labels (:func:`supervised_loss`). Z_c and Z_s are mean-pooled over present vehicles
(one sample per graph) and A* is the online network's greedy action (a delta kernel over
action labels, no gradient).
"""

from __future__ import annotations

import torch
from torch import Tensor

from cgrl_sumo.config import CausalConfig
from cgrl_sumo.learn.causal.renyi import entropy_of_gram, gram_matrix
from cgrl_sumo.learn.causal.vgae import CausalOutputs, bernoulli_kl, vgae_loss
from cgrl_sumo.learn.nn.layers import masked_mean


def information_terms(out: CausalOutputs, greedy_actions: Tensor, alpha: float) -> tuple[Tensor, Tensor]:
    """I(Z_c; Z_s) (eq. 22) and I(Z_c; A* | Z_s) (eq. 26) of the batch, in bits (float64 scalars)."""
    z_causal = masked_mean(out.z_causal, out.mask)  # (B, Lc)
    z_spurious = masked_mean(out.z_spurious, out.mask)  # (B, Ls)
    k_c, k_s, k_a = gram_matrix(z_causal), gram_matrix(z_spurious), gram_matrix(greedy_actions.detach())
    s_s = entropy_of_gram(k_s, alpha=alpha)
    s_cs = entropy_of_gram(k_c, k_s, alpha=alpha)
    mi = entropy_of_gram(k_c, alpha=alpha) + s_s - s_cs
    cmi = s_cs + entropy_of_gram(k_a, k_s, alpha=alpha) - s_s - entropy_of_gram(k_c, k_a, k_s, alpha=alpha)
    return mi, cmi


def supervised_loss(out: CausalOutputs, relevant: Tensor) -> Tensor:
    """The supervised mask's BCE of the ego's gates p_0j to SUMO's relevance labels, over the
    ego's observed edges (the gate scores observed edges only). Shapes: relevant (B, N)."""
    edges = (out.adjacency[:, 0] > 0).to(out.mu.dtype)  # (B, N) the ego's observed edges
    p = out.edge_probability[:, 0].clamp(1e-6, 1.0 - 1e-6)  # (B, N)
    y = relevant.to(p.dtype)
    bce = -(y * torch.log(p) + (1.0 - y) * torch.log1p(-p))
    return (bce * edges).sum() / edges.sum().clamp(min=1.0)


def causal_objective(out: CausalOutputs, greedy_actions: Tensor, config: CausalConfig,
                     relevant: Tensor | None = None) -> tuple[Tensor, dict[str, float]]:
    """The bracket of eq. 29 and its terms as floats for the log: mi and cmi (only when
    lambda_info > 0: five eigendecompositions, ~2 ms of a ~38 ms update, are not spent on a
    log), sparsity (||A_c||_1 / ||A||_1), vgae, and spread (the std of p_ij over observed
    edges: 0 when the mask is uniform, as the collapsed paper mask is)."""
    terms: dict[str, float] = {}
    total = out.mu.new_zeros(())
    if config.lambda_info > 0:
        mi, cmi = information_terms(out, greedy_actions, config.alpha)
        total = total + config.lambda_info * (mi.float() - cmi.float())
        terms |= {"mi": mi.item(), "cmi": cmi.item()}
    reconstruction = vgae_loss(out)
    edges = (out.adjacency > 0).to(out.mu.dtype)  # (B, N, N) 1 on observed edges
    n_edges = edges.sum()
    sparsity = out.causal_adjacency.sum() / out.adjacency.sum().clamp(min=1.0)
    if config.mask == "gate":
        kl = (bernoulli_kl(out.edge_probability, config.gate_prior) * edges).sum() / n_edges.clamp(min=1.0)
        regulariser = config.lambda_gate * kl
    elif config.mask == "supervised":  # in place of the KL: the labels say which edges to keep
        if relevant is None:
            raise ValueError("causal.mask=supervised needs the batch's relevance labels")
        supervised = supervised_loss(out, relevant)
        regulariser = config.lambda_supervised * supervised
        terms["supervised"] = supervised.item()
    else:
        regulariser = config.lambda_sparsity * sparsity
    total = total + config.lambda_vgae * reconstruction + regulariser
    with torch.no_grad():  # std of p_ij over observed edges (unbiased), by masked sums
        probability = out.edge_probability
        mean = (probability * edges).sum() / n_edges.clamp(min=1.0)
        variance = (((probability - mean) * edges) ** 2).sum() / (n_edges - 1.0).clamp(min=1.0)
        spread = variance.sqrt().item() if n_edges.item() > 1 else 0.0
    terms |= {"sparsity": sparsity.item(), "vgae": reconstruction.item(), "spread": spread}
    return total, terms
