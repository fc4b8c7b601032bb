"""The (Double, Dueling) DQN learner (paper IV-C, Table II).

The update reads top to bottom in :meth:`DQNLearner.update`: TD target, loss, step,
target sync. Double-DQN and CGRL's causal objective are flags at the one place each
changes the maths.
"""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from cgrl_sumo.config import CausalConfig, LearnerConfig, ModelConfig
from cgrl_sumo.learn.optim import FlatAdam
from cgrl_sumo.learn.qnetwork import QNetwork
from cgrl_sumo.learn.replay import ReplayBatch, ReplayBuffer


class UpdateStats(NamedTuple):
    loss: float  # total loss
    td_loss: float
    causal: dict[str, float]  # CGRL terms (empty for the baselines)


class DQNLearner:
    """Online and target Q-networks, Adam, and the update of paper eq. 15-17."""

    def __init__(self, model: ModelConfig, learner: LearnerConfig, causal: CausalConfig, rows: int, seed: int = 0,
                 n_features: int = 7, guide: Callable[[dict, np.random.Generator], int] | None = None):
        """``guide``: the policy that picks learner.guide of the exploratory actions (the
        Trainer's `gap` rule on the run's scenario); needed when learner.guide > 0."""
        torch.manual_seed(seed)
        if learner.guide > 0 and guide is None:
            raise ValueError("learner.guide > 0 needs a guide policy")
        self.config, self.causal_config = learner, causal
        # a fresh, randomly initialised Q-network: online, target, the averaged targets, and learner.reset_every's resets
        self.new_network = functools.partial(QNetwork, model, causal, in_features=n_features)
        self.guide = guide if learner.guide > 0 else None
        self.q_online = self.new_network()
        self.q_target = self.new_network()
        self.q_target.load_state_dict(self.q_online.state_dict())
        self.q_target.eval()  # the networks' modes never flip: CGRL's sampling is an argument (sample=)
        # learner.target_average > 1: the targets of the syncs before the last, newest first
        self.q_history = [self.new_network().eval() for _ in range(learner.target_average - 1)]
        for net in self.q_history:
            net.load_state_dict(self.q_target.state_dict())
        self.optimizer = FlatAdam(self.q_online, lr=learner.lr)
        aux = learner.aux_collision > 0
        self.constrained = learner.target_collision_pct > 0
        self.buffer = ReplayBuffer(learner.buffer_size, rows, n_features, labels=model.causal and causal.mask == "supervised",
                                   outcomes=aux, costs=self.constrained)
        # learner.target_collision_pct's Lagrange multiplier: the collision term's weight, from the penalty's
        self.multiplier = -learner.collision_penalty
        self._explored = False  # the running episode took an exploratory action (learner.lagrange_episodes)
        self.aux_head, self.aux_optimizer = None, None  # learner.aux_collision's head, outside the policy
        if aux:
            width = model.hidden * (2 if model.readout == "ego-mean" else 1)
            self.aux_head = torch.nn.Linear(width, 1)
            self.aux_optimizer = torch.optim.Adam(self.aux_head.parameters(), lr=learner.lr)
        self.episode_slots: list[int] = []  # buffer slots of the running episode's transitions (their outcome is unknown)
        self.pending: deque = deque()  # the episode's last n_step transitions, not yet in the buffer
        self.rng = np.random.default_rng(seed)  # exploration and replay sampling
        self.env_steps = 0
        self.updates = 0

    def epsilon(self) -> float:
        """Linear schedule from epsilon_start to epsilon over epsilon_decay_steps env steps (default 1.0 -> 0.05;
        Table II: constant 0.1)."""
        c = self.config
        return self._linear(c.epsilon_start, c.epsilon, c.epsilon_decay_steps)

    def learning_rate(self) -> float:
        """lr, or under learner.lr_decay_steps the linear schedule from lr to lr_final over
        that many env steps."""
        c = self.config
        return self._linear(c.lr, c.lr_final, c.lr_decay_steps) if c.lr_decay_steps else c.lr

    def _linear(self, start: float, end: float, steps: int) -> float:
        """The learner's schedules: linear from start to end over ``steps`` env steps, then end."""
        return start + min(self.env_steps / steps, 1.0) * (end - start)

    def greedy(self, obs: dict) -> int:
        """The online network's argmax for one observation: no autograd, no sampling, no
        module mode flips; the arrays are read in place (a batch of one is a view)."""
        return self.q_online.greedy_action(obs)

    def act(self, obs: dict) -> int:
        """epsilon-greedy on the online network; under learner.guide an exploratory action is
        the guide's with that probability, else uniform (no extra draw without a guide)."""
        if self.rng.random() < self.epsilon():
            self._explored = True  # this episode is not the greedy policy's (learner.lagrange_episodes)
            if self.guide is not None and self.rng.random() < self.config.guide:
                return int(self.guide(obs, self.rng))
            return int(self.rng.integers(3))
        return self.greedy(obs)

    def observe(self, obs: dict, action: int, reward: float, next_obs: dict, terminated: bool,
                truncated: bool, relevant: np.ndarray | None = None, crashed: bool = False) -> UpdateStats | None:
        """Stores a transition and runs the updates when they are due (the last one's stats).
        ``reward`` is the env's (the scenario's reward); ``crashed``: the step ended in a
        collision, which adds learner.collision_penalty to the stored reward (the replay only),
        or, under learner.target_collision_pct, the multiplier at sampling, and is its
        episode's outcome for learner.aux_collision. ``truncated`` ends the episode too: its
        pending n-step transitions enter the buffer. ``relevant``: obs' relevance labels
        (stored for causal.mask=supervised)."""
        c = self.config
        self._remember(obs, action, reward, next_obs, terminated, truncated, relevant, crashed)
        self.env_steps += 1
        if terminated or truncated:
            if self.constrained and (c.lagrange_episodes == "all" or not self._explored):  # dual ascent on its collision
                self.multiplier = max(0.0, self.multiplier + c.lagrange_lr * (float(crashed) - c.target_collision_pct / 100.0))
            self._explored = False
        if c.reset_every and self.env_steps % c.reset_every == 0:
            self.reset_online()
        if self.env_steps < c.learning_starts or self.buffer.size < c.batch_size or self.env_steps % c.train_frequency:
            return None
        if c.lr_decay_steps:
            self.optimizer.param_groups[0]["lr"] = self.learning_rate()
        for _ in range(c.gradient_steps):
            stats = self.update(self._sample())
        return stats

    def _remember(self, obs: dict, action: int, reward: float, next_obs: dict, terminated: bool, truncated: bool,
                  relevant: np.ndarray | None, crashed: bool) -> None:
        """The buffer's side of :meth:`observe`: the (n-step) transition with the penalty on a
        collision (none under the constraint, whose multiplier weighs the stored collisions at
        sampling), and its episode's outcome once the episode ends (learner.aux_collision)."""
        if not self.constrained:
            reward = reward + self.config.collision_penalty * float(crashed)
        self._store(obs, action, reward, next_obs, terminated, truncated, relevant, crashed)
        if self.buffer.outcome is not None and (terminated or truncated):
            self.buffer.outcome[self.episode_slots] = float(crashed)
            self.episode_slots.clear()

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

    def reset_online(self) -> None:
        """learner.reset_every's reset: the online network takes a fresh initialisation (drawn
        from torch's generator, as at construction) and Adam starts from zero moments. In
        place, so the flat parameter, its views and the fused kernels' cached lists stay
        valid; the target networks and the replay buffer are kept."""
        self.q_online.load_state_dict(self.new_network().state_dict())
        self.optimizer.state.clear()
        if self.aux_head is not None:  # learner.aux_collision's head reads the online embedding: it starts over too
            self.aux_head.reset_parameters()
            self.aux_optimizer.state.clear()

    def _sample(self) -> ReplayBatch:
        c = self.config
        if self.buffer.reserved:  # demonstrations: demo_ratio of the batch from them
            batch = self.buffer.sample_with_demos(c.batch_size, self.rng, c.demo_ratio)
        elif not c.prioritized:
            batch = self.buffer.sample(c.batch_size, self.rng)
        else:
            beta = self._linear(c.per_beta, 1.0, c.per_beta_steps)
            batch = self.buffer.sample_prioritized(c.batch_size, self.rng, c.per_alpha, beta)
        if batch.cost is not None:  # the constraint: the collisions weighted by the multiplier of now
            batch = batch._replace(rewards=batch.rewards - float(self.multiplier) * batch.cost)
        return batch

    def _store(self, obs: dict, action: int, reward: float, next_obs: dict, terminated: bool, truncated: bool,
               relevant: np.ndarray | None = None, crashed: bool = False) -> None:
        """n-step: a transition enters the buffer once n rewards follow it or its episode ends,
        with their discounted sum, the state n steps on and gamma^k for the k summed (and the
        discounted sum of their collisions, for the constraint). The pending observations are
        held by reference (the env builds fresh arrays each step)."""
        n, gamma = self.config.n_step, self.config.gamma
        self.pending.append((obs, action, reward, relevant, crashed))
        done = terminated or truncated
        while self.pending and (len(self.pending) == n or done):
            k = len(self.pending)  # rewards summed: n, or fewer at the episode's end
            ret = sum(r * gamma**i for i, (_, _, r, _, _) in enumerate(self.pending))
            cost = sum(float(hit) * gamma**i for i, (_, _, _, _, hit) in enumerate(self.pending)) if self.constrained else 0.0
            first_obs, first_action, _, first_relevant, _ = self.pending.popleft()
            if self.buffer.outcome is not None:
                self.episode_slots.append(self.buffer.position)
            self.buffer.add(first_obs, first_action, ret, next_obs, terminated, gamma**k, first_relevant, cost)
            if not done:
                break

    def update(self, batch: ReplayBatch) -> UpdateStats:
        """One gradient update on ``batch`` (paper eq. 15-17, CGRL's eq. 29 beside it).

        It reads top to bottom in one function on purpose (as CleanRL's ``dqn.py``): the TD
        target, the online forward, the loss, the step and the target sync, each flag (double,
        averaged target, prioritized replay, causal, auxiliary head) changing the maths at the
        one place it does, so the whole update is read in one screen rather than across
        helpers. On the fused kernels the same update runs in one call
        (:meth:`_update_by_hand`)."""
        c = self.config
        batch = batch.cropped()  # a no-op for the buffer's batches, which are cropped as drawn
        aux = self.aux_head is not None
        if not aux and batch.demo is None and self._by_hand(batch):  # on the fused kernels: the same loss and gradients in one call, no autograd
            return self._update_by_hand(batch)
        rows = batch.rows or batch.features.shape[1]  # CGRL draws its samples as for uncropped graphs (the same draws)
        with torch.no_grad():
            next_q_target = self.q_target(batch.next_features, batch.next_adjacency, sample=False)  # (B, A)
            if self.q_history:  # Averaged-DQN: the mean over the last target_average targets
                for net in self.q_history:
                    next_q_target = next_q_target + net(batch.next_features, batch.next_adjacency, sample=False)
                next_q_target = next_q_target / (len(self.q_history) + 1)
            if c.double:  # Double DQN: the online network picks, the target evaluates
                next_action = self.q_online(batch.next_features, batch.next_adjacency, sample=False).argmax(1, keepdim=True)
            else:  # DQN: max over the target network
                next_action = next_q_target.argmax(1, keepdim=True)
            next_q = next_q_target.gather(1, next_action).squeeze(1)  # (B,)
            td_target = batch.rewards + batch.discount * (1.0 - batch.terminated) * next_q  # eq. 16 (discount gamma^n)
        objective, causal_terms, causal, embedding = None, {}, None, None  # CGRL's objective and its logged terms
        fused_forward = getattr(self.q_online, "forward_with_objective", None)  # a QNetwork's; tests swap in others
        fused = (fused_forward(batch.features, batch.adjacency, rows=rows, relevant=batch.relevant)
                 if fused_forward and not aux else None)  # CGRL in one op, or None
        if fused is not None:
            q, objective, causal_terms = fused
        elif aux:  # the module path, for the embedding the auxiliary head reads
            (q, causal), embedding = self.q_online.forward_with_embedding(batch.features, batch.adjacency, sample=True, rows=rows)
        else:
            q, causal = self.q_online.forward_with_causal(batch.features, batch.adjacency, sample=True, rows=rows)  # (B, A), CGRL's terms or None
        q_taken = q.gather(1, batch.actions.unsqueeze(1)).squeeze(1)
        if batch.weights is None:
            td_loss = F.mse_loss(q_taken, td_target)  # eq. 17
        else:  # prioritized replay: importance-weighted, priorities from the new TD errors
            errors = q_taken - td_target
            td_loss = (batch.weights * errors.square()).mean()
            self.buffer.update_priorities(batch.index, errors.detach().numpy())
        if causal is not None:  # CGRL on the pure path: paper eq. 29, A* = the online network's greedy action
            from cgrl_sumo.learn.causal.objective import causal_objective

            objective, causal_terms = causal_objective(causal, q.detach().argmax(1), self.causal_config, batch.relevant)
        loss = td_loss if objective is None else td_loss + self.causal_config.beta * objective
        if batch.demo is not None and bool(batch.demo.any()):  # DQfD's large-margin loss on the demonstrations' rows
            margin = torch.full_like(q, c.demo_margin).scatter_(1, batch.actions.unsqueeze(1), 0.0)
            demo_loss = ((q + margin).max(1).values - q_taken)[batch.demo].mean()
            loss = loss + c.demo_weight * demo_loss
            causal_terms = causal_terms | {"demo": demo_loss.item()}
        if aux:
            aux_loss = self._aux_loss(embedding, batch.outcome)
            loss = loss + c.aux_collision * aux_loss
            causal_terms = causal_terms | {"aux": aux_loss.item()}
            self.aux_optimizer.zero_grad()

        self.optimizer.zero_grad(set_to_none=False)  # FlatAdam: one zero_ of the flat gradient the parameters' .grad view
        loss.backward()
        if aux:
            self.aux_optimizer.step()
        if c.max_grad_norm > 0 and isinstance(self.optimizer, FlatAdam):
            self.optimizer.clip_grad_norm(c.max_grad_norm)
        elif c.max_grad_norm > 0:  # an optimiser set from outside (tests swap in SGD)
            torch.nn.utils.clip_grad_norm_([p for g in self.optimizer.param_groups for p in g["params"]], c.max_grad_norm)
        self.optimizer.step()

        return self._finish_update(loss, td_loss, causal_terms)

    def _aux_loss(self, embedding: Tensor, outcome: Tensor) -> Tensor:
        """learner.aux_collision's binary cross-entropy over the transitions whose episode has
        ended (0 when none has)."""
        logits = self.aux_head(embedding).squeeze(1)  # (B,)
        known = outcome >= 0
        if not bool(known.any()):
            return logits.sum() * 0.0
        return F.binary_cross_entropy_with_logits(logits[known], outcome[known])

    def _finish_update(self, loss: Tensor, td_loss: Tensor, causal_terms: dict) -> UpdateStats:
        c = self.config
        self.updates += 1
        if self.updates % c.target_update == 0:  # sync (Table II: a hard copy every 5000)
            self.sync_target()
        return UpdateStats(loss.item(), td_loss.item(), causal_terms)

    def sync_target(self) -> None:
        """The target network moves tau of the way to the online one (tau 1: a hard copy).
        In place, so the fused kernels' cached parameter lists stay valid. Under
        learner.target_average, the outgoing target first joins the history: the oldest
        network takes its weights (one copy) and moves to the front."""
        if self.q_history:
            oldest = self.q_history.pop()
            oldest.load_state_dict(self.q_target.state_dict())
            self.q_history.insert(0, oldest)
        tau = self.config.tau
        if tau >= 1.0:
            self.q_target.load_state_dict(self.q_online.state_dict())
            return
        with torch.no_grad():  # every entry is a float parameter (the networks hold no buffers)
            target, online = self.q_target.state_dict(), self.q_online.state_dict()
            torch._foreach_lerp_(list(target.values()), [online[name] for name in target], tau)

    def _by_hand(self, batch: ReplayBatch) -> bool:
        """Whether the update may skip autograd: QNetworks on the fused kernel, online and
        targets (CGRL where its training forward is fused: a gate mask, lambda_info 0), with
        the flat optimiser."""
        nets = [self.q_online, self.q_target, *self.q_history]
        return (all(type(net) is QNetwork for net in nets) and isinstance(self.optimizer, FlatAdam)
                and self.q_online.fused_step_usable(batch.features))

    def _update_by_hand(self, batch: ReplayBatch) -> UpdateStats:
        """The update without autograd, for the per-update cost of its graph and engine and of
        the ~60 small ops around it: one kernel call (:meth:`QNetwork.fused_update`) computes
        the TD target, writes dL/dQ out (the MSE's 2 (Q(s,a) - y) / B on the taken actions,
        times the importance weights under prioritized replay) and the parameters' gradients
        into the flat gradient, CGRL's with its objective at weight beta. What
        ``loss.backward()`` through :class:`FusedQNetwork` and :class:`FusedCausalVGAE`
        computes, bitwise for a power-of-two batch (tests/test_learner.py)."""
        c = self.config
        self.optimizer.zero_grad()
        step = self.q_online.fused_update([self.q_target, *self.q_history], batch, c.double, self.causal_config.beta)
        if batch.weights is not None:  # prioritized replay, as in update()
            self.buffer.update_priorities(batch.index, step.errors.numpy())
        if c.max_grad_norm > 0:
            self.optimizer.clip_grad_norm(c.max_grad_norm)
        self.optimizer.step()
        return self._finish_update(step.loss, step.td_loss, step.terms)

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
        } | ({} if self.aux_head is None else {"aux_head": self.aux_head.state_dict(),
                                                "aux_optimizer": self.aux_optimizer.state_dict()}) | (
            {"q_history": [net.state_dict() for net in self.q_history]} if self.q_history else {})

    def load_state_dict(self, state: dict) -> None:
        self.q_online.load_state_dict(state["q_online"])
        self.q_target.load_state_dict(state["q_target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.buffer.load_state_dict(state["buffer"], self.config.gamma)
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        self.env_steps, self.updates = int(state["env_steps"]), int(state["updates"])
        self.multiplier = float(state.get("multiplier", -self.config.collision_penalty))
        if self.aux_head is not None:
            if "aux_head" not in state:
                raise KeyError("aux_head (the checkpoint was trained without learner.aux_collision)")
            self.aux_head.load_state_dict(state["aux_head"])
            self.aux_optimizer.load_state_dict(state["aux_optimizer"])
        saved = state.get("q_history", [])
        if len(saved) != len(self.q_history):
            raise KeyError(f"q_history ({len(saved)} earlier targets saved; learner.target_average "
                           f"{self.config.target_average} keeps {len(self.q_history)})")
        for net, net_state in zip(self.q_history, saved):
            net.load_state_dict(net_state)
