"""The TD target's two parts: n-step returns as transitions enter the replay, and the
bootstrapped target of a batch (paper eq. 16; Double DQN's pick, van Hasselt et al. 2016)."""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor, nn

from cgrl_sumo.learn.replay import ReplayBatch

__all__ = ["NStepReturns", "NStepTransition", "td_target"]


class NStepTransition(NamedTuple):
    """What one slot of the replay holds: ``reward`` is the discounted sum of the ``k`` rewards
    from ``obs`` on, ``discount`` gamma^k, ``next_obs`` the state k steps on, ``cost`` the
    discounted sum of the collisions among those steps (the collision constraint's)."""

    obs: dict
    action: int
    reward: float
    next_obs: dict
    terminated: bool
    discount: float
    relevant: np.ndarray | None
    cost: float


class NStepReturns:
    """n-step transitions, one step at a time: a step's transition is ready once n rewards
    follow it or its episode ends (truncated or terminated), with r_t + ... + gamma^(k-1)
    r_(t+k-1) and gamma^k for the k summed. The pending observations are held by reference
    (the env builds fresh arrays each step).

    Args:
        n (int): rewards summed (1: the one-step target of DQN).
        gamma (float): the discount.
        costs (bool): sum the collisions too (the collision constraint's c; else 0).
    """

    def __init__(self, n: int, gamma: float, costs: bool = False):
        self.n, self.gamma, self.costs = n, gamma, costs
        self.pending: deque = deque()  # (obs, action, reward, relevant, crashed) of the last < n steps

    def push(self, obs: dict, action: int, reward: float, next_obs: dict, terminated: bool, done: bool,
             relevant: np.ndarray | None = None, crashed: bool = False) -> Iterator[NStepTransition]:
        """Takes one step; yields the transitions it makes ready, oldest first (all the
        pending ones when ``done`` ends the episode)."""
        self.pending.append((obs, action, reward, relevant, crashed))
        while self.pending and (len(self.pending) == self.n or done):
            k = len(self.pending)  # rewards summed: n, or fewer at the episode's end
            ret = sum(r * self.gamma**i for i, (_, _, r, _, _) in enumerate(self.pending))
            cost = sum(float(hit) * self.gamma**i for i, (_, _, _, _, hit) in enumerate(self.pending)) if self.costs else 0.0
            first_obs, first_action, _, first_relevant, _ = self.pending.popleft()
            yield NStepTransition(first_obs, first_action, ret, next_obs, terminated, self.gamma**k, first_relevant, cost)
            if not done:
                break

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n={self.n}, gamma={self.gamma})"


@torch.no_grad()
def td_target(batch: ReplayBatch, q_online: nn.Module, q_target: nn.Module, double: bool) -> Tensor:
    """y = r + gamma^k (1 - terminated) Q_target(s', a') (paper eq. 16, gamma^k of the n-step
    return): a' = argmax_a Q_online(s', a) for Double DQN, argmax_a Q_target(s', a) for DQN.
    Truncation is not termination: a truncated transition bootstraps.

    Shapes: batch of B transitions -> (B,)"""
    next_q_target = q_target(batch.next_features, batch.next_adjacency, sample=False)  # (B, A)
    if double:  # the online network picks, the target evaluates
        next_action = q_online(batch.next_features, batch.next_adjacency, sample=False).argmax(1, keepdim=True)
    else:
        next_action = next_q_target.argmax(1, keepdim=True)
    next_q = next_q_target.gather(1, next_action).squeeze(1)  # (B,)
    return batch.rewards + batch.discount * (1.0 - batch.terminated) * next_q
