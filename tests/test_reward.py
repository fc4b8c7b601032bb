"""The paper's reward, eq. 4-8."""

import pytest

from cgrl_sumo.config import RewardConfig
from cgrl_sumo.mdp.reward import reward_terms, total_reward

pytestmark = pytest.mark.unit  # pure: no SUMO, no subprocess

CFG = RewardConfig()


def reward(speed, crashed=False, arrived=False, on_road=True, cfg=CFG):
    terms = reward_terms(speed, crashed, arrived, on_road, cfg)
    return terms, total_reward(terms, cfg)


@pytest.mark.parametrize("speed,expected", [(0, 0), (7, 0), (8, 0.5), (9, 1), (12, 1), (6.9, 0)])
def test_high_speed_maps_7_9_to_0_1_clipped(speed, expected):
    terms, r = reward(speed)
    assert terms["high_speed"] == pytest.approx(expected) and r == pytest.approx(expected)


def test_collision_and_arrival_terms():
    terms, r = reward(9, crashed=True)
    assert terms["collision"] == -2 and r == pytest.approx(-1)
    terms, r = reward(8, arrived=True)
    assert terms["task"] == 1 and r == pytest.approx(1.5)


def test_off_road_multiplies_everything_to_zero():
    assert reward(9, crashed=True, on_road=False)[1] == 0
    assert reward(9, arrived=True, on_road=False)[1] == 0


def test_weights():
    cfg = RewardConfig(w_collision=2, w_high_speed=0.5, w_task=3, w_on_road=2)
    assert reward(9, crashed=True, arrived=True, cfg=cfg)[1] == pytest.approx(2 * (2 * -2 + 0.5 * 1 + 3 * 1))
