"""Replay buffer and the (Double, Dueling) DQN learner (paper IV-C, Table II).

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
from cgrl_sumo.learn.qnetwork import QNetwork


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
    weights: Tensor | None = None  # (B,) importance-sampling weights (prioritized replay), else None
    index: np.ndarray | None = None  # (B,) buffer slots drawn (to update their priorities)
    relevant: Tensor | None = None  # (B, N) SUMO's relevance labels of ``features``' rows (causal.mask=supervised)
    rows: int | None = None  # the graphs' row count before a crop (:meth:`cropped`); None: not cropped
    outcome: Tensor | None = None  # (B,) 1.0 if the transition's episode ended in a collision, 0.0 if not, -1.0 not yet known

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
    a maximum over its slots, not a pass over its features.
    """

    def __init__(self, capacity: int, rows: int, n_features: int = 7, labels: bool = False, outcomes: bool = False):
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
        self.priority = np.zeros(capacity, dtype=np.float64)  # prioritized replay's p_i (unused otherwise)
        # privileged labels of obs' rows, kept only when the learner trains on them (supervised mask)
        self.relevant = np.zeros((capacity, N), dtype=np.uint8) if labels else None
        self.outcome = np.zeros(capacity, dtype=np.float32) if outcomes else None  # learner.aux_collision's labels
        self.rows = np.zeros(capacity, dtype=np.uint8)  # rows_used of features, next_features (derived; not saved)
        self.next_rows = np.zeros(capacity, dtype=np.uint8)
        self.max_priority = 1.0

    def add(self, obs: dict, action: int, reward: float, next_obs: dict, terminated: bool, discount: float,
            relevant: np.ndarray | None = None) -> None:
        """``reward`` is the discounted sum of the rewards up to ``next_obs``, ``discount`` gamma^k for k of them;
        ``relevant`` the (N,) relevance labels of obs' rows when the learner trains on them."""
        i = self.position
        if self.relevant is not None:
            self.relevant[i] = 0 if relevant is None else relevant
        if self.outcome is not None:
            self.outcome[i] = -1.0  # known when the episode ends (:meth:`DQNLearner.observe`)
        self.features[i], self.adjacency[i] = obs["features"], obs["adjacency"]
        self.actions[i], self.rewards[i], self.terminated[i] = action, reward, float(terminated)
        self.discount[i] = discount
        self.next_features[i], self.next_adjacency[i] = next_obs["features"], next_obs["adjacency"]
        self.rows[i], self.next_rows[i] = rows_used(self.features[i : i + 1])[0], rows_used(self.next_features[i : i + 1])[0]
        self.priority[i] = self.max_priority  # a new transition is drawn at least once soon
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> ReplayBatch:
        index = rng.integers(0, self.size, batch_size)
        return self.batch(index)

    def sample_prioritized(self, batch_size: int, rng: np.random.Generator, alpha: float, beta: float) -> ReplayBatch:
        """Proportional prioritized sampling with importance weights normalised by their
        maximum (an O(size) cumulative sum: the buffer of a 1000-episode run holds ~7000)."""
        p = self.priority[: self.size] ** alpha
        cumulative = np.cumsum(p)
        index = np.minimum(np.searchsorted(cumulative, rng.random(batch_size) * cumulative[-1], side="right"), self.size - 1)
        probability = p[index] / cumulative[-1]
        weights = (self.size * probability) ** -beta
        return self.batch(index)._replace(weights=torch.from_numpy((weights / weights.max()).astype(np.float32)), index=index)

    def update_priorities(self, index: np.ndarray, td_errors: np.ndarray) -> None:
        priority = np.abs(td_errors) + 1e-3
        self.priority[index] = priority
        self.max_priority = max(self.max_priority, float(priority.max()))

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
            outcome=None if self.outcome is None else t(self.outcome[index]),
        )

    ARRAYS = ("features", "adjacency", "actions", "rewards", "next_features", "next_adjacency", "terminated", "discount", "priority",
              "relevant", "outcome")

    def state_dict(self) -> dict:
        """The filled part only, so a checkpoint is as small as the data."""
        return ({"size": self.size, "position": self.position, "max_priority": self.max_priority}
                | {k: getattr(self, k)[: self.size].copy() for k in self.ARRAYS if getattr(self, k) is not None})

    def load_state_dict(self, state: dict, gamma: float) -> None:
        """``gamma`` fills the discounts of a buffer saved before they were stored (1-step);
        priorities saved before prioritized replay existed are all 1."""
        self.size, self.position = int(state["size"]), int(state["position"])
        self.max_priority = float(state.get("max_priority", 1.0))
        for k in self.ARRAYS:
            if getattr(self, k) is not None:
                getattr(self, k)[: self.size] = state[k] if k in state else {"priority": 1.0, "relevant": 0, "outcome": -1.0}.get(k, gamma)
        self.rows[: self.size], self.next_rows[: self.size] = rows_used(self.features[: self.size]), rows_used(self.next_features[: self.size])


class FlatAdam:
    """Adam (torch's fused kernel) on one flat tensor holding every parameter of ``module``.

    The module's parameters become views into the flat parameter and their ``.grad`` views
    into its gradient, so autograd accumulates into it in place; Adam's step, the gradient
    norm and the zeroing then run on one tensor each instead of one per parameter (28 for
    gcn-gat-d3qn: step, norm and zeroing 0.23 + 0.17 + 0.05 ms against 0.07 + 0.06 + 0.005,
    measured here), with the same maths. The module's ``state_dict``/``load_state_dict`` are
    unchanged (they copy in place).

    Not a ``torch.optim.Optimizer``: building one imports ``torch._dynamo`` (1.8 s of every
    process that trains, measured here), for nothing this optimiser uses. It keeps the
    interface the learner, the tests and the checkpoints use: ``param_groups``, ``state``
    keyed by the flat parameter, and ``torch.optim.Adam(fused=True)``'s ``state_dict``
    format, so checkpoints load either way; a per-parameter Adam state (checkpoints
    written before the flat parameter) loads by concatenating its moments in parameter order.
    """

    # torch.optim.Adam(fused=True)'s group entries besides lr and params, as its state_dict writes them
    DEFAULTS = {"betas": (0.9, 0.999), "eps": 1e-8, "weight_decay": 0, "amsgrad": False, "maximize": False, "foreach": None,
                "capturable": False, "differentiable": False, "fused": True, "decoupled_weight_decay": False}

    def __init__(self, module: torch.nn.Module, lr: float):
        params = list(module.parameters())
        flat = torch.nn.Parameter(torch.cat([p.detach().reshape(-1) for p in params]))
        flat.grad = torch.zeros_like(flat)
        self.offsets = np.cumsum([0] + [p.numel() for p in params[:-1]]).tolist()  # where each parameter starts
        for p, offset in zip(params, self.offsets):
            p.data = flat.data[offset : offset + p.numel()].view_as(p)
            p.grad = flat.grad[offset : offset + p.numel()].view_as(p)
        self.param_groups = [{"lr": lr, **self.DEFAULTS, "params": [flat]}]
        self.state: dict[Tensor, dict[str, Tensor]] = {}  # the flat parameter's step and moments, after the first step

    @property
    def flat(self) -> torch.nn.Parameter:
        return self.param_groups[0]["params"][0]

    def zero_grad(self, set_to_none: bool = False) -> None:
        """Zeroes the flat gradient in place (never None: the parameters' .grad are its views)."""
        self.flat.grad.zero_()

    @torch.no_grad()
    def step(self) -> None:
        """The call ``torch.optim.Adam(fused=True).step()`` makes for our one group and
        parameter, without its per-step Python bookkeeping (about 0.35 ms of a 0.45 ms step
        here): the state starts as Adam's does (step 0 in float32, zero moments), then the
        step count moves by one and torch's fused kernel updates the parameter and moments."""
        group, flat = self.param_groups[0], self.flat
        state = self.state.get(flat)
        if state is None:
            state = self.state[flat] = {"step": torch.zeros((), dtype=torch.float32), "exp_avg": torch.zeros_like(flat),
                                        "exp_avg_sq": torch.zeros_like(flat)}
        state["step"] += 1
        torch._fused_adam_([flat], [flat.grad], [state["exp_avg"]], [state["exp_avg_sq"]], [], [state["step"]], amsgrad=False,
                           lr=group["lr"], beta1=group["betas"][0], beta2=group["betas"][1], weight_decay=0.0, eps=group["eps"],
                           maximize=False, grad_scale=None, found_inf=None)

    @torch.no_grad()
    def clip_grad_norm(self, max_norm: float) -> Tensor:
        """``torch.nn.utils.clip_grad_norm_`` on the flat gradient (the same maths in three ops):
        scales it by min(1, max_norm / (norm + 1e-6)); returns the norm before clipping."""
        grad = self.flat.grad
        norm = torch.linalg.vector_norm(grad)
        grad.mul_((max_norm / (norm + 1e-6)).clamp(max=1.0))
        return norm

    def state_dict(self) -> dict:
        """``torch.optim.Adam``'s format: the state under parameter index 0, the group's
        entries with ``params: [0]`` (the tensors are the optimiser's own, as torch's are)."""
        group = {k: v for k, v in self.param_groups[0].items() if k != "params"} | {"params": [0]}
        return {"state": {0: self.state[self.flat]} if self.state else {}, "param_groups": [group]}

    def load_state_dict(self, state_dict: dict) -> None:
        """Takes a state of this optimiser, of ``torch.optim.Adam`` over the flat parameter,
        or of ``torch.optim.Adam`` over the module's parameters; the group's hyperparameters
        come from it, as torch's ``load_state_dict`` takes them. The tensors are copied (torch
        would keep, and step, the given ones). A state of another shape, or with an option the
        step does not implement (amsgrad, maximize, weight decay): ValueError."""
        groups = state_dict["param_groups"]
        if len(groups) != 1:
            raise ValueError(f"optimizer: {len(groups)} parameter groups saved, 1 expected")
        group, saved = groups[0], state_dict["state"]
        unsupported = [key for key in ("amsgrad", "maximize", "weight_decay") if group.get(key)]
        if unsupported:
            raise ValueError(f"optimizer: {', '.join(unsupported)} set in the saved state; FlatAdam's step has none of them")
        flat = self.flat
        if len(group["params"]) == len(self.offsets) > 1:  # a per-parameter state: one moment per parameter
            per_param = [saved.get(k) for k in group["params"]]
            state = None
            if all(s is not None for s in per_param):
                state = {"step": per_param[0]["step"]} | {
                    key: torch.cat([s[key].reshape(-1) for s in per_param]) for key in ("exp_avg", "exp_avg_sq")}
        elif len(group["params"]) == 1:
            state = saved.get(group["params"][0])
        else:
            raise ValueError(f"optimizer: a parameter group of {len(group['params'])} parameters saved, "
                             f"1 or {len(self.offsets)} expected")
        if state is not None:
            for key in ("exp_avg", "exp_avg_sq"):
                if state[key].shape != flat.shape:
                    raise ValueError(f"optimizer: {key} has {state[key].numel()} entries, the parameters {flat.numel()}")
            state = {"step": state["step"].to(torch.float32).clone(),
                     "exp_avg": state["exp_avg"].to(flat.dtype).clone(), "exp_avg_sq": state["exp_avg_sq"].to(flat.dtype).clone()}
        self.param_groups = [{k: v for k, v in group.items() if k != "params"} | {"params": [flat]}]
        self.state = {} if state is None else {flat: state}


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
        self.buffer = ReplayBuffer(learner.buffer_size, rows, n_features, labels=model.causal and causal.mask == "supervised",
                                   outcomes=aux)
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
            if self.guide is not None and self.rng.random() < self.config.guide:
                return int(self.guide(obs, self.rng))
            return int(self.rng.integers(3))
        return self.greedy(obs)

    def observe(self, obs: dict, action: int, reward: float, next_obs: dict, terminated: bool,
                truncated: bool, relevant: np.ndarray | None = None, crashed: bool = False) -> UpdateStats | None:
        """Stores a transition and runs the updates when they are due (the last one's stats).
        ``truncated`` ends the episode too: its pending n-step transitions enter the buffer.
        ``relevant``: obs' relevance labels (stored for causal.mask=supervised). ``crashed``:
        the step ended in a collision (its episode's outcome, for learner.aux_collision)."""
        self._store(obs, action, reward, next_obs, terminated, truncated, relevant)
        if self.buffer.outcome is not None and (terminated or truncated):
            self.buffer.outcome[self.episode_slots] = float(crashed)
            self.episode_slots.clear()
        self.env_steps += 1
        c = self.config
        if c.reset_every and self.env_steps % c.reset_every == 0:
            self.reset_online()
        if self.env_steps < c.learning_starts or self.buffer.size < c.batch_size or self.env_steps % c.train_frequency:
            return None
        if c.lr_decay_steps:
            self.optimizer.param_groups[0]["lr"] = self.learning_rate()
        for _ in range(c.gradient_steps):
            stats = self.update(self._sample())
        return stats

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
        if not c.prioritized:
            return self.buffer.sample(c.batch_size, self.rng)
        beta = self._linear(c.per_beta, 1.0, c.per_beta_steps)
        return self.buffer.sample_prioritized(c.batch_size, self.rng, c.per_alpha, beta)

    def _store(self, obs: dict, action: int, reward: float, next_obs: dict, terminated: bool, truncated: bool,
               relevant: np.ndarray | None = None) -> None:
        """n-step: a transition enters the buffer once n rewards follow it or its episode ends,
        with their discounted sum, the state n steps on and gamma^k for the k summed. The
        pending observations are held by reference (the env builds fresh arrays each step)."""
        n, gamma = self.config.n_step, self.config.gamma
        self.pending.append((obs, action, reward, relevant))
        done = terminated or truncated
        while self.pending and (len(self.pending) == n or done):
            k = len(self.pending)  # rewards summed: n, or fewer at the episode's end
            ret = sum(r * gamma**i for i, (_, _, r, _) in enumerate(self.pending))
            first_obs, first_action, _, first_relevant = self.pending.popleft()
            if self.buffer.outcome is not None:
                self.episode_slots.append(self.buffer.position)
            self.buffer.add(first_obs, first_action, ret, next_obs, terminated, gamma**k, first_relevant)
            if not done:
                break

    def update(self, batch: ReplayBatch) -> UpdateStats:
        c = self.config
        batch = batch.cropped()  # a no-op for the buffer's batches, which are cropped as drawn
        aux = self.aux_head is not None
        if not aux and self._by_hand(batch):  # on the fused kernels: the same loss and gradients in one call, no autograd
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
