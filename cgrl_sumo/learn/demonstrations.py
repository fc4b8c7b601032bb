"""Learning from demonstrations (``learner.demo_episodes``): DQfD's large-margin loss
(Hester et al. 2018, eq. 2) on the rows of a batch drawn from the demonstrations."""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["margin_loss"]


def margin_loss(q: Tensor, q_taken: Tensor, actions: Tensor, demo: Tensor, margin: float) -> Tensor:
    """J_E = max_a [Q(s, a) + l(a_E, a)] - Q(s, a_E), l = ``margin`` where a != a_E else 0,
    averaged over the demonstrations' rows. ``q_taken``: Q(s, a_E), the TD loss's own gather
    (one node of the graph, so the gradients sum as they did in one expression).

    Shapes: q (B, A), q_taken (B,), actions (B,) the demonstrator's a_E, demo (B,) bool -> ()"""
    losses = (q + torch.full_like(q, margin).scatter_(1, actions.unsqueeze(1), 0.0)).max(1).values - q_taken  # (B,)
    return losses[demo].mean()
