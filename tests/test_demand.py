"""The demand model (cgrl_sumo/sim/demand.py): SUMO flow semantics, the cap, steady-state placement."""

import numpy as np
import pytest

from cgrl_sumo.config import TrafficConfig
from cgrl_sumo.sim.demand import Demand, entry_rate
from cgrl_sumo.sim.scenario import load_scenario

NET = load_scenario("left").net
DT = 0.1


def test_main_and_minor_entries_come_from_edge_priorities():
    assert set(NET.main_entries) == {"e_in", "w_in"}
    assert entry_rate(NET, "w_in", TrafficConfig(main_rate=0.3, minor_rate=0.1)) == 0.3
    assert entry_rate(NET, "n_in", TrafficConfig(main_rate=0.3, minor_rate=0.1)) == 0.1
    assert entry_rate(NET, "s_in", TrafficConfig(arm_rates=("s_in=0",))) == 0.0


def test_arrivals_follow_the_rates_per_arm_and_never_u_turn():
    demand = Demand(TrafficConfig(main_rate=0.3, minor_rate=0.1, arm_rates=("s_in=0",)), NET)
    rng = np.random.default_rng(0)
    steps = 100_000  # 10,000 s
    counts = {e: 0 for e in NET.entries}
    for _ in range(steps):
        for entry, exit in demand.arrivals(rng, DT, in_scene=0):
            counts[entry] += 1
            assert exit[0] != entry[0]  # s_in never leaves on s_out
    seconds = steps * DT
    for entry, expected in (("w_in", 0.3), ("e_in", 0.3), ("n_in", 0.1), ("s_in", 0.0)):
        assert counts[entry] / seconds == pytest.approx(expected, abs=4 * np.sqrt(max(expected, 1e-9) / seconds) + 1e-9)


def test_the_cap_drops_arrivals():
    demand = Demand(TrafficConfig(hv_count=3, main_rate=5.0, minor_rate=5.0), NET)  # p = 0.5 per step and arm
    rng = np.random.default_rng(1)
    assert demand.arrivals(rng, DT, in_scene=3) == []
    for _ in range(200):
        assert len(demand.arrivals(rng, DT, in_scene=1)) <= 2


def test_arrivals_draw_what_the_array_form_draws():
    """arrivals() draws the trials of the next steps in blocks; it must take the same draws and
    give the same HVs as one numpy draw per step (the episodes depend on it), and after sync()
    leave the generator where that would: here with the cap binding (no draw), several HVs in
    one step (the cap's pick) and another draw from the generator between the steps."""
    demand = Demand(TrafficConfig(hv_count=3, main_rate=2.0, minor_rate=0.5), NET)
    mine, theirs = np.random.default_rng(5), np.random.default_rng(5)
    total = 0
    for step in range(5_000):
        in_scene = step % 5  # the cap binds at 3 and 4
        got = demand.arrivals(mine, DT, in_scene)
        expected = []
        if demand.traffic.hv_count - in_scene > 0:
            hits = np.flatnonzero(theirs.random(len(demand.entries)) < demand.rates * DT)
            if hits.size > demand.traffic.hv_count - in_scene:
                hits = theirs.permutation(hits)[: demand.traffic.hv_count - in_scene]
            expected = [(demand.entries[i], demand.random_exit(demand.entries[i], theirs)) for i in hits]
        assert got == expected
        total += len(got)
        if step % 97 == 0:  # something else draws from the same generator
            demand.sync(mine)
            assert mine.integers(10) == theirs.integers(10)
    assert total > 1_000
    demand.sync(mine)
    assert mine.bit_generator.state == theirs.bit_generator.state


def test_sync_puts_the_generator_where_per_step_draws_leave_it():
    demand = Demand(TrafficConfig(main_rate=0.01, minor_rate=0.01), NET)  # a quiet hour: no arrival in these steps
    mine, theirs = np.random.default_rng(9), np.random.default_rng(9)
    mine.integers(3), theirs.integers(3)  # half a word kept in the generator
    for _ in range(7):
        assert demand.arrivals(mine, DT, in_scene=0) == []
        theirs.random(len(demand.entries))
    assert mine.bit_generator.state != theirs.bit_generator.state  # drawn ahead ...
    demand.sync(mine)  # ... and given back
    assert mine.bit_generator.state == theirs.bit_generator.state


def test_initial_placement_is_the_free_flow_steady_state():
    traffic = TrafficConfig(hv_count=100, main_rate=0.2, minor_rate=0.1, arm_rates=("s_in=0",))
    demand = Demand(traffic, NET)
    rng = np.random.default_rng(2)
    slot = traffic.length + traffic.min_gap
    per_edge = {e: 0 for e in NET.edge_lengths}
    samples = 3000
    for _ in range(samples):
        placements = demand.initial(rng)
        for edge in NET.edge_lengths:
            positions = sorted(p.position for p in placements if p.edge == edge)
            assert all(b - a >= slot - 1e-9 for a, b in zip(positions, positions[1:]))  # no overlaps
            assert all(traffic.length <= p <= NET.edge_lengths[edge] for p in positions)
            per_edge[edge] += len(positions)
        assert all((p.exit is None) == (p.edge not in NET.entries) for p in placements)
    # density rate / v0 on the entries, the turned-in share on the exits (30 m arms, v0 8 m/s)
    assert per_edge["s_in"] == 0
    for edge, rate in (("w_in", 0.2), ("n_in", 0.1), ("e_out", demand.exit_inflow("e_out"))):
        expected = rate / traffic.desired_speed * (NET.edge_lengths[edge] - traffic.length)  # fronts in [length, L]
        assert per_edge[edge] / samples == pytest.approx(expected, rel=0.15), edge
    assert demand.exit_inflow("e_out") == pytest.approx(0.2 / 3 + 0.1 / 3)  # from w_in straight, n_in left


def test_initial_placement_respects_the_cap():
    demand = Demand(TrafficConfig(hv_count=2, main_rate=1.0, minor_rate=1.0), NET)
    rng = np.random.default_rng(3)
    assert all(len(demand.initial(rng)) <= 2 for _ in range(50))


def test_keep_is_the_saturated_stress_setting():
    demand = Demand(TrafficConfig(hv_count=15, demand="keep"), NET)
    rng = np.random.default_rng(4)
    assert len(demand.initial(rng)) == 15  # the 30 m arms hold 24
    assert len(demand.arrivals(rng, DT, in_scene=12)) == 3  # every missing HV queues at once
