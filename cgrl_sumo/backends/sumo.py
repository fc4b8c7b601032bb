"""The SUMO backend: the only module that imports libsumo or traci.

It loads the scenario's net, keeps ``hv_count`` IDM vehicles in the scene, drives the ego
with the shared speed controller (:mod:`cgrl_sumo.control`) with SUMO's safety checks off,
and reports plain vehicle states in the common frame plus the ego's flags. Everything above
it (graph, reward, termination) is simulator-independent.

libsumo allows one simulation per process: parallel envs are separate processes (a second
``SumoBackend`` in the same process raises). ``gui=True`` runs the same episode in
sumo-gui through TraCI instead.
"""

from __future__ import annotations

import contextlib
import math
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from cgrl_sumo.control import next_speed
from cgrl_sumo.errors import InputError
from cgrl_sumo.scenario import Scenario
from cgrl_sumo.vehicles import StepFlags, Vehicles, sumo_angle_to_heading

EGO = "ego"
# Speed mode 32: bits 0-4 off (no safe speed, no accel/decel limits, no right of way, no
# red-light braking) and bit 5 on (disregard right of way inside the junction), so SUMO
# never brakes for the agent and the ego can collide.
EGO_SPEED_MODE = 32
_active_libsumo: "SumoBackend | None" = None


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


def _sumo_module(traci: bool):
    if traci:
        import traci

        return traci
    import libsumo

    return libsumo


class SumoBackend:
    """One SUMO simulation of a scenario, restarted at every reset with the episode seed."""

    name = "sumo"

    def __init__(self, scenario: Scenario, gui: bool = False, traci: bool = False):
        global _active_libsumo
        self.scenario = scenario
        self.gui = gui
        self.traci = gui or traci  # TraCI over a socket (sumo-gui, or headless sumo with traci=True)
        self.sumo = _sumo_module(self.traci)
        self.tc = self.sumo.constants
        if not self.traci and _active_libsumo is not None and not _active_libsumo.closed:
            raise RuntimeError(
                "libsumo runs one simulation per process; close the other env first or use one process per env"
            )
        self._dir = Path(tempfile.mkdtemp(prefix="cgrl_sumo_"))
        self._routes_file = self._dir / "traffic.rou.xml"
        self._write_routes()
        self._started = False
        self.closed = False
        if not self.traci:
            _active_libsumo = self
        net = scenario.net
        self._routes = [f"r_{entry}_{exit}" for entry, exit in net.routes]
        self._ego_vars = (
            self.tc.VAR_POSITION,
            self.tc.VAR_ANGLE,
            self.tc.VAR_SPEED,
            self.tc.VAR_ROAD_ID,
            self.tc.VAR_LANEPOSITION,
        )
        self._hv_vars = (self.tc.VAR_POSITION, self.tc.VAR_ANGLE, self.tc.VAR_SPEED)
        self._rng = np.random.default_rng(0)
        self._hv_serial = 0
        self._time = 0.0
        self._crossing_time = math.nan
        self._ego_state: dict = {}
        self._ego_in = False
        self._last_ego: dict = {}

    # ------------------------------------------------------------------ set-up

    def _write_routes(self) -> None:
        traffic, ego = self.scenario.traffic, self.scenario.ego
        net = self.scenario.net
        routes = "\n".join(
            [f'    <route id="r_{entry}_{exit}" edges="{entry} {exit}"/>' for entry, exit in net.routes]
            + [f'    <route id="x_{edge}" edges="{edge}"/>' for edge in net.edge_lengths if edge not in net.entries]
        )
        self._routes_file.write_text(
            f"""<routes>
    <vType id="hv" vClass="passenger" carFollowModel="IDM" accel="{traffic.accel}" decel="{traffic.decel}"
           emergencyDecel="{max(9.0, traffic.decel)}" tau="{traffic.tau}" minGap="{traffic.min_gap}"
           delta="{traffic.delta}" maxSpeed="{traffic.desired_speed}" speedFactor="1" speedDev="{traffic.speed_dev}"
           length="{traffic.length}" width="{traffic.width}"/>
    <vType id="ego" vClass="passenger" accel="{ego.max_accel}" decel="{ego.max_decel}" emergencyDecel="{ego.max_decel}"
           maxSpeed="{max(ego.target_speeds) + 1.0}" minGap="0" length="{ego.length}" width="{ego.width}"
           color="1,0,0"/>
{routes}
    <route id="ego_route" edges="{ego.origin} {ego.destination}"/>
</routes>
"""
        )

    def _options(self, seed: int) -> list[str]:
        env = self.scenario.env
        options = [
            "-n", str(self.scenario.net_file),
            "-r", str(self._routes_file),
            "--step-length", repr(env.step_length),
            "--seed", str(seed),
            # Junction collisions are only registered with this flag (and not on
            # 'unregulated' junctions); 'warn' keeps the vehicles so the episode can end
            # cleanly; mingap-factor 0 counts physical contact only, not minGap violations.
            "--collision.check-junctions", "true",
            "--collision.action", "warn",
            "--collision.mingap-factor", "0",
            "--time-to-teleport", "-1",
            # The ego must not wait behind HVs queued for the same arm entry.
            "--eager-insert", "true",
            "--no-step-log", "true",
            "--no-warnings", "true",
            "--duration-log.disable", "true",
        ]
        if self.gui:
            options += ["--start", "true", "--quit-on-end", "true", "--delay", "100"]
        return options

    def _load(self, seed: int) -> None:
        if not self._started:
            binary = "sumo-gui" if self.gui else "sumo"
            try:
                # traci prints "Retrying in 1 seconds" while sumo-gui starts: keep stdout for results
                with contextlib.redirect_stdout(sys.stderr):
                    self.sumo.start([binary] + self._options(seed))
            except Exception as error:
                raise InputError(f"{self.scenario.net_file}: net: SUMO could not load it ({error})") from None
            self._started = True
        else:
            self.sumo.load(self._options(seed))

    # ------------------------------------------------------------------ episode

    def reset(self, seed: int) -> None:
        """Restarts the simulation: HVs at random places, warm-up, then the ego enters."""
        s, scenario = self.sumo, self.scenario
        self._load(seed)
        self._rng = np.random.default_rng(seed)
        self._hv_serial = 0
        self._time = 0.0
        self._crossing_time = math.nan
        self._ego_in = False
        self._place_initial_traffic()
        warmup_steps = int(round(scenario.env.warmup / scenario.env.step_length))
        for k in range(warmup_steps):
            # The last warm-up step adds no HV: one added now would not be pending yet,
            # and could be inserted at the ego's place together with the ego.
            self._sim_step(top_up=k < warmup_steps - 1)

        # As highway-env: HVs too close to where the ego enters are taken away (and replaced
        # at an arm entry), so an episode does not start inside a collision.
        ego_x, ego_y = self._ego_entry_point()
        for vid, values in s.vehicle.getAllSubscriptionResults().items():
            x, y = values[self.tc.VAR_POSITION]
            if math.hypot(x - ego_x, y - ego_y) < scenario.ego.clearance:
                s.vehicle.unsubscribe(vid)  # a removed vehicle left subscribed makes the next step raise
                s.vehicle.remove(vid)
        for vid in s.simulation.getPendingVehicles():  # queued HVs could take its place
            s.vehicle.remove(vid)
        ego = scenario.ego
        s.vehicle.add(
            EGO, "ego_route", typeID="ego", departLane="first",
            departPos=repr(ego.depart_pos), departSpeed=repr(ego.depart_speed),
        )
        s.vehicle.setSpeedMode(EGO, EGO_SPEED_MODE)
        s.vehicle.setLaneChangeMode(EGO, 0)
        self._sim_step(top_up=False)  # no replacement may take the ego's place
        if not self._ego_state:
            raise InputError(
                f"{scenario.path}: <ego> depart_speed: SUMO refused to insert the ego at {ego.origin} "
                f"{ego.depart_pos} m with {ego.depart_speed} m/s (too close to the junction to stop?)"
            )
        self._time = 0.0

    def _ego_entry_point(self) -> tuple[float, float]:
        ego = self.scenario.ego
        x, y = self.sumo.simulation.convert2D(ego.origin, ego.depart_pos, 0)
        return x, y

    def _place_initial_traffic(self) -> None:
        """Puts hv_count HVs on random slots of every arm (entry and exit edges).

        Slots are spaced by length + min_gap (see ``edge_slots``); an HV on an entry edge
        gets a random destination (no U-turn), one on an exit edge just leaves. HVs that find
        no slot queue at a random arm entry.
        """
        traffic, net = self.scenario.traffic, self.scenario.net
        slots = [
            (edge, position)
            for edge, length in net.edge_lengths.items()
            for position in edge_slots(length, traffic.length, traffic.min_gap, float(self._rng.uniform()))
        ]
        order = self._rng.permutation(len(slots))
        for k in range(traffic.hv_count):
            if k >= len(slots):
                self._add_hv(self._random_route())
                continue
            edge, position = slots[order[k]]
            exits = [i for i, (entry, _exit) in enumerate(net.routes) if entry == edge]
            route = self._routes[int(self._rng.choice(exits))] if exits else f"x_{edge}"
            self._add_hv(route, f"{position:.2f}")

    def _random_route(self) -> str:
        return self._routes[int(self._rng.integers(len(self._routes)))]

    def _add_hv(self, route: str, position: str = "base") -> None:
        vid = f"hv{self._hv_serial}"
        self._hv_serial += 1
        self.sumo.vehicle.add(vid, route, typeID="hv", departLane="first", departPos=position, departSpeed="max")

    def _sim_step(self, top_up: bool = True) -> None:
        s = self.sumo
        s.simulationStep()
        for vid in s.simulation.getDepartedIDList():
            s.vehicle.subscribe(vid, self._ego_vars if vid == EGO else self._hv_vars)
            self._ego_in = self._ego_in or vid == EGO
        arrived = s.simulation.getArrivedIDList()
        if arrived:
            self._ego_in = self._ego_in and EGO not in arrived
        if top_up:
            # A departed HV is replaced at a random arm entry, where it waits until the
            # entry has room: that is what "15 HVs whenever space allows" means in SUMO.
            missing = self.scenario.traffic.hv_count - (s.simulation.getMinExpectedNumber() - self._ego_in)
            for _ in range(missing):
                self._add_hv(self._random_route())
        # Asking for the results of a vehicle not yet in the net would add an empty entry.
        self._ego_state = s.vehicle.getSubscriptionResults(EGO) if self._ego_in else {}

    def advance(self, target_speed: float) -> StepFlags:
        """Runs one decision interval with the ego tracking ``target_speed``."""
        s, tc, scenario = self.sumo, self.tc, self.scenario
        dt, ego = scenario.env.step_length, scenario.ego
        crashed = arrived = False
        for _ in range(scenario.env.substeps):
            speed = self._ego_state[tc.VAR_SPEED]
            s.vehicle.setSpeed(EGO, next_speed(speed, target_speed, dt, ego))
            self._sim_step()
            self._time += dt
            if not self._ego_state:  # SUMO removed it at the route's end
                arrived = True
                break
            road = self._ego_state[tc.VAR_ROAD_ID]
            if road == ego.destination and math.isnan(self._crossing_time):
                self._crossing_time = self._time
            if EGO in s.simulation.getCollidingVehiclesIDList():
                crashed = True
                break
            if road == ego.destination and self._ego_state[tc.VAR_LANEPOSITION] >= ego.arrival_pos:
                arrived = True
                break
        speed = float(self._ego_state.get(tc.VAR_SPEED, 0.0)) if self._ego_state else 0.0
        on_road = bool(self._ego_state.get(tc.VAR_ROAD_ID, "")) or arrived
        return StepFlags(crashed, arrived, on_road, speed, self._crossing_time)

    def vehicles(self) -> Vehicles:
        """Every vehicle in the scene, ego first, centres in the common frame."""
        tc = self.tc
        results = self.sumo.vehicle.getAllSubscriptionResults()
        ids, rows = [], []
        ego_values = results.get(EGO) or self._last_ego
        ordered = [(EGO, ego_values)] + [(vid, v) for vid, v in results.items() if vid != EGO]
        half_ego, half_hv = self.scenario.ego.length / 2, self.scenario.traffic.length / 2
        for vid, values in ordered:
            x, y = values[tc.VAR_POSITION]
            heading = sumo_angle_to_heading(values[tc.VAR_ANGLE])
            half = half_ego if vid == EGO else half_hv
            # SUMO's position is the front bumper; the common frame uses centres.
            rows.append((x - half * math.cos(heading), y - half * math.sin(heading), values[tc.VAR_SPEED], heading))
            ids.append(vid)
        if results.get(EGO):
            self._last_ego = results[EGO]
        return Vehicles.from_rows(ids, rows)

    def simulate_raw(self, steps: int) -> None:
        """Steps the simulation with nothing around it (the baseline of ``bench env``)."""
        for _ in range(steps):
            self.sumo.simulationStep()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        if self._started:
            with contextlib.suppress(Exception):  # already closed (the user closed sumo-gui's window)
                self.sumo.close()
        shutil.rmtree(self._dir, ignore_errors=True)
