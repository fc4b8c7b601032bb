"""The ego's longitudinal control, shared by every backend.

Actions follow highway-env's longitudinal DiscreteMetaAction (``MDPVehicle``): a ladder of
target speeds; accelerate and decelerate move one rung from the rung nearest the current
speed, constant keeps the current target. The ego's speed tracks the target through one
first-order controller, a = (v* - v) / tau (highway-env's ``ControlledVehicle.speed_control``
with TAU_ACC = 0.6 s), clipped to the controller's acceleration limits and integrated at
the simulator step. Backends impose the resulting speed on their ego, so both simulators
move the ego identically.
"""

from __future__ import annotations

from cgrl_sumo.config import EgoConfig

CONSTANT, ACCELERATE, DECELERATE = 0, 1, 2  # paper order (eq. 3)


class SpeedLadder:
    """Target-speed index of the ego, moved by the agent's actions."""

    def __init__(self, config: EgoConfig):
        self.speeds = tuple(float(speed) for speed in config.target_speeds)  # plain floats: every decision reads them
        self.index = self.nearest(config.depart_speed)

    def nearest(self, speed: float) -> int:
        """highway-env's ``speed_to_index``: the rung nearest ``speed`` (linear ladder), the
        first of two equally near (np.argmin's)."""
        gaps = [abs(rung - speed) for rung in self.speeds]
        return gaps.index(min(gaps))

    def apply(self, action: int, speed: float) -> float:
        """Moves the target for ``action`` given the current speed; returns the target speed."""
        if action == ACCELERATE:
            self.index = min(self.nearest(speed) + 1, len(self.speeds) - 1)
        elif action == DECELERATE:
            self.index = max(self.nearest(speed) - 1, 0)
        elif action != CONSTANT:
            raise ValueError(f"action must be 0, 1 or 2, got {action!r}")
        return self.speeds[self.index]

    @property
    def target(self) -> float:
        return self.speeds[self.index]


def next_speed(speed: float, target: float, dt: float, config: EgoConfig) -> float:
    """Speed after one simulator step of the shared first-order controller."""
    accel = (target - speed) / config.speed_time_constant
    accel = min(max(accel, -config.max_decel), config.max_accel)
    return max(speed + accel * dt, 0.0)
