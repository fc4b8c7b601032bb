"""Typed configuration, one frozen dataclass per concern.

Every field carries its unit and one-line meaning. Values are validated at construction:
a bad value raises :class:`~cgrl_sumo.errors.ConfigError` naming the field at once.
Nested configs are rebuilt field by field (:func:`build`), never merged shallowly, so a
partial override keeps every default it does not name (highway-env issue #723 lost nested
defaults through a shallow dict merge).

Scenario concerns (read from the scenario XML): :class:`EnvConfig`, :class:`EgoConfig`,
:class:`TrafficConfig`, :class:`RewardConfig`, :class:`GraphConfig`.
Learning concerns (from the CLI): :class:`ModelConfig`, :class:`LearnerConfig`,
:class:`CausalConfig`, :class:`RunConfig`.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cgrl_sumo.errors import ConfigError


def _require(ok: bool, name: str, message: str) -> None:
    if not ok:
        raise ConfigError(name, message)


def _positive(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        _require(math.isfinite(value) and value > 0, name, f"must be > 0, got {value!r}")


def _non_negative(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        _require(math.isfinite(value) and value >= 0, name, f"must be >= 0, got {value!r}")


# --------------------------------------------------------------------------- scenario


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
        _positive(self, "step_length", "decision_interval", "duration")
        _non_negative(self, "warmup")
        _require(self.decision_interval >= self.step_length, "decision_interval",
                 f"must be at least step_length ({self.step_length} s), got {self.decision_interval}")
        ratio = self.decision_interval / self.step_length
        _require(
            abs(ratio - round(ratio)) < 1e-6,
            "decision_interval",
            f"must be a whole number of step_length ({self.step_length} s), got {self.decision_interval}",
        )
        for name in ("x_range", "y_range", "v_range"):
            low, high = getattr(self, name)
            _require(high > low, name, f"needs low < high, got {low} {high}")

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
        _non_negative(self, "depart_pos", "depart_speed", "arrival_pos", "clearance")
        _positive(self, "speed_time_constant", "max_accel", "max_decel", "length", "width")
        _require(len(self.target_speeds) >= 2, "target_speeds", "needs at least two speeds")
        _require(
            list(self.target_speeds) == sorted(set(self.target_speeds)),
            "target_speeds",
            "must be strictly increasing",
        )
        _require(bool(self.origin.split()), "origin", "must name an edge")
        _require(bool(self.destination.split()), "destination", "must name an edge")
        _require(self.origin != self.destination, "destination", "must differ from origin")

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

    @property
    def rate_overrides(self) -> dict[str, float]:
        """``arm_rates`` as {entry edge: veh/s}."""
        return {edge: float(rate) for edge, _, rate in (pair.partition("=") for pair in self.arm_rates)}

    def __post_init__(self) -> None:
        _require(self.hv_count >= 0, "hv_count", f"must be >= 0, got {self.hv_count}")
        _require(self.demand in DEMANDS, "demand", f"must be one of {DEMANDS}, got {self.demand!r}")
        _non_negative(self, "main_rate", "minor_rate")
        for pair in self.arm_rates:
            edge, sep, rate = pair.partition("=")
            _require(bool(sep and edge), "arm_rates", f"needs edge=rate pairs, got {pair!r}")
            try:
                value = float(rate)
            except ValueError:
                raise ConfigError("arm_rates", f"rate of {edge!r} is not a number: {rate!r}") from None
            _require(math.isfinite(value) and value >= 0, "arm_rates", f"rate of {edge!r} must be >= 0, got {rate}")
        _positive(self, "accel", "decel", "tau", "delta", "desired_speed", "length", "width")
        _non_negative(self, "min_gap", "speed_dev")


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
        _require(x1 > x0, "speed_range", f"needs x0 < x1, got {x0} {x1}")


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

    def __post_init__(self) -> None:
        _require(self.rows >= 1, "rows", f"must be >= 1, got {self.rows}")
        _require(self.rule in GRAPH_RULES, "rule", f"must be one of {GRAPH_RULES}, got {self.rule!r}")
        _require(self.frame in FRAMES, "frame", f"must be one of {FRAMES}, got {self.frame!r}")
        _require(self.approach_prediction in APPROACH_PREDICTIONS, "approach_prediction",
                 f"must be one of {APPROACH_PREDICTIONS}, got {self.approach_prediction!r}")
        _positive(self, "dx", "dy", "radius", "conflict_scale", "conflict_radius", "accel_scale", "approach_horizon",
                  "approach_scale")


# --------------------------------------------------------------------------- learning


ENCODERS = ("gcn", "gat", "gcn-gat")
MASKS = ("paper", "gate", "supervised", "oracle")  # CausalConfig.mask
PRIVILEGED_MASKS = ("supervised", "oracle")  # read SUMO's relevance labels (training; the oracle also at evaluation)
READOUTS = ("mean", "ego-mean")  # ModelConfig.readout


@dataclass(frozen=True)
class ModelConfig:
    """The Q-network: encoder and head (paper IV-B, V-B2)."""

    encoder: str = "gcn-gat"  # one of ENCODERS
    dueling: bool = True  # Q = V + A - mean A (paper eq. 14)
    causal: bool = False  # CGRL: encoder runs on the causal adjacency A_c (paper IV-D)
    hidden: int = 64  # width of node embeddings
    heads: int = 4  # GATv2 heads, concatenated (hidden must divide by heads)
    fc_hidden: int = 128  # width of the two fully connected layers
    gcnii_alpha: float = 0.1  # GCNII initial-residual fraction alpha
    gcnii_lambda: float = 0.5  # GCNII identity-mapping strength: beta_l = log(lambda/l + 1)
    # Graph embedding fed to the FC layers: "mean" pools the present nodes (paper eq. 13);
    # "ego-mean" concatenates the ego's own node (row 0) to that mean.
    readout: str = "mean"

    def __post_init__(self) -> None:
        _require(self.readout in READOUTS, "readout", f"must be one of {READOUTS}, got {self.readout!r}")
        _require(self.encoder in ENCODERS, "encoder", f"must be one of {ENCODERS}, got {self.encoder!r}")
        _require(self.hidden >= 1 and self.fc_hidden >= 1, "hidden", "must be >= 1")
        _require(self.heads >= 1 and self.hidden % self.heads == 0, "heads", "must divide hidden")
        _require(0.0 <= self.gcnii_alpha <= 1.0, "gcnii_alpha", "must be in [0, 1]")
        _positive(self, "gcnii_lambda")
        _require(not self.causal or self.encoder == "gcn-gat", "causal", "CGRL uses the gcn-gat encoder")


@dataclass(frozen=True)
class CausalConfig:
    """CGRL's causal module weights (docs/environment.md). Used only when ModelConfig.causal."""

    latent: int = 16  # L: VGAE latent width, split into z_causal | z_spurious
    causal_fraction: float = 0.5  # share of the latent that is z_causal
    vgae_hidden: int = 32  # width of the VGAE's first GCN layer
    beta: float = 1.0  # weight of the whole causal objective beside the TD loss (the paper adds it unweighted)
    # weight of the information terms -I(Z_c; A* | Z_s) + I(Z_c; Z_s) (paper eq. 29: 1; why the
    # default is 0: docs/design.md)
    lambda_info: float = 0.0
    lambda_vgae: float = 1.0  # lambda_1: weight of the VGAE's negative ELBO
    lambda_sparsity: float = 0.1  # lambda_2: weight of ||A_c||_1 / ||A||_1 (a gentle push: 1.0 empties A_c); paper mask only
    alpha: float = 1.01  # order of the matrix-based Renyi entropy
    # How A_c is decoded from Z_c (docs/design.md):
    # - "paper": sigma(Z_c Z_c^T) * A (eq. 27).
    # - "gate": a stochastic edge gate in the manner of GSAT (Miao et al., ICML 2022): an MLP
    #   on the layer-normalised [z_c,i | z_c,j] gives p_ij, so its scale is its own and not
    #   ||Z_c||'s; training samples a relaxed Bernoulli(p_ij) (binary concrete), evaluation
    #   uses p_ij; the regulariser is KL(Bernoulli(p) || Bernoulli(gate_prior)) per edge.
    # - "supervised": the gate trained with an auxiliary binary cross-entropy of the ego's
    #   p_0j to SUMO's relevance labels (stored with each transition at collection; learning
    #   with privileged information): nothing privileged at evaluation. SUMO backend only.
    # - "oracle": no VGAE; the ego's edges are exactly SUMO's relevant HVs (info["relevant"]),
    #   HV-HV edges as the graph rule gives them. Privileged at training AND evaluation: the
    #   upper bound of any mask, not a method. SUMO backend only.
    # The paper's CGRL is mask="paper", lambda_info=1 (a run whose config.json has no mask reads as that).
    mask: str = "gate"
    lambda_supervised: float = 1.0  # weight of the supervised mask's BCE to the relevance labels
    gate_prior: float = 0.7  # r: the gate's prior keep-probability (GSAT's default r = 0.7)
    lambda_gate: float = 1.0  # weight of the gate's KL(Bernoulli(p) || Bernoulli(r)) (GSAT's 1); in place of lambda_2
    gate_temperature: float = 1.0  # binary-concrete temperature of the training samples
    gate_hidden: int = 32  # width of the gate MLP

    def __post_init__(self) -> None:
        _require(self.latent >= 2, "latent", "must be >= 2")
        _require(0.0 < self.causal_fraction < 1.0, "causal_fraction", "must be in (0, 1)")
        n_causal = int(round(self.latent * self.causal_fraction))
        _require(0 < n_causal < self.latent, "causal_fraction", "leaves an empty z_causal or z_spurious")
        _require(self.vgae_hidden >= 1, "vgae_hidden", "must be >= 1")
        _non_negative(self, "beta", "lambda_info", "lambda_vgae", "lambda_sparsity", "lambda_gate", "lambda_supervised")
        _require(self.alpha > 0 and self.alpha != 1.0, "alpha", "must be > 0 and != 1")
        _require(self.mask in MASKS, "mask", f"must be one of {MASKS}, got {self.mask!r}")
        _require(0.0 < self.gate_prior < 1.0, "gate_prior", "must be in (0, 1)")
        _positive(self, "gate_temperature")
        _require(self.gate_hidden >= 1, "gate_hidden", "must be >= 1")

    @property
    def causal_dim(self) -> int:
        return int(round(self.latent * self.causal_fraction))


# learner.demo_policy: the policies that play demonstrations. "sumo": SUMO's own driver, a
# privileged teacher (its junction model knows every foe's route and right of way), at
# training only; its actions are the ladder's read off its speed (DEMO_SPEED_BAND).
DEMONSTRATORS = ("gap", "sumo")
DEMO_SPEED_BAND = 0.5  # [m/s] SUMO's driver's speed change over a decision that reads as accelerate / decelerate


@dataclass(frozen=True)
class LearnerConfig:
    """D3QN and its variants (paper IV-C, Table II)."""

    double: bool = True  # Double-DQN target: Q_target(s', argmax_a Q_online(s', a))
    gamma: float = 0.95  # discount (Table II)
    buffer_size: int = 100_000  # replay memory (Table II)
    batch_size: int = 64  # mini-batch (Table II)
    # Departures from Table II (preset "table2" restores it), for 1000 episodes of ~5-8 decisions:
    lr: float = 5e-4  # Adam learning rate (Table II: 1e-4; 5x, as only ~6000 updates happen)
    # [env steps] a linear learning-rate decay from lr to lr_final over the first lr_decay_steps,
    # then lr_final; 0 keeps lr. The Q-network's optimiser only (aux_collision's head keeps lr).
    lr_decay_steps: int = 0
    lr_final: float = 5e-5  # the learning rate at the end of the decay
    epsilon: float = 0.05  # final exploration rate (Table II: constant 0.1)
    epsilon_start: float = 1.0  # initial exploration rate, decayed linearly (Table II: 0.1, no decay)
    epsilon_decay_steps: int = 3000  # [env steps] linear decay from epsilon_start to epsilon (~half the budget)
    target_update: int = 500  # [gradient updates] target sync period (Table II: 5000, i.e. at most one sync)
    # Each sync moves the target tau of the way to the online network (Polyak averaging, as
    # Stable-Baselines3's DQN): 1.0 is the hard copy of Table II; e.g. tau 0.005 with
    # target_update 1 is a soft target that lags about 200 updates.
    tau: float = 1.0
    # Averaged-DQN (Anschel et al. 2017): the TD target reads the mean Q over the last K target
    # networks (the current one and those of the K - 1 syncs before it), a target with less
    # of one network's error. 1 is the single target network of DQN. With a soft target
    # (tau < 1) the history is the targets of the last syncs, target_update updates apart.
    target_average: int = 1
    learning_starts: int = 200  # [env steps] before the first update
    train_frequency: int = 1  # [env steps] between two updates
    gradient_steps: int = 1  # updates each time one is due (replay ratio)
    # Added to a collision step's reward in the replay only: the learner trains on r_c = -2 - 13
    # = -15; logged and evaluated returns stay the scenario's (paper eq. 5). Table II: 0.
    collision_penalty: float = -13.0
    n_step: int = 3  # n-step TD target: r_t + ... + gamma^(n-1) r_(t+n-1) + gamma^n Q(s_(t+n)) (Table II: 1)
    max_grad_norm: float = 10.0  # gradient clipping (0 disables)
    # Prioritized replay (Schaul et al. 2016, proportional): transition i is drawn with
    # probability p_i^alpha / sum p^alpha, p_i = |TD error| + 1e-3 of its last update (new ones
    # at the maximum so far), the loss weighted by (size * P(i))^-beta / max, beta annealed
    # linearly from per_beta to 1 over per_beta_steps env steps.
    prioritized: bool = False
    per_alpha: float = 0.6  # priority exponent (Schaul et al.'s 0.6)
    per_beta: float = 0.4  # initial importance-sampling exponent (Schaul et al.'s 0.4)
    per_beta_steps: int = 7000  # [env steps] to anneal beta to 1 (~ a 1000-episode run)
    # An auxiliary loss (0 disables): a linear head on the graph embedding predicts, by a
    # binary cross-entropy weighted by this, whether the transition's episode ends in a
    # collision, the agent's own outcome, known when its episode ends (as UNREAL's reward
    # prediction, Jaderberg et al. 2017). It shapes the encoder only; actions stay the
    # Q-head's. The update then runs on the module path (the fused kernels output Q only).
    aux_collision: float = 0.0
    # Guided exploration (0 disables): the fraction of the exploratory actions (those drawn
    # with probability epsilon) that the `gap` rule picks instead of a uniform draw (a guide
    # policy's roll-ins, Uchendu et al. 2023). The rule reads the agent's own observation and
    # the map; the learning stays off-policy Q-learning and the policy the greedy one.
    guide: float = 0.0
    guide_distance: float = 3.0  # [m] the guiding gap rule's safe distance
    guide_horizon: float = 4.0  # [s] the guiding gap rule's horizon
    # [env steps] periodic resets (0 disables): every reset_every env steps the online Q-network
    # (CGRL's VGAE with it) restarts from a fresh initialisation and Adam from zero moments;
    # the replay buffer and the target network are kept (the primacy bias's resets, Nikishin
    # et al. 2022), meant to go with a higher replay ratio (gradient_steps). A 1000-episode
    # run is about 9000 env steps.
    reset_every: int = 0
    # Learning from demonstrations (DQfD, Hester et al. 2018; 0 episodes disables): before the
    # first episode, demo_episodes episodes of the demonstrator (DEMONSTRATORS: the `gap` rule
    # at guide_distance / guide_horizon, or SUMO's driver) are played on seeds of the run's own, with the
    # training reward, and kept for good in the replay buffer beside the agent's transitions;
    # demo_pretrain updates on them alone come first; then every batch draws demo_ratio of its
    # rows from them, and those rows add DQfD's large-margin loss
    # max_a [Q(s, a) + demo_margin 1(a != a_E)] - Q(s, a_E) at weight demo_weight. The update
    # then runs on the module path. Demonstration episodes count in the run's budget beside
    # its own (the training summary, results.csv's demo_episodes).
    demo_episodes: int = 0
    demo_policy: str = "gap"
    demo_ratio: float = 0.25
    demo_margin: float = 0.8
    demo_weight: float = 1.0
    demo_pretrain: int = 1000
    # A collision-rate constraint (0 disables): the C.R. [%] of training episodes the user
    # accepts. The weight of the collision term becomes a Lagrange multiplier learned by dual
    # ascent after each episode, lambda <- max(0, lambda + lagrange_lr (crashed - target)),
    # from -collision_penalty; the replay keeps each transition's discounted collisions apart
    # from its reward and the TD target reads r - lambda c with the multiplier of now
    # (constrained RL, Altman 1999; the RCPO of Tessler et al. 2019 in DQN's setting).
    target_collision_pct: float = 0.0
    lagrange_lr: float = 1.0  # [reward per episode] the multiplier's step size
    # The episodes the dual step reads: "greedy", those in which the agent took no exploratory
    # action (the C.R. of the policy being learned, which is what the target states); "all",
    # every training episode (exploration's collisions too, so early on far above the target).
    lagrange_episodes: str = "greedy"

    def __post_init__(self) -> None:
        _require(0.0 <= self.gamma <= 1.0, "gamma", "must be in [0, 1]")
        _require(self.demo_policy in DEMONSTRATORS, "demo_policy",
                 f"unknown demonstrator {self.demo_policy!r} (known: {', '.join(DEMONSTRATORS)})")
        _require(self.demo_episodes >= 0, "demo_episodes", f"must be >= 0 (0: no demonstrations), got {self.demo_episodes}")
        _require(self.demo_pretrain >= 0, "demo_pretrain", f"must be >= 0, got {self.demo_pretrain}")
        _require(0.0 < self.demo_ratio < 1.0, "demo_ratio", f"must be in (0, 1) (a share of each batch), got {self.demo_ratio}")
        _non_negative(self, "demo_margin", "demo_weight")
        _require(self.target_collision_pct == 0.0 or 0.0 < self.target_collision_pct < 100.0, "target_collision_pct",
                 f"must be in (0, 100) [%] (0: no constraint), got {self.target_collision_pct}")
        _positive(self, "lagrange_lr")
        _require(self.lagrange_episodes in ("greedy", "all"), "lagrange_episodes",
                 f"must be greedy or all, got {self.lagrange_episodes!r}")
        _require(not (self.demo_episodes and self.prioritized), "demo_episodes",
                 "demonstrations and prioritized replay do not go together yet (set learner.prioritized=false)")
        _require(0.0 <= self.guide <= 1.0, "guide", f"must be in [0, 1] (a fraction of the exploratory actions), got {self.guide}")
        _positive(self, "guide_distance", "guide_horizon")
        for name in ("epsilon", "epsilon_start"):
            _require(0.0 <= getattr(self, name) <= 1.0, name, "must be in [0, 1]")
        for name in ("buffer_size", "batch_size", "target_update", "train_frequency", "epsilon_decay_steps", "gradient_steps", "n_step",
                     "target_average"):
            _require(getattr(self, name) >= 1, name, "must be >= 1")
        _require(self.learning_starts >= 0, "learning_starts", "must be >= 0")
        _require(self.lr_decay_steps >= 0, "lr_decay_steps", "must be >= 0 (0: a constant lr)")
        _require(self.reset_every >= 0, "reset_every", "must be >= 0 (0: no resets) [env steps]")
        _non_negative(self, "lr_final")
        _require(0.0 < self.tau <= 1.0, "tau", f"must be in (0, 1], got {self.tau}")
        _require(self.collision_penalty <= 0.0, "collision_penalty", f"must be <= 0 (a penalty), got {self.collision_penalty}")
        _positive(self, "lr")
        _non_negative(self, "max_grad_norm", "per_alpha", "aux_collision")
        _require(0.0 <= self.per_beta <= 1.0, "per_beta", "must be in [0, 1]")
        _require(self.per_beta_steps >= 1, "per_beta_steps", "must be >= 1")


@dataclass(frozen=True)
class RunConfig:
    """One training run: what to train on and where to write it."""

    backend: str = "sumo"  # simulator backend
    scenario: str = "left"  # bundled task name or path to a scenario XML
    model: str = "cgrl"  # model preset name (cgrl_sumo.learn.presets.MODEL_PRESETS)
    preset: str = "default"  # learner preset name (cgrl_sumo.learn.presets.LEARNER_PRESETS): default or table2
    episodes: int = 1000  # training episodes (paper: 1000)
    seed: int = 0  # master seed; env seeds and torch seeds derive from it
    checkpoint_every: int = 100  # [episodes] between checkpoints
    torch_threads: int = 1  # torch threads of the learner (small graphs run many times slower on 2; docs/design.md)
    out: str = "runs"  # parent folder of run folders
    # [episodes] keep the online network's weights after each of these many episodes
    # (snapshots/episode-NNNNNN.pt, ~0.1 MB each): `cgrl-sumo budget` evaluates them (budget curves)
    snapshots: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        _require(1 <= self.episodes < 1_000_000, "episodes", "must be in [1, 1000000) (episode seeds are seed * 1e6 + episode)")
        _require(self.checkpoint_every >= 1, "checkpoint_every", "must be >= 1")
        _require(self.torch_threads >= 1, "torch_threads", "must be >= 1")
        _require(all(k >= 1 for k in self.snapshots), "snapshots", f"episode counts must be >= 1, got {self.snapshots}")
        # training env seeds are seed * 1e6 + episode; evaluation seeds start at 5e8
        _require(0 <= self.seed < 500, "seed", f"must be in [0, 500) so training and evaluation seeds stay disjoint, got {self.seed}")


@dataclass(frozen=True)
class TrainConfig:
    """Everything a run needs, nested; saved as config.json in the run folder."""

    run: RunConfig = field(default_factory=RunConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    causal: CausalConfig = field(default_factory=CausalConfig)


# Sections by name: the scenario XML's elements, and what ``train --set`` adds to them.
SCENARIO_SECTIONS: dict[str, type] = {
    "env": EnvConfig, "ego": EgoConfig, "traffic": TrafficConfig, "reward": RewardConfig, "graph": GraphConfig,
}
TRAIN_SECTIONS = tuple(f.name for f in dataclasses.fields(TrainConfig))  # run, model, learner, causal


def split_settings(pairs: list[str], train: bool = False) -> tuple[dict, dict]:
    """``SECTION.FIELD=VALUE`` pairs split into train settings (``learner.lr``) and scenario
    overrides (``traffic__main_rate``); a pair naming no known section is an InputError."""
    from cgrl_sumo.errors import InputError

    settings, scenario = {}, {}
    sections = tuple(SCENARIO_SECTIONS) + (TRAIN_SECTIONS if train else ())
    for pair in pairs:
        key, sep, value = pair.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or section not in sections or not name:
            raise InputError(f"--set {pair}: expected SECTION.FIELD=VALUE (sections: {', '.join(sections)})")
        if section in SCENARIO_SECTIONS:
            scenario[f"{section}__{name}"] = value.strip()
        else:
            settings[key.strip()] = value.strip()
    return settings, scenario


# --------------------------------------------------------------------------- building


def _convert(value: Any, annotation: Any, name: str) -> Any:
    """Converts a plain value (XML attribute string, JSON value) to a field's type."""
    origin = typing.get_origin(annotation)
    try:
        if dataclasses.is_dataclass(annotation):
            if isinstance(value, annotation):
                return value
            _require(isinstance(value, dict), name, "must be a mapping")
            return build(annotation, value, prefix=f"{name}.")
        if origin is tuple:
            items = value.split() if isinstance(value, str) else list(value)
            args = typing.get_args(annotation)
            item_type = args[0]
            if len(args) == 2 and args[1] is Ellipsis:
                return tuple(item_type(v) for v in items)
            _require(len(items) == len(args), name, f"needs {len(args)} values, got {len(items)}")
            return tuple(t(v) for t, v in zip(args, items))
        if annotation is bool:
            if isinstance(value, str):
                _require(value.lower() in ("true", "false", "1", "0"), name, f"must be true or false, got {value!r}")
                return value.lower() in ("true", "1")
            return bool(value)
        if annotation is int:
            if isinstance(value, float) and not value.is_integer():
                raise ValueError(value)
            return int(value)
        if annotation is float:
            return float(value)
        return annotation(value)
    except ConfigError:
        raise
    except (TypeError, ValueError):
        raise ConfigError(name, f"cannot read {value!r} as {getattr(annotation, '__name__', annotation)}") from None


def build(cls: type, values: dict[str, Any], prefix: str = "") -> Any:
    """Builds a config dataclass from plain values, recursively, validating every field.

    Unknown keys raise ConfigError naming them; missing keys keep their defaults.
    """
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in values.items():
        _require(key in names, f"{prefix}{key}", f"unknown field (known: {', '.join(sorted(names))})")
        kwargs[key] = _convert(value, hints[key], f"{prefix}{key}")
    try:
        return cls(**kwargs)
    except ConfigError as error:
        raise ConfigError(f"{prefix}{error.field}", error.message) from None


def override(config: Any, values: dict[str, Any], prefix: str = "") -> Any:
    """A copy of ``config`` with dotted keys (``"learner.lr"``) replaced, validated."""
    nested: dict[str, Any] = {}
    for key, value in values.items():
        head, _, rest = key.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            nested[head] = value
    plain = {}
    for key, value in nested.items():
        current = getattr(config, key, None)
        if isinstance(value, dict) and dataclasses.is_dataclass(current):
            plain[key] = override(current, value, prefix=f"{prefix}{key}.")
        else:
            plain[key] = value
    merged = {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}
    merged.update(plain)
    return build(type(config), merged, prefix=prefix)


def to_dict(config: Any) -> dict[str, Any]:
    """Plain nested dict (tuples as lists) for JSON."""
    return json_ready(dataclasses.asdict(config))


def json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    return value


# --------------------------------------------------------------------------- experiment files


def _toml():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    return tomllib


def _line_of(text: str, section: str | None, field: str | None = None) -> int:
    """The 1-based line of ``[section]`` (or of ``field = ...`` inside it; section None: above
    every table) in a TOML text; 0 if not found."""
    current = None
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.split("#", 1)[0].strip()
        if stripped.startswith("[") and stripped.endswith("]"):
            current = stripped.strip("[]").strip()
            if field is None and current == section:
                return number
        elif field is not None and current == section and stripped.partition("=")[0].strip() == field:
            return number
    return 0


def _as_setting(value: Any) -> str:
    """A TOML value as the text ``--set`` takes: lists space-separated, booleans true/false."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return " ".join(_as_setting(v) for v in value)
    return repr(value) if isinstance(value, float) else str(value)


def read_experiment(path: Path | str, classes: dict[str, type]) -> dict[str, dict[str, Any]]:
    """An experiment file (TOML): ``[section]`` tables of ``field = value``, the sections and
    fields of ``--set`` (``classes``: section name -> its config dataclass). Every field is
    checked against its dataclass: an unknown section or field, or a value of the wrong type,
    is one InputError naming the file, the line and the field. Returns {section: {field: value}}."""
    from cgrl_sumo.errors import InputError

    path = Path(path)
    try:
        text = path.read_text()
        data = _toml().loads(text)
    except OSError as error:
        raise InputError(f"{path}: --config: cannot be read ({error.strerror or error})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: --config: not a text file") from None
    except ValueError as error:  # tomllib.TOMLDecodeError names the line and column
        raise InputError(f"{path}: --config: not valid TOML ({error})") from None
    for section, fields in data.items():
        if section not in classes or not isinstance(fields, dict):
            where = _line_of(text, section) if isinstance(fields, dict) else _line_of(text, None, section)  # a key above any [section]
            raise InputError(f"{path}: line {where}: [{section}]: unknown section (known: {', '.join(classes)})")
        cls = classes[section]
        hints, names = typing.get_type_hints(cls), {f.name for f in dataclasses.fields(cls)}
        for name, value in fields.items():
            where = _line_of(text, section, name)
            if name not in names:
                raise InputError(f"{path}: line {where}: {section}.{name}: unknown field (known: {', '.join(sorted(names))})")
            try:
                _convert(_as_setting(value), hints[name], name)  # the text --set would pass, read as --set reads it
            except ConfigError as error:
                raise InputError(f"{path}: line {where}: {section}.{name}: {error.message}") from None
    return data


def experiment_pairs(data: dict[str, dict[str, Any]], skip: tuple[str, ...] = ()) -> list[str]:
    """The ``SECTION.FIELD=VALUE`` pairs of an experiment file's sections (but ``skip``)."""
    return [f"{section}.{name}={_as_setting(value)}" for section, fields in data.items() if section not in skip
            for name, value in fields.items()]


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if value != value else ("inf" if value > 0 else "-inf")  # TOML's spellings
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return '"' + str(value).replace("\\", "\\\\").replace('"', '\\"') + '"'


def experiment_text(sections: dict[str, dict[str, Any]], header: str = "") -> str:
    """``sections`` as an experiment file :func:`read_experiment` reads back to the same values."""
    lines = [f"# {line}" for line in header.splitlines()] + ([""] if header else [])
    for section, fields in sections.items():
        if not fields:
            continue
        lines.append(f"[{section}]")
        lines += [f"{name} = {_toml_value(value)}" for name, value in fields.items()]
        lines.append("")
    return "\n".join(lines)
