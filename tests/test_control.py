"""The shared action ladder and speed controller."""

import pytest

from cgrl_sumo.config import EgoConfig
from cgrl_sumo.sim.control import ACCELERATE, CONSTANT, DECELERATE, SpeedLadder, next_speed

pytestmark = pytest.mark.unit  # pure: no SUMO, no subprocess


def test_ladder_moves_one_rung_from_the_current_speed():
    ladder = SpeedLadder(EgoConfig(depart_speed=4.5))
    assert ladder.target == 4.5
    assert ladder.apply(ACCELERATE, 4.5) == 9.0
    assert ladder.apply(ACCELERATE, 9.0) == 9.0  # top rung
    assert ladder.apply(CONSTANT, 8.0) == 9.0
    assert ladder.apply(DECELERATE, 8.0) == 4.5  # from the rung nearest 8 m/s
    assert ladder.apply(DECELERATE, 1.0) == 0.0 and ladder.apply(DECELERATE, 0.0) == 0.0
    with pytest.raises(ValueError):
        ladder.apply(3, 0.0)


def test_controller_tracks_first_order_within_limits():
    cfg = EgoConfig()
    assert next_speed(4.5, 9.0, 0.1, cfg) == pytest.approx(4.5 + 0.1 * min(4.5 / 0.6, 6.0))
    assert next_speed(9.0, 0.0, 0.1, cfg) == pytest.approx(9.0 - 0.9)  # max_decel 9
    assert next_speed(0.1, 0.0, 0.1, cfg) == pytest.approx(0.1 - 0.1 / 0.6 * 0.1)
    speed = 0.0
    for _ in range(30):
        speed = next_speed(speed, 9.0, 0.1, cfg)
    assert 8.5 < speed <= 9.0
