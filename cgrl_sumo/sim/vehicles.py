"""Plain vehicle states in the common frame: what every backend hands to the MDP.

Common frame (docs/environment.md): origin at the junction centre, x east, y north; heading is
the angle of travel counter-clockwise from +x; positions are vehicle centres.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class Vehicles(NamedTuple):
    """States of the V vehicles in the scene; row 0 is always the ego."""

    ids: tuple[str, ...]  # (V,)
    x: np.ndarray  # (V,) [m]
    y: np.ndarray  # (V,) [m]
    vx: np.ndarray  # (V,) [m/s]
    vy: np.ndarray  # (V,) [m/s]
    heading: np.ndarray  # (V,) [rad] counter-clockwise from +x
    # (V,) int8: each vehicle's turn at the junction from its route (TURNS' index), -1 where the
    # backend does not know it (a vehicle already on its exit); None when not asked for
    turns: np.ndarray | None = None
    # (V,) the SUMO lane id each vehicle is on (internal junction lanes ":<node>_<k>_<i>"), in
    # the bundled net's ids on the highway backend; None when not asked for (graph.rule="conflict" asks)
    lanes: tuple[str, ...] | None = None
    # (V,) [m/s^2] each vehicle's longitudinal acceleration over the last simulation step; None
    # when not asked for (graph.accelerations asks)
    accel: np.ndarray | None = None
    # (V,) int8 each road user's kind (config.road_users.KINDS' index), and (V,) its length and
    # width [m]; None where the backend reports vehicles of the scenario's one car type only
    kinds: np.ndarray | None = None
    length: np.ndarray | None = None
    width: np.ndarray | None = None

    @classmethod
    def from_rows(cls, ids: list[str], rows: list[tuple[float, float, float, float]], turns: list[int] | None = None,
                  lanes: list[str] | None = None, accel: list[float] | None = None) -> Vehicles:
        """From (x, y, speed, heading) rows (and turn codes, lanes and accelerations, when the
        backend reports them)."""
        array = np.asarray(rows, dtype=np.float64).reshape(-1, 4)  # (V, 4)
        x, y, speed, heading = array.T
        turn_codes = None if turns is None else np.asarray(turns, dtype=np.int8)
        return cls(tuple(ids), x, y, speed * np.cos(heading), speed * np.sin(heading), heading, turn_codes,
                   None if lanes is None else tuple(lanes), None if accel is None else np.asarray(accel, dtype=np.float64))

    @property
    def speed(self) -> np.ndarray:
        return np.hypot(self.vx, self.vy)


TURNS = ("left", "straight", "right")  # Vehicles.turns codes 0, 1, 2


class StepFlags(NamedTuple):
    """What a backend reports of the ego after advancing one decision interval."""

    crashed: bool  # the ego collided (in the junction or on a lane)
    arrived: bool  # the ego reached arrival_pos on its destination edge
    on_road: bool  # the ego is on a drivable lane
    speed: float  # [m/s] the ego's speed at the end of the interval
    crossing_time: float  # [s] since the ego entered when it reached its destination edge; nan before
    collided_with: str = ""  # the kind (config.road_users.KINDS) of what the ego collided with; "" without a collision


RADIANS_PER_DEGREE = math.pi / 180.0


def sumo_angle_to_heading(angle_deg: np.ndarray | float) -> np.ndarray | float:
    """SUMO's angle (degrees, clockwise from north) to heading (radians, ccw from +x): of an
    array or a plain float (np.radians' product, without its cost on one number)."""
    return (90.0 - angle_deg) * RADIANS_PER_DEGREE
