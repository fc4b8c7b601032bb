"""cgrl-sumo: causal graph reinforcement learning (CGRL) at an unsignalized intersection.

``make_env(backend="sumo", scenario="left", seed=None, **overrides)`` returns the
gymnasium env; it is also registered as ``cgrl_sumo/Intersection-v0``.
"""

from __future__ import annotations

import gymnasium

from cgrl_sumo.mdp.env import ENV_ID, IntersectionEnv, make_env
from cgrl_sumo.version import __version__

__all__ = ["ENV_ID", "IntersectionEnv", "make_env", "__version__"]

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="cgrl_sumo.mdp.env:make_env", disable_env_checker=True)
