"""The learner's settings (:class:`LearnerConfig`): D3QN and the parts it composes (paper
IV-C, Table II), grouped as the learner reads them: the TD target, the optimiser,
exploration, the replay and its schedule, demonstrations, the collision constraint."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from cgrl_sumo.config.checks import non_negative, positive, require

# learner.demo_policy: the policies that play demonstrations. "sumo": SUMO's own driver, a
# privileged teacher (its junction model knows every foe's route and right of way), at
# training only; its actions are the ladder's read off its speed (DEMO_SPEED_BAND).
DEMONSTRATORS = ("gap", "sumo")
DEMO_SPEED_BAND = 0.5  # [m/s] SUMO's driver's speed change over a decision that reads as accelerate / decelerate
LAGRANGE_EPISODES = ("greedy", "all")  # LearnerConfig.lagrange_episodes

# The commit that still has the retired options, named in their messages and in docs/design.md.
RETIRED_AT = "fc11c2c"


@dataclass(frozen=True)
class LearnerConfig:
    """D3QN (paper IV-C) and its parts: the departures from Table II that make it learn in
    1000 episodes (preset "table2" restores Table II), learning from demonstrations and a
    collision-rate constraint, each off unless set."""

    # -- the TD target (eq. 15-17)
    double: bool = True  # Double-DQN target: Q_target(s', argmax_a Q_online(s', a))
    gamma: float = 0.95  # discount (Table II)
    n_step: int = 3  # n-step TD target: r_t + ... + gamma^(n-1) r_(t+n-1) + gamma^n Q(s_(t+n)) (Table II: 1)
    target_update: int = 500  # [gradient updates] target sync period (Table II: 5000, i.e. at most one sync)
    # Each sync moves the target tau of the way to the online network (Polyak averaging, as
    # Stable-Baselines3's DQN): 1.0 is the hard copy of Table II; e.g. tau 0.005 with
    # target_update 1 is a soft target that lags about 200 updates.
    tau: float = 1.0
    # Added to a collision step's reward in the replay only: the learner trains on r_c = -2 - 13
    # = -15; logged and evaluated returns stay the scenario's (paper eq. 5). Table II: 0.
    collision_penalty: float = -13.0

    # -- the optimiser
    lr: float = 5e-4  # Adam learning rate (Table II: 1e-4; 5x, as only ~6000 updates happen)
    max_grad_norm: float = 10.0  # gradient clipping (0 disables)

    # -- exploration
    epsilon: float = 0.05  # final exploration rate (Table II: constant 0.1)
    epsilon_start: float = 1.0  # initial exploration rate, decayed linearly (Table II: 0.1, no decay)
    epsilon_decay_steps: int = 3000  # [env steps] linear decay from epsilon_start to epsilon (~half the budget)

    # -- the replay and the update schedule
    buffer_size: int = 100_000  # replay memory (Table II)
    batch_size: int = 64  # mini-batch (Table II)
    learning_starts: int = 200  # [env steps] before the first update
    train_frequency: int = 1  # [env steps] between two updates
    gradient_steps: int = 1  # updates each time one is due (replay ratio)

    # -- learning from demonstrations (DQfD, Hester et al. 2018; 0 episodes disables)
    # Before the first episode, demo_episodes episodes of the demonstrator (DEMONSTRATORS: the
    # `gap` rule at demo_gap_distance / demo_gap_horizon, or SUMO's driver) are played on seeds
    # of the run's own, with the training reward, and kept for good in the replay buffer beside
    # the agent's transitions; demo_pretrain updates on them alone come first; then every batch
    # draws demo_ratio of its rows from them, and those rows add DQfD's large-margin loss
    # max_a [Q(s, a) + demo_margin 1(a != a_E)] - Q(s, a_E) at weight demo_weight. The update
    # then runs on the module path. Demonstration episodes count in the run's budget beside its
    # own (the training summary, results.csv's demo_episodes).
    demo_episodes: int = 0
    demo_policy: str = "gap"  # one of DEMONSTRATORS
    demo_ratio: float = 0.25  # share of each batch drawn from the demonstrations
    demo_margin: float = 0.8  # the large-margin loss's margin
    demo_weight: float = 1.0  # weight of the large-margin loss
    demo_pretrain: int = 1000  # [gradient updates] on the demonstrations alone, before the first episode
    demo_gap_distance: float = 3.0  # [m] the demonstrating gap rule's safe distance
    demo_gap_horizon: float = 4.0  # [s] the demonstrating gap rule's horizon

    # -- a collision-rate constraint (0 disables)
    # The C.R. [%] of training episodes the user accepts. The weight of the collision term
    # becomes a Lagrange multiplier learned by dual ascent after each episode,
    # lambda <- max(0, lambda + lagrange_lr (crashed - target)), from -collision_penalty; the
    # replay keeps each transition's discounted collisions apart from its reward and the TD
    # target reads r - lambda c with the multiplier of now (constrained RL, Altman 1999; the
    # RCPO of Tessler et al. 2019 in DQN's setting).
    target_collision_pct: float = 0.0
    lagrange_lr: float = 1.0  # [reward per episode] the multiplier's step size
    # The episodes the dual step reads: "greedy", those in which the agent took no exploratory
    # action (the C.R. of the policy being learned, which is what the target states); "all",
    # every training episode (exploration's collisions too, so early on far above the target).
    lagrange_episodes: str = "greedy"  # one of LAGRANGE_EPISODES

    # Fields that left the learner. Renamed: a saved run's config.json reads them under the new
    # name; --set and experiment files get one line naming it. Retired (the learners-frontier
    # study found that none moves a learner off its line; commit RETIRED_AT has them): a saved
    # run at the retired field's value of no effect loads, any other value and any --set is one
    # line naming that commit.
    RENAMED: ClassVar[dict[str, str]] = {"guide_distance": "demo_gap_distance", "guide_horizon": "demo_gap_horizon"}
    RETIRED: ClassVar[dict[str, object]] = {
        "target_average": 1, "lr_decay_steps": 0, "lr_final": 5e-5, "prioritized": False, "per_alpha": 0.6,
        "per_beta": 0.4, "per_beta_steps": 7000, "aux_collision": 0.0, "guide": 0.0, "reset_every": 0,
    }
    # the retired fields that switch a retired option on (the others only tune one)
    RETIRED_SWITCHES: ClassVar[tuple[str, ...]] = ("target_average", "lr_decay_steps", "prioritized", "aux_collision", "guide",
                                                    "reset_every")

    def __post_init__(self) -> None:
        require(0.0 <= self.gamma <= 1.0, "gamma", "must be in [0, 1]")
        for name in ("buffer_size", "batch_size", "target_update", "train_frequency", "epsilon_decay_steps", "gradient_steps",
                     "n_step"):
            require(getattr(self, name) >= 1, name, "must be >= 1")
        require(0.0 < self.tau <= 1.0, "tau", f"must be in (0, 1], got {self.tau}")
        require(self.collision_penalty <= 0.0, "collision_penalty", f"must be <= 0 (a penalty), got {self.collision_penalty}")
        positive(self, "lr")
        non_negative(self, "max_grad_norm")
        for name in ("epsilon", "epsilon_start"):
            require(0.0 <= getattr(self, name) <= 1.0, name, "must be in [0, 1]")
        require(self.learning_starts >= 0, "learning_starts", "must be >= 0")
        require(self.demo_policy in DEMONSTRATORS, "demo_policy",
                f"unknown demonstrator {self.demo_policy!r} (known: {', '.join(DEMONSTRATORS)})")
        require(self.demo_episodes >= 0, "demo_episodes", f"must be >= 0 (0: no demonstrations), got {self.demo_episodes}")
        require(self.demo_pretrain >= 0, "demo_pretrain", f"must be >= 0, got {self.demo_pretrain}")
        require(0.0 < self.demo_ratio < 1.0, "demo_ratio", f"must be in (0, 1) (a share of each batch), got {self.demo_ratio}")
        non_negative(self, "demo_margin", "demo_weight")
        positive(self, "demo_gap_distance", "demo_gap_horizon")
        require(self.target_collision_pct == 0.0 or 0.0 < self.target_collision_pct < 100.0, "target_collision_pct",
                f"must be in (0, 100) [%] (0: no constraint), got {self.target_collision_pct}")
        positive(self, "lagrange_lr")
        require(self.lagrange_episodes in LAGRANGE_EPISODES, "lagrange_episodes",
                f"must be greedy or all, got {self.lagrange_episodes!r}")

    @classmethod
    def moved(cls, name: str) -> str | None:
        """Where a field that is not the learner's went, as the one line a setting of it gets;
        None for a name that never was a field."""
        if name in cls.RENAMED:
            return f"renamed to {cls.RENAMED[name]}"
        if name in cls.RETIRED:
            return (f"retired from the learner (none of its options moved a learner off its line: docs/studies/learners-frontier; "
                    f"commit {RETIRED_AT} has it)")
        return None

    @classmethod
    def from_saved(cls, values: dict) -> dict:
        """A saved run's learner section (config.json) in today's fields: renamed fields under
        their new names, retired ones dropped where they are at their value of no effect.
        Raises KeyError naming a retired field the run was trained with."""
        kept = {}
        for name, value in values.items():
            if name in cls.RETIRED:
                default = cls.RETIRED[name]
                inert = name not in cls.RETIRED_SWITCHES or (value == default if not isinstance(default, float)
                                                             else math.isclose(float(value), default))
                if not inert:
                    raise KeyError(name)
                continue
            kept[cls.RENAMED.get(name, name)] = value
        return kept
