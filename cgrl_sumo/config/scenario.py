"""The scenario's settings, read from its XML (one element a section): the time base
(:class:`EnvConfig`), the ego (:class:`EgoConfig`), the human-driven traffic
(:class:`TrafficConfig`), the reward (:class:`RewardConfig`, paper eq. 4-8) and the
observation graph (:class:`GraphConfig`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from cgrl_sumo.config.checks import arm_rate_pairs, non_negative, positive, require
from cgrl_sumo.config.road_users import parse_mix


@dataclass(frozen=True)
class EnvConfig:
    """Time base of an episode and the observation's normalisation."""

    step_length: float = 0.1  # [s] simulator step
    decision_interval: float = 1.0  # [s] time between two agent decisions (policy at 1 Hz)
    duration: float = 13.0  # [s] episode length before truncation
    warmup: float = 3.0  # [s] traffic simulated before the ego enters (as highway-env)
    x_range: tuple[float, float] = (-100.0, 100.0)  # [m] x mapped linearly to [-1, 1]
    y_range: tuple[float, float] = (-100.0, 100.0)  # [m] y mapped linearly to [-1, 1]
    v_range: tuple[float, float] = (-20.0, 20.0)  # [m/s] vx, vy mapped linearly to [-1, 1]

    def __post_init__(self) -> None:
        positive(self, "step_length", "decision_interval", "duration")
        non_negative(self, "warmup")
        require(self.decision_interval >= self.step_length, "decision_interval",
                 f"must be at least step_length ({self.step_length} s), got {self.decision_interval}")
        ratio = self.decision_interval / self.step_length
        require(
            abs(ratio - round(ratio)) < 1e-6,
            "decision_interval",
            f"must be a whole number of step_length ({self.step_length} s), got {self.decision_interval}",
        )
        for name in ("x_range", "y_range", "v_range"):
            low, high = getattr(self, name)
            require(high > low, name, f"needs low < high, got {low} {high}")

    @property
    def substeps(self) -> int:
        """Simulator steps per decision."""
        return int(round(self.decision_interval / self.step_length))

    @property
    def max_decisions(self) -> int:
        """Decisions before truncation."""
        return int(math.ceil(self.duration / self.decision_interval - 1e-9))


@dataclass(frozen=True)
class EgoConfig:
    """The autonomous ego vehicle: fixed route, speed set by the agent through the ladder."""

    # The ego's route. origin: the junction's entry edge the ego departs on, or a route of edges
    # (space-separated) that ends at it; destination: the junction's exit edge it arrives on, or
    # a route of edges that starts at it.
    origin: str = "s_in"
    destination: str = "w_out"
    depart_pos: float = 5.0  # [m] position along the origin's first edge at which the ego enters
    depart_speed: float = 9.0  # [m/s] initial speed (highway-env starts the ego at 9-10 m/s)
    arrival_pos: float = 25.0  # [m] distance along the destination's last edge that counts as arrival
    target_speeds: tuple[float, ...] = (0.0, 4.5, 9.0)  # [m/s] the action ladder
    speed_time_constant: float = 0.6  # [s] first-order speed tracking (highway-env TAU_ACC)
    max_accel: float = 6.0  # [m/s^2] acceleration limit of the speed controller
    max_decel: float = 9.0  # [m/s^2] braking limit of the speed controller
    length: float = 5.0  # [m]
    width: float = 2.0  # [m]
    clearance: float = 20.0  # [m] HVs closer than this to the ego's entry are moved away

    def __post_init__(self) -> None:
        non_negative(self, "depart_pos", "depart_speed", "arrival_pos", "clearance")
        positive(self, "speed_time_constant", "max_accel", "max_decel", "length", "width")
        require(len(self.target_speeds) >= 2, "target_speeds", "needs at least two speeds")
        require(
            list(self.target_speeds) == sorted(set(self.target_speeds)),
            "target_speeds",
            "must be strictly increasing",
        )
        require(bool(self.origin.split()), "origin", "must name an edge")
        require(bool(self.destination.split()), "destination", "must name an edge")
        require(self.origin != self.destination, "destination", "must differ from origin")

    @property
    def origin_route(self) -> tuple[str, ...]:
        """The origin's edges, the first one the ego departs on, the last the junction's entry."""
        return tuple(self.origin.split())

    @property
    def destination_route(self) -> tuple[str, ...]:
        """The destination's edges, the first the junction's exit, the last the one it arrives on."""
        return tuple(self.destination.split())

    @property
    def entry(self) -> str:
        """The edge the ego enters the junction from."""
        return self.origin_route[-1]

    @property
    def exit(self) -> str:
        """The edge the ego leaves the junction by."""
        return self.destination_route[0]


DEMANDS = ("flow", "keep")


@dataclass(frozen=True)
class TrafficConfig:
    """Human-driven vehicles (HVs): demand, cap and IDM parameters (paper Table I).

    ``demand="flow"`` (default): HVs arrive at random at every arm entry, a Bernoulli
    trial per simulator step with probability ``rate * step_length`` (SUMO's
    ``<flow probability=...>``, a Poisson stream of ``rate`` veh/s), main-road arms at
    ``main_rate``, minor-road arms at ``minor_rate`` (``arm_rates`` overrides single
    entries), each with a uniformly random exit (no U-turns); arrivals while ``hv_count``
    HVs are in the scene are dropped. ``demand="keep"``: the stress setting, ``hv_count``
    HVs kept in the scene whenever space allows (saturates 30 m arms).
    """

    hv_count: int = 15  # cap on HVs in the scene (paper: 15); with demand="keep", kept in the scene
    demand: str = "flow"  # one of DEMANDS
    main_rate: float = 0.1  # [veh/s] arrivals per main-road arm entry (priority road)
    minor_rate: float = 0.05  # [veh/s] arrivals per minor-road arm entry
    arm_rates: tuple[str, ...] = ()  # "edge=rate" pairs [veh/s] overriding main_rate/minor_rate per entry edge
    accel: float = 6.0  # [m/s^2] IDM maximum acceleration a_max
    decel: float = 5.0  # [m/s^2] IDM comfortable deceleration b
    tau: float = 1.5  # [s] IDM desired time gap T
    min_gap: float = 5.0  # [m] IDM minimum jam distance s0
    delta: float = 4.0  # IDM acceleration exponent
    desired_speed: float = 8.0  # [m/s] IDM v0 (highway-env spawns HVs at 8 m/s)
    speed_dev: float = 0.0  # relative spread of the desired speed across HVs
    length: float = 5.0  # [m]
    width: float = 2.0  # [m]
    # SUMO's default lets an HV brake for any vehicle already inside the junction, even one
    # that entered against its right of way; highway-env's IDM HVs only follow their lane
    # and yield by priority. False (jmIgnoreJunctionFoeProb=1) is highway-env's behaviour.
    brake_in_junction: bool = False  # HVs brake for vehicles already inside the junction (SUMO backend)
    # The HVs' vehicle mix: "type=share" pairs over config.road_users.MIX_TYPES summing to 1,
    # drawn per HV (SUMO's defaults for each type's vehicle class; "passenger" is the car above).
    # Empty: every HV the car above (the bundled car tasks). With a mix, each HV's desired
    # speed is desired_speed times a factor drawn per HV (spread speed_dev).
    mix: tuple[str, ...] = ()
    # True: each HV's desired speed is its lane's speed limit times a factor drawn per HV,
    # N(1, speed_dev) cut to [0.2, 2] (SUMO's model of a real road; desired_speed then only
    # sets the initial HVs' spacing); what `cgrl-sumo scenario` writes for a real junction
    road_speeds: bool = False

    @property
    def draws_speeds(self) -> bool:
        """The project draws each HV's desired speed (a mix, or road speeds), not SUMO's speedDev."""
        return bool(self.mix) or self.road_speeds

    @property
    def mix_shares(self) -> dict[str, float]:
        """``mix`` as {type: share}; empty without a mix."""
        return parse_mix(self.mix)

    @property
    def rate_overrides(self) -> dict[str, float]:
        """``arm_rates`` as {entry edge: veh/s}."""
        return arm_rate_pairs(self.arm_rates)

    def __post_init__(self) -> None:
        require(self.hv_count >= 0, "hv_count", f"must be >= 0, got {self.hv_count}")
        require(self.demand in DEMANDS, "demand", f"must be one of {DEMANDS}, got {self.demand!r}")
        non_negative(self, "main_rate", "minor_rate")
        arm_rate_pairs(self.arm_rates)
        positive(self, "accel", "decel", "tau", "delta", "desired_speed", "length", "width")
        non_negative(self, "min_gap", "speed_dev")
        parse_mix(self.mix)


@dataclass(frozen=True)
class RewardConfig:
    """Paper eq. 4-8: R = w_or r_or (w_c r_c + w_hs r_hs + w_tc r_tc)."""

    collision_reward: float = -2.0  # r_c on collision (eq. 5)
    speed_range: tuple[float, float] = (7.0, 9.0)  # [m/s] [x0, x1] of eq. 6
    speed_reward_range: tuple[float, float] = (0.0, 1.0)  # [y0, y1] of eq. 6
    arrived_reward: float = 1.0  # r_tc on arrival (eq. 8)
    w_collision: float = 1.0  # w_c
    w_high_speed: float = 1.0  # w_hs
    w_task: float = 1.0  # w_tc
    w_on_road: float = 1.0  # w_or

    def __post_init__(self) -> None:
        x0, x1 = self.speed_range
        require(x1 > x0, "speed_range", f"needs x0 < x1, got {x0} {x1}")


GRAPH_RULES = ("paper", "radius", "conflict")
FRAMES = ("absolute", "ego")  # GraphConfig.frame
APPROACH_PREDICTIONS = ("velocity", "route")  # GraphConfig.approach_prediction


@dataclass(frozen=True)
class GraphConfig:
    """Observation graph: node count and the edge rule (paper IV-A).

    ``rule="paper"``: e_ij iff |x_i - x_j| < dx and |y_i - y_j| < dy (on a north-south
    approach the box misses most crossing traffic on the east-west road). ``rule="radius"``: e_ij iff
    the centres are closer than ``radius``, which sees crossing traffic from every arm.
    ``rule="conflict"``: HVs among themselves as the box; the ego linked to every HV on a
    lane whose connection conflicts with the ego's path through the junction (the net's link
    foes, read once with sumolib) within ``conflict_radius`` of the junction centre while the
    ego has not yet reached its exit, and to the HVs ahead of it on its own lanes within that
    distance: what an ego with a map could compute on the road, never SUMO's runtime relevance.
    """

    rows: int = 15  # N: ego + nearest N-1 vehicles
    rule: str = "paper"  # one of GRAPH_RULES
    dx: float = 10.0  # [m] paper rule: edge iff |x_i - x_j| < dx ...
    dy: float = 30.0  # [m] ... and |y_i - y_j| < dy
    radius: float = 30.0  # [m] radius rule: edge iff the distance is below it
    conflict_radius: float = 40.0  # [m] conflict rule: how far from the junction centre (or ahead of the ego) an HV is linked
    # Observation options, each off in the paper's observation (docs/environment.md):
    # "absolute": x, y, vx, vy of every row in the junction's frame (the paper's); "ego": the
    # other rows relative to the ego (x_i - x_ego, ...), highway-env's Kinematics absolute=False.
    frame: str = "absolute"  # one of FRAMES
    # + [crosses, to_conflict, ego_to_conflict] per row, from the map the ego has (its own path
    # through the junction): whether the vehicle's heading line crosses the ego's path ahead of
    # it, its distance to that point and the ego's distance along its path to it, in units of
    # conflict_scale; the ego's row holds its distance to its stop line.
    map_features: bool = False
    conflict_scale: float = 50.0  # [m] distances of map_features mapped to [-1, 1] by this
    # + [turn_left, turn_straight, turn_right] per row: each vehicle's turn at the junction from
    # its route (highway-env's observe_intentions). A real ego sees indicators at best: this is
    # information it may or may not have; all zero when the backend does not know a route.
    intentions: bool = False
    # + [accel] per row: each vehicle's longitudinal acceleration over the last simulation step,
    # in units of accel_scale (whether an HV is braking, e.g. to yield): what an ego could
    # estimate from two frames of its sensors; highway-env's Kinematics has no such column.
    accelerations: bool = False
    accel_scale: float = 5.0  # [m/s^2] accelerations mapped to [-1, 1] by this
    # + [approach, approach_time] per row: the closest the vehicle comes to the ego over the
    # next approach_horizon seconds, it at constant velocity and the ego going (accelerating
    # one rung per decision along its path: the gap rule's prediction, policies.GapAcceptance),
    # in units of approach_scale, and when, in units of the horizon; zeros in the ego's row.
    # Computed from the observed kinematics and the map, as the rule computes it.
    approach: bool = False
    approach_horizon: float = 4.0  # [s] how far ahead the approach is predicted
    approach_scale: float = 20.0  # [m] closest distances mapped from [0, approach_scale] to [-1, 1]
    # How approach predicts the vehicles: "velocity", each at constant velocity along its
    # heading; "route", each at its speed along the centre line of every route through the
    # junction whose lane it is on (the net's geometry; mdp.graph.LanePaths), the closest of
    # them taken while its turn is unknown (with intentions, its turn's only).
    approach_prediction: str = "velocity"  # one of APPROACH_PREDICTIONS
    # + [type_car, type_heavy, type_two_wheeler, type_pedestrian, length, width] per row: each
    # road user's kind (config.road_users.KINDS, one-hot) and its size, lengths and widths
    # mapped from [0, size_scale] to [-1, 1]: what a camera tells apart. The mixed tasks set it.
    road_users: bool = False
    size_scale: float = 15.0  # [m] lengths and widths of road_users mapped to [-1, 1] by this

    def __post_init__(self) -> None:
        require(self.rows >= 1, "rows", f"must be >= 1, got {self.rows}")
        require(self.rule in GRAPH_RULES, "rule", f"must be one of {GRAPH_RULES}, got {self.rule!r}")
        require(self.frame in FRAMES, "frame", f"must be one of {FRAMES}, got {self.frame!r}")
        require(self.approach_prediction in APPROACH_PREDICTIONS, "approach_prediction",
                 f"must be one of {APPROACH_PREDICTIONS}, got {self.approach_prediction!r}")
        positive(self, "dx", "dy", "radius", "conflict_scale", "conflict_radius", "accel_scale", "approach_horizon",
                  "approach_scale", "size_scale")
