"""The (Double, Dueling) DQN learner (paper IV-C, Table II), composed of parts.

The update reads top to bottom in :meth:`DQNLearner.update`: the TD target
(:func:`~cgrl_sumo.learn.targets.td_target`), the online forward with CGRL's objective,
the loss, the step, the target sync. The parts it composes, each off unless configured:
n-step returns (:class:`~cgrl_sumo.learn.targets.NStepReturns`), demonstrations' margin
loss (:func:`~cgrl_sumo.learn.demonstrations.margin_loss`), the collision constraint
(:class:`~cgrl_sumo.learn.constraint.CollisionConstraint`) and CGRL's causal objective
(:func:`~cgrl_sumo.learn.causal.objective.causal_objective`, inside the Q-network's
training forward).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from cgrl_sumo.config import CausalConfig, LearnerConfig, ModelConfig
from cgrl_sumo.learn.constraint import CollisionConstraint
from cgrl_sumo.learn.demonstrations import margin_loss
from cgrl_sumo.learn.optim import FlatAdam
from cgrl_sumo.learn.qnetwork import QNetwork
from cgrl_sumo.learn.replay import ReplayBatch, ReplayBuffer
from cgrl_sumo.learn.targets import NStepReturns, td_target


class UpdateStats(NamedTuple):
    loss: float  # total loss
    td_loss: float
    causal: dict[str, float]  # CGRL's terms and the margin loss ("demo"), as logged (empty for a plain baseline)


class DQNLearner:
    """Online and target Q-networks, Adam, the replay and the update of paper eq. 15-17.

    Args:
        model, learner, causal: the network's, the learner's and CGRL's settings.
        rows (int): N, the graph's rows.
        seed (int): torch's seed (the networks' initialisation) and the exploration and
            replay generator's.
        n_features (int): the observation's feature columns.
        network (callable, optional): builds a Q-network, called for the online and the
            target network (default: :class:`QNetwork` of ``model`` and ``causal``). Any
            module with ``forward(features, adjacency, sample=)`` and ``training_forward``
            (:class:`QNetwork`'s) serves; the fused kernel's one-call update runs for
            :class:`QNetwork`\\ s only (``bench learner`` times PyG's layers this way).
        fused_update (bool): run that one-call update where it applies (default); False:
            always autograd (through the fused forward ops where they apply).
    """

    def __init__(self, model: ModelConfig, learner: LearnerConfig, causal: CausalConfig, rows: int, seed: int = 0,
                 n_features: int = 7, network: Callable[[], nn.Module] | None = None, fused_update: bool = True):
        torch.manual_seed(seed)
        self.config, self.causal_config = learner, causal
        new_network = network or functools.partial(QNetwork, model, causal, in_features=n_features)
        self.q_online = new_network()
        self.q_target = new_network()
        self.q_target.load_state_dict(self.q_online.state_dict())
        self.q_target.eval()  # the networks' modes never flip: CGRL's sampling is an argument (sample=)
        self.fused = fused_update and isinstance(self.q_online, QNetwork) and isinstance(self.q_target, QNetwork)
        self.optimizer = FlatAdam(self.q_online, lr=learner.lr)
        self.constraint = CollisionConstraint(learner) if learner.target_collision_pct > 0 else None
        self.returns = NStepReturns(learner.n_step, learner.gamma, costs=self.constraint is not None)
        self.buffer = ReplayBuffer(learner.buffer_size, rows, n_features, labels=model.causal and causal.mask == "supervised",
                                   costs=self.constraint is not None)
        self.explored = False  # the running episode took an exploratory action (the constraint's lagrange_episodes)
        self.rng = np.random.default_rng(seed)  # exploration and replay sampling
        self.env_steps = 0
        self.updates = 0

    @property
    def multiplier(self) -> float:
        """The collision term's weight: the constraint's Lagrange multiplier, else -collision_penalty."""
        return self.constraint.multiplier if self.constraint is not None else -self.config.collision_penalty

    def epsilon(self) -> float:
        """Linear schedule from epsilon_start to epsilon over epsilon_decay_steps env steps (default 1.0 -> 0.05;
        Table II: constant 0.1)."""
        c = self.config
        return c.epsilon_start + min(self.env_steps / c.epsilon_decay_steps, 1.0) * (c.epsilon - c.epsilon_start)

    def greedy(self, obs: dict) -> int:
        """The online network's argmax for one observation: no autograd, no sampling, no
        module mode flips; the arrays are read in place (a batch of one is a view)."""
        return self.q_online.greedy_action(obs)

    def act(self, obs: dict) -> int:
        """epsilon-greedy on the online network."""
        if self.rng.random() < self.epsilon():
            self.explored = True
            return int(self.rng.integers(3))
        return self.greedy(obs)

    def observe(self, obs: dict, action: int, reward: float, next_obs: dict, terminated: bool,
                truncated: bool, relevant: np.ndarray | None = None, crashed: bool = False) -> UpdateStats | None:
        """Stores a transition and runs the updates when they are due (the last one's stats).
        ``reward`` is the env's (the scenario's reward); ``crashed``: the step ended in a
        collision, which adds learner.collision_penalty to the stored reward (the replay only),
        or, under the constraint, the multiplier at sampling. ``truncated`` ends the episode
        too: its pending n-step transitions enter the buffer. ``relevant``: obs' relevance
        labels (stored for causal.mask=supervised)."""
        c = self.config
        self._remember(obs, action, reward, next_obs, terminated, truncated, relevant, crashed)
        self.env_steps += 1
        if terminated or truncated:
            if self.constraint is not None:  # dual ascent on its collision
                self.constraint.end_episode(crashed, self.explored)
            self.explored = False
        if self.env_steps < c.learning_starts or self.buffer.size < c.batch_size or self.env_steps % c.train_frequency:
            return None
        for _ in range(c.gradient_steps):
            stats = self.update(self._sample())
        return stats

    def observe_demo(self, obs: dict, action: int, reward: float, next_obs: dict, terminated: bool, truncated: bool,
                     crashed: bool = False) -> None:
        """Stores a demonstrator's transition (learner.demo_episodes), before any of the
        agent's: no env step is counted and no update runs."""
        if self.buffer.reserved or self.env_steps:
            raise RuntimeError("demonstrations go into the replay buffer before the agent's first step")
        self._remember(obs, action, reward, next_obs, terminated, truncated, None, crashed)

    def pretrain_on_demos(self) -> None:
        """Keeps the demonstrations stored so far for good (:meth:`ReplayBuffer.reserve`),
        then runs learner.demo_pretrain updates on them alone (DQfD's pretraining phase)."""
        self.buffer.reserve()
        for _ in range(self.config.demo_pretrain):
            self.update(self._sample())

    def _remember(self, obs: dict, action: int, reward: float, next_obs: dict, terminated: bool, truncated: bool,
                  relevant: np.ndarray | None, crashed: bool) -> None:
        """The buffer's side of :meth:`observe`: the n-step transitions the step makes ready,
        with the penalty on a collision (none under the constraint, whose multiplier weighs
        the stored collisions at sampling)."""
        if self.constraint is None:
            reward = reward + self.config.collision_penalty * float(crashed)
        for t in self.returns.push(obs, action, reward, next_obs, terminated, terminated or truncated, relevant, crashed):
            self.buffer.add(t.obs, t.action, t.reward, t.next_obs, t.terminated, t.discount, t.relevant, t.cost)

    def _sample(self) -> ReplayBatch:
        c = self.config
        if self.buffer.reserved:  # demonstrations: demo_ratio of the batch from them
            return self.buffer.sample_with_demos(c.batch_size, self.rng, c.demo_ratio)
        return self.buffer.sample(c.batch_size, self.rng)

    def update(self, batch: ReplayBatch) -> UpdateStats:
        """One gradient update on ``batch`` (paper eq. 15-17, CGRL's eq. 29 beside it).

        It reads top to bottom in one function on purpose (as CleanRL's ``dqn.py``): the TD
        target, the online forward, the loss, the step and the target sync, each part
        (Double DQN, the constraint, CGRL, demonstrations) changing the maths at the one
        place it does. Where the fused kernel covers the networks and the loss (QNetworks,
        no margin loss), one kernel call computes the same loss and writes the same gradients
        without autograd (:meth:`QNetwork.fused_update`; bitwise for a power-of-two batch,
        tests/test_learner.py)."""
        c, beta = self.config, self.causal_config.beta
        batch = batch.cropped()  # a no-op for the buffer's batches, which are cropped as drawn
        if self.constraint is not None:  # r - lambda c, the multiplier of now
            batch = self.constraint.weigh(batch)
        demo = batch.demo is not None and bool(batch.demo.any())
        self.optimizer.zero_grad()
        if self.kernel_step(batch):
            step = self.q_online.fused_update([self.q_target], batch, c.double, beta)  # the TD target, loss and gradients
            loss, td_loss, terms = step.loss, step.td_loss, step.terms
        else:
            target = td_target(batch, self.q_online, self.q_target, c.double)  # eq. 16 (discount gamma^n)
            # Q on the training samples; CGRL's objective (eq. 29, A* the greedy action) and its logged terms
            q, objective, terms = self.q_online.training_forward(batch.features, batch.adjacency, rows=batch.rows,
                                                                 relevant=batch.relevant)  # (B, A), () or None, dict
            q_taken = q.gather(1, batch.actions.unsqueeze(1)).squeeze(1)  # (B,)
            td_loss = F.mse_loss(q_taken, target)  # eq. 17
            loss = td_loss if objective is None else td_loss + beta * objective
            if demo:  # DQfD's large-margin loss on the demonstrations' rows
                demo_loss = margin_loss(q, q_taken, batch.actions, batch.demo, c.demo_margin)
                loss = loss + c.demo_weight * demo_loss
                terms = terms | {"demo": demo_loss.item()}
            loss.backward()
        if c.max_grad_norm > 0:
            self.optimizer.clip_grad_norm(c.max_grad_norm)
        self.optimizer.step()
        self.updates += 1
        if self.updates % c.target_update == 0:  # sync (Table II: a hard copy every 5000)
            self.sync_target()
        return UpdateStats(loss.item(), td_loss.item(), terms)

    def kernel_step(self, batch: ReplayBatch) -> bool:
        """Whether :meth:`update` runs on ``batch`` as the one kernel call: QNetworks on the
        fused kernel (CGRL where its objective is fused: a gate mask, lambda_info 0; the target
        shares the online network's configuration) and no margin loss."""
        demo = batch.demo is not None and bool(batch.demo.any())
        return self.fused and not demo and self.q_online.fused_step_usable(batch.features)

    def sync_target(self) -> None:
        """The target network moves tau of the way to the online one (tau 1: a hard copy).
        In place, so the fused kernels' cached parameter lists stay valid."""
        if self.config.tau >= 1.0:
            self.q_target.load_state_dict(self.q_online.state_dict())
            return
        with torch.no_grad():  # every entry is a float parameter (the networks hold no buffers)
            target, online = self.q_target.state_dict(), self.q_online.state_dict()
            torch._foreach_lerp_(list(target.values()), [online[name] for name in target], self.config.tau)

    # ------------------------------------------------------------------ checkpoints

    def state_dict(self) -> dict:
        return {
            "q_online": self.q_online.state_dict(),
            "q_target": self.q_target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "buffer": self.buffer.state_dict(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "env_steps": self.env_steps,
            "updates": self.updates,
            "multiplier": float(self.multiplier),
        }

    def load_state_dict(self, state: dict) -> None:
        self.q_online.load_state_dict(state["q_online"])
        self.q_target.load_state_dict(state["q_target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.buffer.load_state_dict(state["buffer"], self.config.gamma)
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        self.env_steps, self.updates = int(state["env_steps"]), int(state["updates"])
        if self.constraint is not None:
            self.constraint.multiplier = float(state.get("multiplier", -self.config.collision_penalty))
