"""The SUMO backend: the only module that imports libsumo or traci.

It loads the scenario's net, inserts IDM vehicles as the scenario's demand says
(:mod:`cgrl_sumo.sim.demand`), drives the ego with the shared speed controller
(:mod:`cgrl_sumo.sim.control`) with SUMO's safety checks off, and reports plain vehicle states
in the common frame plus the ego's flags. Everything above it (graph, reward, termination)
is simulator-independent.

``ego_driver="sumo"`` hands the ego to SUMO's own driver instead (the ``sumo`` reference
policy): speed mode 31 (safe speed, acceleration limits, right of way), Krauss with no
dawdling, and the junction-model parameters in ``SUMO_DRIVER``. It uses what SUMO knows
(every foe's route and intention), so it is an upper reference, not a baseline.

libsumo allows one simulation per process: the first ``SumoBackend`` of a process runs on
libsumo, any further one while it is open on TraCI (a sumo subprocess of its own, said once
in a warning), with the same episodes; ``traci=True`` asks for TraCI. ``gui=True`` runs the
same episode in sumo-gui through TraCI.
"""

from __future__ import annotations

import contextlib
import functools
import math
import shutil
import sys
import tempfile
import weakref
from pathlib import Path

import numpy as np

from cgrl_sumo.errors import InputError
from cgrl_sumo.log import log_once
from cgrl_sumo.sim.backends.protocol import Timer
from cgrl_sumo.sim.backends.sumo_calls import StepCalls, close_quietly, sumo_module
from cgrl_sumo.sim.backends.sumo_road_users import MIXED_OPTIONS, ROAD_SPEED_CAP, SumoRoadUsers
from cgrl_sumo.sim.backends.sumo_setup import SUMO_DRIVER, ego_speed_factor, hv_routes
from cgrl_sumo.sim.control import next_speed
from cgrl_sumo.sim.demand import Demand
from cgrl_sumo.sim.scenario import Scenario
from cgrl_sumo.sim.vehicles import StepFlags, Vehicles, sumo_angle_to_heading

EGO = "ego"
# Speed mode 32: bits 0-4 off (no safe speed, no accel/decel limits, no right of way, no
# red-light braking) and bit 5 on (disregard right of way inside the junction), so SUMO
# never brakes for the agent and the ego can collide.
EGO_SPEED_MODE = 32
# SUMO's own driver for the ego (ego_driver="sumo"): every check on (bits 0-4).
SUMO_DRIVER_SPEED_MODE = 31
EGO_DRIVERS = ("agent", "sumo")
RELEVANCE_DISTANCE = 40.0  # [m] look-ahead of the ground truth "which HVs constrain the ego"
_active_libsumo: SumoBackend | None = None


def close_libsumo() -> None:
    """Closes the process's libsumo simulation, if one is open (a worker that runs one task
    after another starts each from none)."""
    if _active_libsumo is not None and not _active_libsumo.closed:
        _active_libsumo.close()


class SumoBackend:
    """One SUMO simulation of a scenario, restarted at every reset with the episode seed.

    A reset restores the state saved right after the first load (``simulation.loadState``)
    instead of reloading the net and routes: ``simulation.load`` re-registers every SUMO option
    and re-parses both files, most of a reset's time. The two give the same episodes as long as
    nothing SUMO draws at random matters. (Clearing the vehicles out of the running simulation
    would be faster still, but SUMO's clock would then run on across episodes, and a few
    junction decisions in a thousand depend on it: an episode would depend on the ones before
    it.) One thing SUMO draws does matter, and only a load seeds it (``--seed``): the HVs'
    speed factors when ``traffic.speed_dev`` > 0, so those envs reload at every reset
    (``fast_reset`` says which; tests/envs/test_sumo_env.py checks the episodes equal
    bitwise). With a vehicle mix the project draws the factors (sim.road_users), so those
    restore. Persons do not: a restored simulation keeps a trace of the last episode's persons
    that can freeze a vehicle on a crossing, so a scenario with pedestrians reloads too. SUMO's
    own driver for the ego (``ego_driver="sumo"``) has its speed factor drawn here from the episode's seed, in SUMO's default distribution for cars
    (``EGO_SPEED_FACTOR``), instead of by SUMO at its insertion, so it restores too.
    """

    name = "sumo"

    def __init__(self, scenario: Scenario, gui: bool = False, traci: bool = False, ego_driver: str = "agent",
                 timer: Timer | None = None):
        """``timer``: SUMO's steps ("sumo") and the start state's restores ("restore") are
        charged to it (``bench env --split``); None times nothing."""
        global _active_libsumo
        self.scenario = scenario
        self._timer = timer
        self.set_ego_driver(ego_driver)
        self.gui = gui
        if not (gui or traci) and _active_libsumo is not None and not _active_libsumo.closed:
            # libsumo runs one simulation per process: a second env (an evaluation env beside the
            # training env, gymnasium's checker) runs on TraCI, a sumo process of its own, with
            # the same episodes (tests/envs/test_sumo_env.py)
            log_once("libsumo runs one simulation per process: this env and any further one run SUMO through TraCI "
                       "(a sumo subprocess each; the same episodes, slower steps)")
            traci = True
        self.traci = gui or traci  # TraCI over a socket (sumo-gui, or headless sumo with traci=True)
        self.sumo = sumo_module(self.traci)
        self.tc = self.sumo.constants
        self._label = f"cgrl_sumo_{id(self)}"  # a TraCI connection of its own: several can be open in one process
        self._dir = Path(tempfile.mkdtemp(prefix="cgrl_sumo_"))
        # removed by close(), and also when a backend nobody closed is collected or the process exits
        self._remove_dir = weakref.finalize(self, shutil.rmtree, self._dir, ignore_errors=True)
        self._routes_file = self._dir / "traffic.rou.xml"
        self._routes = hv_routes(scenario.net)
        # pedestrians, cyclists and the vehicle mix (sim.backends.sumo_road_users); None in a car-only scene
        self._users = SumoRoadUsers(self) if scenario.draws_road_users or scenario.graph.road_users else None
        self._write_routes()
        self._state_file = self._dir / "start.xml"  # the simulation at time 0, empty
        # see the class docstring: a mix draws its speed factors itself; persons need a reload
        self.fast_reset = (scenario.traffic.speed_dev == 0 or scenario.traffic.draws_speeds) and not scenario.pedestrians.enabled
        self._started = False
        self.closed = False
        if not self.traci:
            _active_libsumo = self
        self.demand = Demand(scenario.traffic, scenario.net)
        # (entry, exit) -> (the route an arriving HV drives, where it departs): the far end of the
        # entry's arm, inside its far edge where that reaches past the arm
        net = scenario.net
        starts = {entry: net.span(net.chain(entry)[0])[0] for entry in net.entries}
        self._arrival_routes = {(entry, exit): (f"r_{net.chain(entry)[0]}_{exit}", f"{starts[entry]:.2f}" if starts[entry] else "base")
                                for entry, exit in net.routes}
        # route id -> where on its last edge an HV leaves, where its exit's arm ends before that edge does
        self._route_ends = {route: f"{net.span(edges[-1])[1]:.2f}" for route, edges in self._routes.items()
                            if net.span(edges[-1])[1] < net.edge_lengths[edges[-1]]}
        # the ego's destination edges (it has crossed once on one) and the one it arrives on
        self._destination = frozenset(scenario.ego.destination_route)
        self._arrival_edge = scenario.ego.destination_route[-1]
        self._centre = scenario.net.centre  # read once: vehicles() runs every decision
        self._dt, self._substeps = scenario.env.step_length, scenario.env.substeps  # read once: every simulation step needs them
        self._subscribe_to(scenario)
        self._rng = np.random.default_rng(0)
        self._hv_serial = 0
        self._time = 0.0
        self._crossing_time = math.nan
        self._ego_in = False  # the ego is in the net (entered, not yet removed at its route's end)
        self._last_ego: dict = {}
        # bench env's record of the HVs each episode adds after its reset, to replay in the raw
        # pass: None (nothing recorded), or a list that gets one [(SUMO's time, route)] per episode
        # (a reset restores time 0, so the times hold for a replay after the same reset)
        self._arrival_log: list[list[tuple[float, str, str]]] | None = None  # (time, route, departure position)
        self._episode_log: list[tuple[float, str, str]] | None = None

    def set_ego_driver(self, driver: str) -> None:
        """Who drives the ego from the next reset on: the agent's actions or SUMO's own driver
        (the ``sumo`` reference; a demonstrator, learner.demo_policy=sumo)."""
        if driver not in EGO_DRIVERS:
            raise InputError(f"ego_driver: unknown driver {driver!r} (known: {', '.join(EGO_DRIVERS)})")
        self.ego_driver = driver

    # ------------------------------------------------------------------ set-up

    def _subscribe_to(self, scenario: Scenario) -> None:
        """The variables the observation reads of every vehicle, the ego's included, subscribed
        to at its departure: position, angle and speed, then what the observation asks for
        (routes for intentions, lanes for the conflict graph, accelerations). A step's own
        checks on the ego ask for its speed, edge and lane position directly (StepCalls)."""
        tc = self.tc
        variables = [tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED]
        self._turns: dict[str, int] | None = None  # route id -> turn code, when the observation shows intentions
        if scenario.graph.intentions:
            from cgrl_sumo.sim.network import route_turns

            codes, net = route_turns(scenario.net_file, scenario.junction), scenario.net
            self._turns = {f"r_{edge}_{exit}": code for (entry, exit), code in codes.items() for edge in net.chain(entry)}
            self._turns["ego_route"] = codes.get((scenario.ego.entry, scenario.ego.exit), -1)
            variables.append(tc.VAR_ROUTE_ID)
        self._lanes = scenario.graph.rule == "conflict"  # the conflict graph reads each vehicle's lane
        if self._lanes:
            variables.append(tc.VAR_LANE_ID)
        self._accel = scenario.graph.accelerations
        if self._accel:
            variables.append(tc.VAR_ACCELERATION)
        self._variables = tuple(variables)

    def _write_routes(self) -> None:
        traffic, ego = self.scenario.traffic, self.scenario.ego
        sumo_driver = " ".join(f'{k}="{v}"' for k, v in SUMO_DRIVER.items())
        top = ROAD_SPEED_CAP if traffic.road_speeds else traffic.desired_speed
        dev = 0 if traffic.draws_speeds else traffic.speed_dev  # the project draws each HV's speed (sumo_road_users)
        routes = "\n".join(f'    <route id="{route}" edges="{" ".join(edges)}"/>' for route, edges in self._routes.items())
        self._routes_file.write_text(
            f"""<routes>
    <vType id="hv" vClass="passenger" carFollowModel="IDM" accel="{traffic.accel}" decel="{traffic.decel}"
           emergencyDecel="{max(9.0, traffic.decel)}" tau="{traffic.tau}" minGap="{traffic.min_gap}"
           delta="{traffic.delta}" maxSpeed="{top}" speedFactor="1" speedDev="{dev}"
           length="{traffic.length}" width="{traffic.width}" jmIgnoreJunctionFoeProb="{0 if traffic.brake_in_junction else 1}"/>
    <vType id="ego" vClass="passenger" accel="{ego.max_accel}" decel="{ego.max_decel}" emergencyDecel="{ego.max_decel}"
           maxSpeed="{max(ego.target_speeds) + 1.0}" minGap="0" length="{ego.length}" width="{ego.width}"
           color="1,0,0"/>
    <vType id="ego_sumo" vClass="passenger" accel="{ego.max_accel}" decel="{ego.max_decel}" emergencyDecel="{ego.max_decel}"
           maxSpeed="{max(ego.target_speeds)}" minGap="0" length="{ego.length}" width="{ego.width}"
           color="0,0,1" {sumo_driver}/>
{self._users.vtypes() if self._users else ""}{routes}
    <route id="ego_route" edges="{" ".join(ego.origin_route + ego.destination_route)}"/>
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
        if self.scenario.mixed:
            options += MIXED_OPTIONS
        if self.gui:
            options += ["--start", "true", "--quit-on-end", "true", "--delay", "100"]
        return options

    def _load(self, seed: int) -> None:
        if not self._started:
            from cgrl_sumo.sim.network import sumo_binary

            binary = sumo_binary("sumo-gui" if self.gui else "sumo")
            try:
                # traci prints "Retrying in 1 seconds" while sumo-gui starts: keep stdout for results
                with contextlib.redirect_stdout(sys.stderr):
                    if self.traci:
                        self.sumo.start([binary] + self._options(seed), label=self._label)
                        self.sumo = self.sumo.getConnection(self._label)  # the same domains, on this env's socket
                        # an env nobody closed (SB3's evaluation env) still ends its sumo cleanly at exit
                        weakref.finalize(self, close_quietly, self.sumo)
                    else:
                        self.sumo.start([binary] + self._options(seed))
            except Exception as error:
                raise InputError(f"{self.scenario.net_file}: net: SUMO could not load it ({error})") from None
            self._started = True
            self._calls = StepCalls.of(self.sumo, self.traci)
            if self._timer is not None:
                self._calls = self._calls._replace(step=functools.partial(self._timer.call, "sumo", self._calls.step))
            if self.fast_reset:
                self.sumo.simulation.saveState(str(self._state_file))
        elif self.fast_reset:
            if self._timer is None:
                self.sumo.simulation.loadState(str(self._state_file))
            else:
                self._timer.call("restore", self.sumo.simulation.loadState, str(self._state_file))
        else:
            self.sumo.load(self._options(seed))

    # ------------------------------------------------------------------ episode

    def reset(self, seed: int) -> None:
        """Restarts the simulation: HVs at random places, warm-up, then the ego enters."""
        s, scenario = self.sumo, self.scenario
        self._episode_log = None
        self._load(seed)
        self._rng = np.random.default_rng(seed)
        self._hv_serial = 0
        self._time = 0.0
        self._crossing_time = math.nan
        self._ego_in = False
        if self._users is not None:
            self._users.reset(seed)
        self._place_initial_traffic()
        warmup_steps = int(round(scenario.env.warmup / scenario.env.step_length))
        for k in range(warmup_steps):
            # The last warm-up step adds no HV: one added now would not be pending yet,
            # and could be inserted at the ego's place together with the ego.
            self._sim_step(arrivals=k < warmup_steps - 1)

        # As highway-env: HVs too close to where the ego enters are taken away (and replaced
        # at an arm entry), so an episode does not start inside a collision.
        ego_x, ego_y = self._ego_entry_point()
        for vid, values in s.vehicle.getAllSubscriptionResults().items():
            x, y = values[self.tc.VAR_POSITION]
            if math.hypot(x - ego_x, y - ego_y) < scenario.ego.clearance:
                s.vehicle.unsubscribe(vid)  # a removed vehicle left subscribed makes the next step raise
                s.vehicle.remove(vid)
                if self._users is not None:
                    self._users.cyclists.discard(vid)
        for vid in s.simulation.getPendingVehicles():  # queued HVs could take its place
            s.vehicle.remove(vid)
            if self._users is not None:
                self._users.cyclists.discard(vid)
        ego = scenario.ego
        sumo_drives = self.ego_driver == "sumo"
        s.vehicle.add(
            EGO, "ego_route", typeID="ego_sumo" if sumo_drives else "ego", departLane="best",
            departPos=repr(ego.depart_pos), departSpeed=repr(ego.depart_speed),
        )
        # SUMO's own driver: the factor of the episode's seed replaces the one SUMO draws at the add
        # (its vType keeps SUMO's distribution, so the add itself accepts a departure speed above
        # the lane's limit, as SUMO then draws a factor high enough), before its insertion
        if sumo_drives:
            start = ego.origin_route[0]
            limit = max(s.lane.getMaxSpeed(f"{start}_{k}") for k in range(s.edge.getLaneNumber(start)))
            s.vehicle.setSpeedFactor(EGO, ego_speed_factor(seed, ego.depart_speed / limit))
        s.vehicle.setSpeedMode(EGO, SUMO_DRIVER_SPEED_MODE if sumo_drives else EGO_SPEED_MODE)
        s.vehicle.setLaneChangeMode(EGO, 0)
        self._sim_step(arrivals=False)  # no replacement may take the ego's place
        if not self._ego_in:
            raise InputError(
                f"{scenario.path}: <ego> depart_speed: SUMO refused to insert the ego at {ego.origin} "
                f"{ego.depart_pos} m with {ego.depart_speed} m/s (too close to the junction to stop?)"
            )
        self._time = 0.0
        if self._arrival_log is not None:
            self._episode_log = []
            self._arrival_log.append(self._episode_log)

    def _ego_entry_point(self) -> tuple[float, float]:
        ego = self.scenario.ego
        x, y = self.sumo.simulation.convert2D(ego.origin_route[0], ego.depart_pos, 0)
        return x, y

    def _place_initial_traffic(self) -> None:
        """The demand's initial HVs (:meth:`Demand.initial`); an HV on an exit edge just leaves."""
        for placement in self.demand.initial(self._rng):
            route = f"r_{placement.edge}_{placement.exit}" if placement.exit else f"x_{placement.edge}"
            self._add_hv(route, f"{placement.position:.2f}")

    def _add_hv(self, route: str, position: str = "base", depart: str = "now", typed: tuple = ()) -> None:
        """``typed``: (type id, desired speed) of an HV replayed from a record (else drawn)."""
        vid = f"hv{self._hv_serial}"
        self._hv_serial += 1
        end = self._route_ends.get(route)  # its exit's arm ends before the route's last edge does: it leaves there
        type_id, speed = typed or (("hv", None) if self._users is None else self._users.hv_type(vid))
        self.sumo.vehicle.add(vid, route, typeID=type_id, departLane="best", departPos=position, departSpeed="max", depart=depart,
                              **({"arrivalPos": end} if end else {}))
        if speed is not None:  # its desired speed, or with road speeds its factor on the lanes' limits
            (self.sumo.vehicle.setSpeedFactor if self.scenario.traffic.road_speeds else self.sumo.vehicle.setMaxSpeed)(vid, speed)
        if self._episode_log is not None:
            self._episode_log.append((self.sumo.simulation.getTime(), route, position) + ((type_id, speed) if self._users else ()))

    def _sim_step(self, arrivals: bool = True) -> None:
        calls = self._calls
        calls.step(0.0)
        departed = calls.departed()
        if departed:
            for vid in departed:
                self.sumo.vehicle.subscribe(vid, self._variables)
            self._ego_in = self._ego_in or EGO in departed
        users = self._users
        if users is None:
            if self._ego_in and EGO in calls.arrived():
                self._ego_in = False
        else:
            arrived = calls.arrived()
            self._ego_in = self._ego_in and EGO not in arrived
            simulation = self.sumo.simulation
            walking = users.walking  # the persons' two calls only where there are persons
            users.step(simulation.getDepartedPersonIDList() if walking else (), arrived,
                       simulation.getArrivedPersonIDList() if walking else (), self._arrival_routes, add=arrivals)
        if arrivals:
            # New HVs wait at their arm entry until it has room (SUMO's insertion queue);
            # queued ones count towards the cap (cyclists and persons have caps of their own).
            in_scene = calls.expected() - self._ego_in - (0 if users is None else users.others())
            for pair in self.demand.arrivals(self._rng, self._dt, in_scene):
                self._add_hv(*self._arrival_routes[pair])

    def advance(self, target_speed: float) -> StepFlags:
        """Runs one decision interval with the ego tracking ``target_speed``."""
        ego, dt, calls = self.scenario.ego, self._dt, self._calls
        set_speed, colliding, speed_of, road_of, sim_step = calls.set_speed, calls.colliding, calls.speed, calls.road, self._sim_step
        agent = self.ego_driver == "agent"
        destination, arrival_edge, arrival_pos = self._destination, self._arrival_edge, ego.arrival_pos
        crashed = arrived = False
        road = collided_with = ""
        for _ in range(self._substeps):
            if agent:
                set_speed(EGO, next_speed(speed_of(EGO), target_speed, dt, ego))
            sim_step()
            self._time += dt
            if not self._ego_in:  # SUMO removed it at the route's end
                arrived, road = True, ""
                break
            road = road_of(EGO)
            if road in destination and math.isnan(self._crossing_time):
                self._crossing_time = self._time
            if EGO in colliding():
                crashed = True
                collided_with = "car" if self._users is None else self._users.collided_with(self.sumo.simulation.getCollisions())
                break
            if road == arrival_edge and calls.lane_position(EGO) >= arrival_pos:
                arrived = True
                break
        speed = speed_of(EGO) if self._ego_in else 0.0
        return StepFlags(crashed, arrived, arrived or bool(road), float(speed), self._crossing_time, collided_with)

    def vehicles(self) -> Vehicles:
        """Every vehicle in the scene, ego first, centres in the common frame (origin at the
        junction's node, x east, y north)."""
        tc = self.tc
        position, angle, speed = tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED
        results = self.sumo.vehicle.getAllSubscriptionResults()
        ego_values = results.get(EGO) or self._last_ego
        ordered = [(EGO, ego_values)] + [(vid, v) for vid, v in results.items() if vid != EGO]
        users = self._users
        half_ego, half_hv = self.scenario.ego.length / 2, self.scenario.traffic.length / 2
        cx, cy = self._centre  # the common frame is centred on the junction
        cos, sin = math.cos, math.sin  # the C library's, which numpy's float64 cos and sin call too
        accel_of = tc.VAR_ACCELERATION if self._accel else None
        rows = []
        for vid, values in ordered:
            x, y = values[position]
            heading = sumo_angle_to_heading(values[angle])
            c, s, v = cos(heading), sin(heading), values[speed]
            half = (half_ego if vid == EGO else half_hv) if users is None else users.half_length(vid)
            # SUMO's position is the front bumper; the common frame uses centres.
            rows.append((x - cx - half * c, y - cy - half * s, v * c, v * s, heading, values.get(accel_of, 0.0)))
        if results.get(EGO):
            self._last_ego = results[EGO]
        turns = None
        if self._turns is not None:  # an HV placed on its exit drives route x_<edge>: no turn left
            turns = np.array([self._turns.get(values.get(tc.VAR_ROUTE_ID, ""), -1) for _, values in ordered], dtype=np.int8)
        lanes = tuple(values.get(tc.VAR_LANE_ID, "") for _, values in ordered) if self._lanes else None
        ids = tuple(vid for vid, _ in ordered)
        kinds = None
        if users is not None:  # the persons after the vehicles, and everyone's kind and size
            person_ids, person_rows = users.person_rows()
            ids, rows = ids + tuple(person_ids), rows + person_rows
            kinds = users.kinds(ids)
            if turns is not None:
                turns = np.concatenate([turns, np.full(len(person_ids), -1, dtype=np.int8)])
            if lanes is not None:
                lanes = lanes + ("",) * len(person_ids)
        x, y, vx, vy, heading, accel = np.array(rows).T  # (V,) each, one array's rows
        return Vehicles(ids, x, y, vx, vy, heading, turns, lanes, accel if self._accel else None,
                        *(kinds if kinds is not None else (None, None, None)))

    def relevant_ids(self, distance: float = RELEVANCE_DISTANCE) -> set[str]:
        """The HVs that constrain the ego now, as SUMO knows them (privileged: never part of
        the observation): its leader on its lane and route (``getLeader``) and the foes on
        links that conflict with its upcoming junction links (``getJunctionFoes``), both
        within ``distance`` metres."""
        if not self._ego_in:
            return set()
        v = self.sumo.vehicle
        relevant = set()
        leader = v.getLeader(EGO, distance)
        if leader and leader[0]:
            relevant.add(leader[0])
        for foe in v.getJunctionFoes(EGO, distance):
            relevant.add(foe[0] if isinstance(foe, tuple) else foe.foeId)
        if self._users is not None and self.scenario.pedestrians.enabled:
            relevant |= self._users.relevant_persons(distance)
        relevant.discard(EGO)
        return relevant

    def record_arrivals(self) -> None:
        self._arrival_log = []

    def recorded_arrivals(self) -> list[list[tuple[float, str, str]]]:
        log, self._arrival_log, self._episode_log = self._arrival_log or [], None, None
        return log

    @property
    def work_dir(self) -> Path:
        return self._dir

    def simulate_raw(self, steps: int, arrivals: list[tuple[float, str, str]] = ()) -> None:
        """Steps the simulation with nothing around it (the baseline of ``bench env``).
        ``arrivals`` (an episode of :meth:`recorded_arrivals`): the same HVs enter at the same times,
        handed to SUMO before the first step, so SUMO simulates the env's traffic with no
        Python between its steps."""
        for time, route, position, *typed in arrivals:
            if self._users is not None and route in self._users.RECORDED:  # a cyclist or a person of the mixed tasks
                self._users.replay(time, route, position, *typed)
            else:
                self._add_hv(route, position, depart=f"{time:.3f}", typed=tuple(typed))
        step = self._calls.step
        for _ in range(steps):
            step(0.0)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        if self._started:
            with contextlib.suppress(Exception):  # already closed (the user closed sumo-gui's window)
                self.sumo.close()
        self._remove_dir()
