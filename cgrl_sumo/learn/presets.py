"""The seven models by name (paper V-B4). A name is a preset of independent flags:
encoder kind, dueling head, Double-DQN target, causal adjacency."""

from __future__ import annotations

from cgrl_sumo.errors import InputError

MODEL_PRESETS: dict[str, dict[str, dict]] = {
    "gcn-dqn": {"model": {"encoder": "gcn", "dueling": False}, "learner": {"double": False}},
    "gcn-double-dqn": {"model": {"encoder": "gcn", "dueling": False}, "learner": {"double": True}},
    "gcn-dueling-dqn": {"model": {"encoder": "gcn", "dueling": True}, "learner": {"double": False}},
    "gcn-d3qn": {"model": {"encoder": "gcn", "dueling": True}, "learner": {"double": True}},
    "gat-d3qn": {"model": {"encoder": "gat", "dueling": True}, "learner": {"double": True}},
    "gcn-gat-d3qn": {"model": {"encoder": "gcn-gat", "dueling": True}, "learner": {"double": True}},
    "cgrl": {"model": {"encoder": "gcn-gat", "dueling": True, "causal": True}, "learner": {"double": True}},
}
MODELS = tuple(MODEL_PRESETS)

# Learner presets (``train --preset``), applied before the model preset. "default" is the
# LearnerConfig defaults: a configuration that learns in the paper's 1000 episodes of ~5-8
# decisions. "table2" is the paper's Table II as written; with its target synced every
# 5000 updates it syncs at most once in 1000 short episodes and the greedy policy stays
# that of the random network (docs/design.md).
LEARNER_PRESETS_VALUES: dict[str, dict[str, dict]] = {
    "default": {},
    "table2": {"learner": {"target_update": 5000, "lr": 1e-4, "epsilon": 0.1, "epsilon_start": 0.1, "epsilon_decay_steps": 1,
                           "n_step": 1, "collision_penalty": 0.0}},
}
LEARNER_PRESETS = tuple(LEARNER_PRESETS_VALUES)


def learner_preset(name: str) -> dict[str, dict]:
    if name not in LEARNER_PRESETS_VALUES:
        raise InputError(f"preset: unknown learner preset {name!r} (known: {', '.join(LEARNER_PRESETS)})")
    return LEARNER_PRESETS_VALUES[name]


def preset(name: str) -> dict[str, dict]:
    """The config overrides of a model name; unknown names are an InputError."""
    if name not in MODEL_PRESETS:
        raise InputError(f"model: unknown model {name!r} (known: {', '.join(MODELS)})")
    return MODEL_PRESETS[name]
