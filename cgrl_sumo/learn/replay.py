"""The replay memory: graph transitions in preallocated arrays, and the mini-batch they give.

Rows are the ego, the present vehicles, then padding, so a batch is cropped to the last
row any of its graphs uses (:meth:`ReplayBatch.cropped`) with the same maths.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor

__all__ = ["ReplayBatch", "ReplayBuffer", "present_rows", "rows_used"]


class ReplayBatch(NamedTuple):
    """One sampled mini-batch (SB3's ReplayBufferSamples, for graphs)."""

    features: Tensor  # (B, N, F)
    adjacency: Tensor  # (B, N, N)
    actions: Tensor  # (B,) int64
    rewards: Tensor  # (B,)
    next_features: Tensor  # (B, N, F)
    next_adjacency: Tensor  # (B, N, N)
    terminated: Tensor  # (B,) 1.0 on collision/arrival; truncation is not termination
    discount: Tensor  # (B,) gamma^k, k the number of rewards summed in ``rewards`` (n-step)
    relevant: Tensor | None = None  # (B, N) SUMO's relevance labels of ``features``' rows (causal.mask=supervised)
    rows: int | None = None  # the graphs' row count before a crop (:meth:`cropped`); None: not cropped
    demo: Tensor | None = None  # (B,) bool: the rows drawn from the demonstrations (learner.demo_episodes), else None
    cost: Tensor | None = None  # (B,) the discounted collisions summed in ``rewards``' steps (learner.target_collision_pct)

    def cropped(self) -> ReplayBatch:
        """The batch without the rows no graph of it uses: ``features`` and ``adjacency`` cut
        to the last present row of any of its graphs, ``next_*`` likewise (rows are ordered
        ego first, then the present vehicles, so absent rows are a suffix). Absent rows have
        no edges and every layer masks them, so Q and every loss term are the same; the
        calibrated tasks fill 1-6 of 15 rows, and the update's cost grows with the rows.
        The buffer's batches come cropped (:meth:`ReplayBuffer.batch`), and pass through."""
        if self.rows is not None:
            return self
        n, n_next = present_rows(self.features.numpy()), present_rows(self.next_features.numpy())
        return self._replace(rows=self.features.shape[1],
            features=self.features[:, :n].contiguous(), adjacency=self.adjacency[:, :n, :n].contiguous(),
            next_features=self.next_features[:, :n_next].contiguous(),
            next_adjacency=self.next_adjacency[:, :n_next, :n_next].contiguous(),
            relevant=None if self.relevant is None else self.relevant[:, :n].contiguous())


def rows_used(features: np.ndarray) -> np.ndarray:
    """The rows each graph needs: 1 + its last present row (at least 1: the ego's row).
    Shapes: features (S, N, F) with column 0 the presence flag -> (S,) uint8"""
    present = features[..., 0] > 0.5  # (S, N)
    last = present.shape[1] - np.argmax(present[:, ::-1], axis=1)  # 1 + the last present row, where one is
    return np.where(present.any(1), last, 1).astype(np.uint8)


def present_rows(features: np.ndarray) -> int:
    """The rows a batch needs: the most any of its graphs needs (:func:`rows_used`).
    Shapes: features (B, N, F) with column 0 the presence flag."""
    return int(rows_used(features).max())


class ReplayBuffer:
    """Circular buffer of graph transitions in preallocated numpy arrays.

    Adjacencies are binary and stored as uint8 (the observed A; CGRL computes A_c from it).
    Each slot's :func:`rows_used` of obs and next obs is kept beside them, so a batch's crop is
    a maximum over its slots, not a pass over its features. Demonstrations, added first and
    then kept by :meth:`reserve`, hold slots ``[0, reserved)`` for good: the agent's
    transitions circle through the rest.
    """

    def __init__(self, capacity: int, rows: int, n_features: int = 7, labels: bool = False, costs: bool = False):
        self.capacity, self.size, self.position = capacity, 0, 0
        N, F_ = rows, n_features
        self.features = np.zeros((capacity, N, F_), dtype=np.float32)
        self.adjacency = np.zeros((capacity, N, N), dtype=np.uint8)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.next_features = np.zeros((capacity, N, F_), dtype=np.float32)
        self.next_adjacency = np.zeros((capacity, N, N), dtype=np.uint8)
        self.terminated = np.zeros(capacity, dtype=np.float32)
        self.discount = np.zeros(capacity, dtype=np.float32)
        # privileged labels of obs' rows, kept only when the learner trains on them (supervised mask)
        self.relevant = np.zeros((capacity, N), dtype=np.uint8) if labels else None
        self.cost = np.zeros(capacity, dtype=np.float32) if costs else None  # learner.target_collision_pct's collisions
        self.rows = np.zeros(capacity, dtype=np.uint8)  # rows_used of features, next_features (derived; not saved)
        self.next_rows = np.zeros(capacity, dtype=np.uint8)
        self.reserved = 0  # slots [0, reserved) hold demonstrations, never overwritten

    def reserve(self) -> None:
        """Keeps every transition added so far (the demonstrations) for good."""
        if self.size >= self.capacity:
            raise ValueError(f"the demonstrations fill the replay buffer ({self.capacity} slots): raise learner.buffer_size")
        self.reserved = self.size

    def add(self, obs: dict, action: int, reward: float, next_obs: dict, terminated: bool, discount: float,
            relevant: np.ndarray | None = None, cost: float = 0.0) -> None:
        """``reward`` is the discounted sum of the rewards up to ``next_obs``, ``discount`` gamma^k for k of them;
        ``relevant`` the (N,) relevance labels of obs' rows when the learner trains on them; ``cost``
        the discounted sum of the collisions among those steps (kept when the buffer keeps costs)."""
        i = self.position
        if self.cost is not None:
            self.cost[i] = cost
        if self.relevant is not None:
            self.relevant[i] = 0 if relevant is None else relevant
        self.features[i], self.adjacency[i] = obs["features"], obs["adjacency"]
        self.actions[i], self.rewards[i], self.terminated[i] = action, reward, float(terminated)
        self.discount[i] = discount
        self.next_features[i], self.next_adjacency[i] = next_obs["features"], next_obs["adjacency"]
        self.rows[i], self.next_rows[i] = rows_used(self.features[i : i + 1])[0], rows_used(self.next_features[i : i + 1])[0]
        self.position = i + 1 if i + 1 < self.capacity else self.reserved
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> ReplayBatch:
        index = rng.integers(0, self.size, batch_size)
        return self.batch(index)

    def sample_with_demos(self, batch_size: int, rng: np.random.Generator, ratio: float) -> ReplayBatch:
        """``ratio`` of the batch (rounded) from the demonstrations, the rest from the agent's
        transitions; all of it from the demonstrations while there are none of the agent's."""
        demos = batch_size if self.size == self.reserved else int(round(ratio * batch_size))
        index = rng.integers(0, self.reserved, demos)
        if demos < batch_size:
            index = np.concatenate([index, rng.integers(self.reserved, self.size, batch_size - demos)])
        return self.batch(index)._replace(demo=torch.from_numpy(index < self.reserved))

    def batch(self, index: np.ndarray) -> ReplayBatch:
        """The transitions at ``index``, cropped (:meth:`ReplayBatch.cropped`) as they are
        gathered: their count is the maximum of the slots' stored row counts, so no pass over
        the features and no torch op is spent on it."""
        t = torch.from_numpy
        n, n_next = int(self.rows[index].max()), int(self.next_rows[index].max())  # present_rows of the batch's obs, next obs
        return ReplayBatch(
            features=t(self.features[index, :n]),  # (B, n, F)
            adjacency=t(self.adjacency[index, :n, :n].astype(np.float32)),  # (B, n, n)
            actions=t(self.actions[index]),
            rewards=t(self.rewards[index]),
            next_features=t(self.next_features[index, :n_next]),
            next_adjacency=t(self.next_adjacency[index, :n_next, :n_next].astype(np.float32)),
            terminated=t(self.terminated[index]),
            discount=t(self.discount[index]),
            relevant=None if self.relevant is None else t(self.relevant[index, :n]),
            rows=self.features.shape[1],
            cost=None if self.cost is None else t(self.cost[index]),
        )

    ARRAYS = ("features", "adjacency", "actions", "rewards", "next_features", "next_adjacency", "terminated", "discount",
              "relevant", "cost")

    def state_dict(self) -> dict:
        """The filled part only, so a checkpoint is as small as the data."""
        return ({"size": self.size, "position": self.position, "reserved": self.reserved}
                | {k: getattr(self, k)[: self.size].copy() for k in self.ARRAYS if getattr(self, k) is not None})

    def load_state_dict(self, state: dict, gamma: float) -> None:
        """``gamma`` fills the discounts of a buffer saved before they were stored (1-step);
        arrays a checkpoint holds beyond these (the retired options' priorities) are not read."""
        self.size, self.position = int(state["size"]), int(state["position"])
        self.reserved = int(state.get("reserved", 0))
        for k in self.ARRAYS:
            if getattr(self, k) is not None:
                getattr(self, k)[: self.size] = state[k] if k in state else {"relevant": 0, "cost": 0.0}.get(k, gamma)
        self.rows[: self.size], self.next_rows[: self.size] = rows_used(self.features[: self.size]), rows_used(self.next_features[: self.size])
