"""A collision-rate constraint on the learner (``learner.target_collision_pct``): the weight of
the collision term is a Lagrange multiplier learned by dual ascent (constrained RL, Altman
1999; the RCPO of Tessler et al. 2019 in DQN's setting)."""

from __future__ import annotations

from cgrl_sumo.config import LearnerConfig
from cgrl_sumo.learn.replay import ReplayBatch

__all__ = ["CollisionConstraint"]


class CollisionConstraint:
    """lambda <- max(0, lambda + lagrange_lr (crashed - target)) after each episode the dual
    step reads (``lagrange_episodes``), from lambda_0 = -collision_penalty; the replay keeps
    each transition's discounted collisions c apart from its reward, and a batch's rewards
    read r - lambda c with the multiplier of now (:meth:`weigh`).

    Args:
        config (LearnerConfig): its target_collision_pct (> 0), lagrange_lr, lagrange_episodes
            and collision_penalty.
    """

    def __init__(self, config: LearnerConfig):
        self.target = config.target_collision_pct / 100.0
        self.lr, self.episodes = config.lagrange_lr, config.lagrange_episodes
        self.multiplier = -config.collision_penalty

    def end_episode(self, crashed: bool, explored: bool) -> None:
        """The dual step on an episode's outcome; ``explored``: it took an exploratory action
        (the "greedy" setting skips it)."""
        if self.episodes == "all" or not explored:
            self.multiplier = max(0.0, self.multiplier + self.lr * (float(crashed) - self.target))

    def weigh(self, batch: ReplayBatch) -> ReplayBatch:
        """The batch with rewards r - lambda c."""
        return batch._replace(rewards=batch.rewards - float(self.multiplier) * batch.cost)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(target={100 * self.target:g} %, multiplier={self.multiplier:.4g})"
