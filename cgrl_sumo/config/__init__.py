"""Typed configuration, one frozen dataclass per concern, one module per layer's settings.

Every field carries its unit and one-line meaning. Values are validated at construction:
a bad value raises :class:`~cgrl_sumo.errors.ConfigError` naming the field at once.

- :mod:`~cgrl_sumo.config.scenario`: what a scenario XML holds (env, ego, traffic, reward, graph).
- :mod:`~cgrl_sumo.config.road_users`: its pedestrians, cyclists and the HVs' vehicle mix.
- :mod:`~cgrl_sumo.config.model`: the Q-network and CGRL's causal module.
- :mod:`~cgrl_sumo.config.learner`: the learner and the parts it composes.
- :mod:`~cgrl_sumo.config.run`: a training run, and the nesting saved as its config.json.
- :mod:`~cgrl_sumo.config.build`: building any of them from plain values, recursively.
- :mod:`~cgrl_sumo.config.settings`: the command line's ``--set SECTION.FIELD=VALUE``.
- :mod:`~cgrl_sumo.config.experiment`: experiment files (``--config``, TOML).
"""

from cgrl_sumo.config.build import build, json_ready, override, to_dict
from cgrl_sumo.config.experiment import experiment_pairs, experiment_text, read_experiment
from cgrl_sumo.config.learner import DEMO_SPEED_BAND, DEMONSTRATORS, LearnerConfig
from cgrl_sumo.config.model import ENCODERS, MASKS, PRIVILEGED_MASKS, READOUTS, CausalConfig, ModelConfig
from cgrl_sumo.config.road_users import KINDS, MIX_TYPES, CyclistConfig, PedestrianConfig
from cgrl_sumo.config.run import SCENARIO_SECTIONS, TRAIN_SECTIONS, RunConfig, TrainConfig
from cgrl_sumo.config.scenario import (
    APPROACH_PREDICTIONS,
    DEMANDS,
    FRAMES,
    GRAPH_RULES,
    EgoConfig,
    EnvConfig,
    GraphConfig,
    RewardConfig,
    TrafficConfig,
)
from cgrl_sumo.config.settings import split_settings

__all__ = [
    "APPROACH_PREDICTIONS", "DEMANDS", "DEMONSTRATORS", "DEMO_SPEED_BAND", "ENCODERS", "FRAMES", "GRAPH_RULES", "KINDS", "MASKS", "MIX_TYPES",
    "PRIVILEGED_MASKS", "READOUTS", "SCENARIO_SECTIONS", "TRAIN_SECTIONS", "CausalConfig", "CyclistConfig", "EgoConfig", "EnvConfig",
    "GraphConfig", "LearnerConfig", "ModelConfig", "PedestrianConfig", "RewardConfig", "RunConfig", "TrafficConfig", "TrainConfig", "build",
    "experiment_pairs", "experiment_text", "json_ready", "override", "read_experiment", "split_settings", "to_dict",
]
