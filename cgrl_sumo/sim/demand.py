"""Traffic demand, independent of any simulator (docs/environment.md).

Both backends ask this module which HVs enter and where the initial ones stand, so
``cgrl-sumo compare`` runs the same demand on SUMO and highway-env.

``flow`` (the default): every arm entry is a Bernoulli trial per simulator step with
probability ``rate * dt``, SUMO's ``<flow probability=...>`` semantics: a Poisson stream
of ``rate`` veh/s entering at the arm's far end. Each arrival takes a uniformly random exit
(no U-turn). Arrivals while ``hv_count`` HVs are in the scene (queued ones included) are
dropped, so ``hv_count`` is a cap. The initial HVs are placed in the demand's free-flow
steady state: on each edge of an entry's arm a stationary renewal process of density
``rate / v0`` (veh/m; headways one vehicle length plus the jam distance plus an
exponential, so a Poisson stream that never overlaps), on each edge of an exit's arm the
same with the exit's inflow (each entry's rate split evenly over its exits); the scenario's
warm-up then lets queues form at the minor arms. An arm is its chain of edges up to the
net's ``arm_length`` (:class:`~cgrl_sumo.sim.network.NetInfo`).

``keep``: the stress setting: ``hv_count`` HVs on random slots of
every arm, and every HV that leaves replaced at a random arm entry (saturates 30 m arms).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cgrl_sumo.config import TrafficConfig
from cgrl_sumo.sim.network import NetInfo


def entry_rate(net: NetInfo, entry: str, traffic: TrafficConfig) -> float:
    """[veh/s] the demand at an entry edge (TrafficConfig main_rate/minor_rate/arm_rates)."""
    overrides = traffic.rate_overrides
    if entry in overrides:
        return overrides[entry]
    return traffic.main_rate if entry in net.main_entries else traffic.minor_rate


class Placement(NamedTuple):
    edge: str  # the edge the HV starts on (any edge of an arm's chain)
    position: float  # [m] front bumper along the edge
    exit: str | None  # its exit edge when it starts on an entry's arm; None on an exit's


def edge_slots(edge_length: float, length: float, min_gap: float, jitter: float) -> list[float]:
    """Front-bumper positions of the HV slots on an edge, ``length + min_gap`` apart.

    ``jitter`` in [0, 1) shifts all slots by a share of the spare room at the edge's end.
    """
    slot = length + min_gap
    if edge_length < length:
        return []
    count = int((edge_length - length) // slot) + 1
    spare = edge_length - length - (count - 1) * slot
    return [length + k * slot + jitter * spare for k in range(count)]


class _Trials:
    """The Bernoulli trials of every arm for the next ``steps`` simulation steps, drawn from
    ``rng`` as one block: numpy's per-call cost, not the draws, is most of a step's Python on
    four values. Step k takes row k, the same uniforms one ``rng.random(E)`` per step would
    have drawn. Before anything else draws from ``rng`` (an HV's exit), :meth:`sync` puts it
    where those per-step draws would have left it, so the stream and every episode stay the
    same. ``next_hit``: the first row with an arrival (``steps`` when none)."""

    def __init__(self, rng: np.random.Generator, chances: np.ndarray, steps: int = 32):
        self.rng, self.start, self.width = rng, rng.bit_generator.state, chances.size
        self.hits = rng.random((steps, chances.size)) < chances  # (steps, E)
        first = int(self.hits.argmax())  # the first arrival, in row-major order (0 when there is none)
        self.steps, self.row = steps, 0
        self.next_hit = first // self.width if self.hits.flat[first] else steps

    def sync(self) -> None:
        """``rng`` where one draw of E per row taken so far leaves it (the rest of the block given
        back); advance() drops the generator's spare 32 bits, so they are put back too."""
        bit_generator = self.rng.bit_generator
        bit_generator.state = self.start
        bit_generator.advance(self.row * self.width)
        state = bit_generator.state
        state["has_uint32"], state["uinteger"] = self.start["has_uint32"], self.start["uinteger"]
        bit_generator.state = state


class Demand:
    """The arrivals and the initial HVs of one scenario's traffic on one net."""

    def __init__(self, traffic: TrafficConfig, net: NetInfo):
        self.traffic, self.net = traffic, net
        self.entries = net.entries
        self.rates = np.array([entry_rate(net, e, traffic) for e in net.entries])  # (E,) [veh/s]
        self.exits = {e: net.exits_of(e) for e in net.entries}
        self._trials: _Trials | None = None  # the block the arrivals of the next steps come from
        self._chances: tuple[float, np.ndarray] = (np.nan, self.rates)  # (dt, rate * dt per entry)

    def exit_inflow(self, exit: str) -> float:
        """[veh/s] into an exit edge: each entry's rate split evenly over its exits."""
        return float(sum(rate / len(self.exits[e]) for e, rate in zip(self.entries, self.rates) if exit in self.exits[e]))

    def random_exit(self, entry: str, rng: np.random.Generator) -> str:
        exits = self.exits[entry]
        return exits[int(rng.integers(len(exits)))]

    def sync(self, rng: np.random.Generator) -> None:
        """Puts ``rng`` where one draw per step would have left it (:class:`_Trials`): call it
        before drawing from ``rng`` anything but :meth:`arrivals` (``initial`` does)."""
        if self._trials is not None and self._trials.rng is rng:
            self._trials.sync()
        self._trials = None

    def arrivals(self, rng: np.random.Generator, dt: float, in_scene: int) -> list[tuple[str, str]]:
        """(entry, exit) of the HVs that enter during one step of ``dt`` seconds.

        ``in_scene`` counts the HVs already in the scene or waiting to enter. The trials are
        drawn ahead in blocks (:class:`_Trials`); :meth:`sync` before other draws from ``rng``.
        """
        room = self.traffic.hv_count - in_scene
        if room <= 0:
            return []
        if self.traffic.demand == "keep":
            picks = rng.integers(len(self.entries), size=room)
            return [(self.entries[i], self.random_exit(self.entries[i], rng)) for i in picks]
        trials = self._trials
        if trials is None or trials.row == trials.steps or trials.rng is not rng or self._chances[0] != dt:
            self.sync(rng)
            if self._chances[0] != dt:
                self._chances = (dt, self.rates * dt)
            trials = self._trials = _Trials(rng, self._chances[1])
        row = trials.row
        trials.row += 1
        if row < trials.next_hit:
            return []
        # this step has arrivals: the exits (and the cap's pick) draw from rng after its trials
        hits = np.flatnonzero(trials.hits[row])
        self.sync(rng)
        if hits.size > room:
            hits = rng.permutation(hits)[:room]
        return [(self.entries[i], self.random_exit(self.entries[i], rng)) for i in hits.tolist()]

    def initial(self, rng: np.random.Generator) -> list[Placement]:
        """Where the HVs stand before the warm-up (at most ``hv_count``)."""
        self.sync(rng)
        traffic, net = self.traffic, self.net
        slot = traffic.length + traffic.min_gap
        placements: list[Placement] = []
        if traffic.demand == "keep":
            slots = []
            for edge in net.edge_lengths:
                start, end = net.span(edge)  # the part of the edge inside its arm
                slots += [(edge, start + position) for position in edge_slots(end - start, traffic.length, traffic.min_gap, float(rng.uniform()))]
            order = rng.permutation(len(slots))
            for k in order[: traffic.hv_count]:
                edge, position = slots[k]
                arm = net.arm_of(edge)
                exit = self.random_exit(arm, rng) if arm in self.exits else None
                placements.append(Placement(edge, position, exit))
            return placements
        for edge in net.edge_lengths:
            start, end = net.span(edge)  # the part of the edge inside its arm
            arm = net.arm_of(edge)
            rate = float(self.rates[self.entries.index(arm)]) if arm in self.exits else self.exit_inflow(arm)
            if rate <= 0:
                continue
            # Headways slot + Exp(mean - slot) keep the mean v0 / rate and never overlap; the
            # first front is drawn from the stationary residual of that renewal process.
            mean_headway = max(traffic.desired_speed / rate, slot + 1e-6)  # [m] between fronts
            spread = mean_headway - slot
            if rng.random() < slot / mean_headway:
                position = start + traffic.length + rng.uniform(0.0, slot)
            else:
                position = start + traffic.length + slot + rng.exponential(spread)
            while position <= end:
                exit = self.random_exit(arm, rng) if arm in self.exits else None
                placements.append(Placement(edge, float(position), exit))
                position += slot + rng.exponential(spread)
        if len(placements) > traffic.hv_count:
            keep = np.sort(rng.permutation(len(placements))[: traffic.hv_count])
            placements = [placements[k] for k in keep]
        return placements
