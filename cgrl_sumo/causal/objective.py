"""CGRL's causal objective (paper eq. 29), added to the TD loss with weight beta:

    -I(Z_c; A* | Z_s) + I(Z_c; Z_s) + lambda_1 L_VGAE + lambda_2 ||A_c||_1 / ||A||_1

with one sample per graph (Z_c and Z_s mean-pooled over present vehicles) and A* the
online network's greedy action, one-hot (a delta kernel over action labels), no gradient.
"""

from __future__ import annotations

from torch import Tensor

from cgrl_sumo.causal.renyi import entropy_of_gram, gram_matrix
from cgrl_sumo.causal.vgae import CausalOutputs, vgae_loss
from cgrl_sumo.config import CausalConfig
from cgrl_sumo.nn.layers import masked_mean


def causal_objective(out: CausalOutputs, greedy_actions: Tensor, config: CausalConfig) -> tuple[Tensor, dict[str, float]]:
    """The bracket of eq. 29 and its terms (mi, cmi, sparsity, vgae) as floats for the log."""
    alpha = config.alpha
    z_causal = masked_mean(out.z_causal, out.mask)  # (B, Lc)
    z_spurious = masked_mean(out.z_spurious, out.mask)  # (B, Ls)
    k_c, k_s, k_a = gram_matrix(z_causal), gram_matrix(z_spurious), gram_matrix(greedy_actions.detach())
    s_s = entropy_of_gram(k_s, alpha=alpha)
    s_cs = entropy_of_gram(k_c, k_s, alpha=alpha)
    mi = entropy_of_gram(k_c, alpha=alpha) + s_s - s_cs  # I(Z_c; Z_s), eq. 22
    cmi = s_cs + entropy_of_gram(k_a, k_s, alpha=alpha) - s_s - entropy_of_gram(k_c, k_a, k_s, alpha=alpha)  # eq. 26
    reconstruction = vgae_loss(out)
    sparsity = out.causal_adjacency.sum() / out.adjacency.sum().clamp(min=1.0)
    total = -cmi.float() + mi.float() + config.lambda_vgae * reconstruction + config.lambda_sparsity * sparsity
    terms = {"mi": mi.item(), "cmi": cmi.item(), "sparsity": sparsity.item(), "vgae": reconstruction.item()}
    return total, terms
