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


def preset(name: str) -> dict[str, dict]:
    """The config overrides of a model name; unknown names are an InputError."""
    if name not in MODEL_PRESETS:
        raise InputError(f"model: unknown model {name!r} (known: {', '.join(MODELS)})")
    return MODEL_PRESETS[name]
