"""A training run's settings (:class:`RunConfig`) and the nesting of every learning section
(:class:`TrainConfig`), saved as a run's config.json."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from cgrl_sumo.config.checks import require
from cgrl_sumo.config.learner import LearnerConfig
from cgrl_sumo.config.model import CausalConfig, ModelConfig
from cgrl_sumo.config.road_users import CyclistConfig, PedestrianConfig
from cgrl_sumo.config.scenario import EgoConfig, EnvConfig, GraphConfig, RewardConfig, TrafficConfig


@dataclass(frozen=True)
class RunConfig:
    """One training run: what to train on and where to write it."""

    backend: str = "sumo"  # simulator backend
    scenario: str = "left"  # bundled task name or path to a scenario XML
    model: str = "cgrl"  # model preset name (cgrl_sumo.learn.presets.MODEL_PRESETS)
    preset: str = "default"  # learner preset name (cgrl_sumo.learn.presets.LEARNER_PRESETS): default or table2
    episodes: int = 1000  # training episodes (paper: 1000)
    seed: int = 0  # master seed; env seeds and torch seeds derive from it
    checkpoint_every: int = 100  # [episodes] between checkpoints
    torch_threads: int = 1  # torch threads of the learner (small graphs run many times slower on 2; docs/design.md)
    out: str = "runs"  # parent folder of run folders
    # [episodes] keep the online network's weights after each of these many episodes
    # (snapshots/episode-NNNNNN.pt, ~0.1 MB each): `cgrl-sumo budget` evaluates them (budget curves)
    snapshots: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        require(1 <= self.episodes < 1_000_000, "episodes", "must be in [1, 1000000) (episode seeds are seed * 1e6 + episode)")
        require(self.checkpoint_every >= 1, "checkpoint_every", "must be >= 1")
        require(self.torch_threads >= 1, "torch_threads", "must be >= 1")
        require(all(k >= 1 for k in self.snapshots), "snapshots", f"episode counts must be >= 1, got {self.snapshots}")
        # training env seeds are seed * 1e6 + episode; evaluation seeds start at 5e8
        require(0 <= self.seed < 500, "seed", f"must be in [0, 500) so training and evaluation seeds stay disjoint, got {self.seed}")


@dataclass(frozen=True)
class TrainConfig:
    """Everything a run needs, nested; saved as config.json in the run folder."""

    run: RunConfig = field(default_factory=RunConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    causal: CausalConfig = field(default_factory=CausalConfig)


# Sections by name: the scenario XML's elements, and what ``train --set`` adds to them.
SCENARIO_SECTIONS: dict[str, type] = {
    "env": EnvConfig, "ego": EgoConfig, "traffic": TrafficConfig, "reward": RewardConfig, "graph": GraphConfig,
    "pedestrians": PedestrianConfig, "cyclists": CyclistConfig,
}
TRAIN_SECTIONS = tuple(f.name for f in dataclasses.fields(TrainConfig))  # run, model, learner, causal
