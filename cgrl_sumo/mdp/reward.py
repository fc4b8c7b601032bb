"""The paper's reward (eq. 4-8), independent of any simulator."""

from __future__ import annotations

from cgrl_sumo.config import RewardConfig


def reward_terms(speed: float, crashed: bool, arrived: bool, on_road: bool, config: RewardConfig) -> dict[str, float]:
    """Each term of eq. 4: r_c (eq. 5), r_hs (eq. 6, clipped to [y0, y1]), r_or (eq. 7), r_tc (eq. 8)."""
    (x0, x1), (y0, y1) = config.speed_range, config.speed_reward_range
    high_speed = y0 + (speed - x0) * (y1 - y0) / (x1 - x0)
    return {
        "collision": config.collision_reward if crashed else 0.0,
        "high_speed": min(max(high_speed, min(y0, y1)), max(y0, y1)),
        "on_road": 1.0 if on_road else 0.0,
        "task": config.arrived_reward if arrived else 0.0,
    }


def total_reward(terms: dict[str, float], config: RewardConfig) -> float:
    """Eq. 4: R = w_or r_or (w_c r_c + w_hs r_hs + w_tc r_tc)."""
    inner = (
        config.w_collision * terms["collision"]
        + config.w_high_speed * terms["high_speed"]
        + config.w_task * terms["task"]
    )
    return config.w_on_road * terms["on_road"] * inner
