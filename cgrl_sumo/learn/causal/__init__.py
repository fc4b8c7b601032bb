"""CGRL's causal module: matrix-based Renyi information estimators, the causal VGAE and
the causal objective. The estimators (``cgrl_sumo.learn.causal.renyi``) need torch only."""

from cgrl_sumo.learn.causal.renyi import (
    renyi_conditional_mutual_information,
    renyi_entropy,
    renyi_joint_entropy,
    renyi_mutual_information,
)

__all__ = [
    "renyi_entropy",
    "renyi_joint_entropy",
    "renyi_mutual_information",
    "renyi_conditional_mutual_information",
]
