"""The road users besides cars: the vehicle mix of the HVs (``<traffic mix=...>``), pedestrians
on the junction's crossings (:class:`PedestrianConfig`, ``<pedestrians>``) and cyclists on
its arms (:class:`CyclistConfig`, ``<cyclists>``). All off by default: a scenario that names
none of them is the car-only junction of the bundled car tasks, bit for bit.

Road-user kinds, the observation's type columns (``graph.road_users``): every HV type and
the cyclists and pedestrians belong to one of :data:`KINDS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cgrl_sumo.config.checks import arm_rate_pairs, non_negative, positive, require
from cgrl_sumo.errors import ConfigError

KINDS = ("car", "heavy", "two_wheeler", "pedestrian")  # the type columns' order (graph.road_users)
# HV types of ``<traffic mix=...>`` and their kind; their dimensions and dynamics are SUMO's
# defaults for the vehicle class of the same name (sim.road_users.VEHICLE_TYPES).
MIX_TYPES = {"passenger": "car", "delivery": "car", "truck": "heavy", "bus": "heavy", "motorcycle": "two_wheeler"}
CROSSING_CHOICES = ("all", "ego")  # PedestrianConfig.crossings, besides a list of arm edges


def parse_mix(mix: tuple[str, ...], field: str = "mix") -> dict[str, float]:
    """``("passenger=0.8", "truck=0.2")`` as {type: share}; ConfigError naming ``field`` on an
    unknown type, a share that is not a number in [0, 1], a type given twice or shares that
    do not sum to 1."""
    shares: dict[str, float] = {}
    for pair in mix:
        name, sep, text = pair.partition("=")
        require(bool(sep and name), field, f"needs type=share pairs, got {pair!r}")
        require(name in MIX_TYPES, field, f"unknown type {name!r} (known: {', '.join(MIX_TYPES)})")
        require(name not in shares, field, f"type {name!r} given twice")
        try:
            share = float(text)
        except ValueError:
            raise ConfigError(field, f"share of {name!r} is not a number: {text!r}") from None
        require(math.isfinite(share) and 0 <= share <= 1, field, f"share of {name!r} must be in [0, 1], got {text}")
        shares[name] = share
    if shares:
        total = sum(shares.values())
        require(abs(total - 1.0) < 1e-6, field, f"shares must sum to 1, got {total:g}")
    return shares


@dataclass(frozen=True)
class PedestrianConfig:
    """Pedestrians (SUMO persons, the striping model) crossing the junction's arms on its
    crossings. At each crossing a person arrives in each direction as a Bernoulli trial per
    simulator step with probability ``rate / 2 * step_length`` (a Poisson stream of ``rate``
    persons/s per crossing, half each way), ``approach`` metres before the crossing on the
    sidewalk, walks across at its desired speed (``speed`` times a factor drawn per person,
    spread ``speed_dev``) and leaves ``approach`` metres past it. The net must have
    sidewalks and crossings at the junction; each crossing keeps the priority the net gives
    it (a prioritised one is a zebra crossing: vehicles must let persons cross)."""

    rate: float = 0.0  # [persons/s] arrivals per crossing, both directions together; 0: no pedestrians
    # which crossings: "all" the junction's, "ego" those over the ego's entry and exit arms, or
    # a list of arm edges (either edge of an arm names its crossing)
    crossings: tuple[str, ...] = ("all",)
    speed: float = 1.39  # [m/s] desired walking speed (SUMO's default person type)
    speed_dev: float = 0.1  # relative spread of the desired speed across persons
    approach: float = 8.0  # [m] along the sidewalk from where a person appears to its crossing
    max_count: int = 30  # cap on persons in the scene; arrivals beyond it are dropped

    def __post_init__(self) -> None:
        non_negative(self, "rate", "speed_dev", "approach")
        positive(self, "speed")
        require(self.max_count >= 0, "max_count", f"must be >= 0, got {self.max_count}")
        require(bool(self.crossings), "crossings", "names no crossing (all, ego, or arm edges)")
        for name in self.crossings:
            if name in CROSSING_CHOICES:
                require(len(self.crossings) == 1, "crossings", f"{name!r} cannot be combined with other crossings")

    @property
    def enabled(self) -> bool:
        return self.rate > 0


@dataclass(frozen=True)
class CyclistConfig:
    """Cyclists (SUMO's vehicle class bicycle): at every arm entry a Bernoulli trial per
    simulator step with probability ``rate * step_length``, each taking a uniformly random exit
    (no U-turn) as the HVs do; on the arm's bike lane where the net has one, else sharing the
    car lane. Dimensions and dynamics are SUMO's bicycle defaults, the desired speed
    ``speed`` times a factor drawn per cyclist (spread ``speed_dev``)."""

    rate: float = 0.0  # [cyclists/s] arrivals per arm entry; 0: no cyclists
    arm_rates: tuple[str, ...] = ()  # "edge=rate" pairs [cyclists/s] overriding rate per entry edge
    speed: float = 5.56  # [m/s] desired speed (SUMO's bicycle default, 20 km/h)
    speed_dev: float = 0.1  # relative spread of the desired speed across cyclists
    max_count: int = 10  # cap on cyclists in the scene; arrivals beyond it are dropped

    def __post_init__(self) -> None:
        non_negative(self, "rate", "speed_dev")
        positive(self, "speed")
        require(self.max_count >= 0, "max_count", f"must be >= 0, got {self.max_count}")
        arm_rate_pairs(self.arm_rates)

    @property
    def enabled(self) -> bool:
        return self.rate > 0 or any(rate > 0 for rate in arm_rate_pairs(self.arm_rates).values())

    def rate_at(self, entry: str) -> float:
        """[cyclists/s] at an entry edge."""
        return arm_rate_pairs(self.arm_rates).get(entry, self.rate)
