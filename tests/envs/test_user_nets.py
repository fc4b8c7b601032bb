"""A user's own net, built here with plain netconvert (its default options: turnarounds at
dead ends, the origin normalised away from the junction): shifted frames, two-lane arms,
50 m arms and a T-junction all load, observe in the junction's frame and run the ego's task."""

import subprocess

import numpy as np
import pytest

from cgrl_sumo.errors import InputError
from cgrl_sumo.mdp.policies import make_policy
from cgrl_sumo.mdp.rollout import run_episodes
from cgrl_sumo.sim.network import netconvert_binary
from cgrl_sumo.sim.scenario import SCENARIO_DIR, load_scenario

ARMS = {"n": (0, 1), "s": (0, -1), "e": (1, 0), "w": (-1, 0)}


def build_user_net(folder, arms=("n", "s", "e", "w"), arm=50.0, lanes=1, width=3.5, centre=(200.0, 100.0), pedestrians=False,
                   junction_type="priority", pieces=1, rotation=0.0):
    """A priority junction at ``centre`` with a north-south main road, as a new user builds it;
    with ``pedestrians``, netconvert guesses sidewalks and crossings as an OSM import has them
    (a sidewalk lane on every edge, walking areas and crossings at the junction). ``pieces`` > 1
    cuts every road into that many edges with ids as an OSM import has them (``s:in#0``
    farthest out to ``s:in#3`` at the junction, its other direction ``-s:in#0`` at the junction
    onwards); ``rotation`` [deg] turns the junction anticlockwise."""
    import math

    cx, cy = centre
    turn = math.radians(rotation)
    nodes = [f'<node id="C" x="{cx}" y="{cy}" type="{junction_type}"/>']
    edges = []
    for name in arms:
        dx, dy = ARMS[name]
        dx, dy = dx * math.cos(turn) - dy * math.sin(turn), dx * math.sin(turn) + dy * math.cos(turn)
        span = arm + 10
        points = ["C"] + [f"{name.upper()}{k}" if k < pieces else name.upper() for k in range(1, pieces + 1)]  # from the junction out
        for k, node in enumerate(points[1:], start=1):
            nodes.append(f'<node id="{node}" x="{cx + dx * span * k / pieces:.3f}" y="{cy + dy * span * k / pieces:.3f}"/>')
        priority = 2 if name in "ns" else 1
        for k in range(pieces):
            near, far = points[k], points[k + 1]
            inward, outward = (f"{name}_in", f"{name}_out") if pieces == 1 else (f"{name}:in#{pieces - 1 - k}", f"-{name}:in#{k}")
            for edge, start, end in ((inward, far, near), (outward, near, far)):
                edges.append(f'<edge id="{edge}" from="{start}" to="{end}" numLanes="{lanes}" speed="13.9" '
                             f'priority="{priority}" width="{width}"/>')
    (folder / "user.nod.xml").write_text("<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n")
    (folder / "user.edg.xml").write_text("<edges>\n" + "\n".join(edges) + "\n</edges>\n")
    walking = ["--sidewalks.guess", "true", "--sidewalks.guess.max-speed", "20", "--crossings.guess", "true"] if pedestrians else []
    subprocess.run([netconvert_binary(), "-n", "user.nod.xml", "-e", "user.edg.xml", "-o", "user.net.xml", *walking],
                   cwd=folder, check=True, capture_output=True)
    return folder / "user.net.xml"


def user_scenario(folder, net, origin="s_in", destination="w_out", extra=""):
    text = (SCENARIO_DIR / "left.xml").read_text()
    text = text.replace('<net file="../networks/intersection.net.xml"/>', f'<net file="{net.name}"{extra}/>')
    text = text.replace('origin="s_in" destination="w_out"', f'origin="{origin}" destination="{destination}"')
    path = folder / "mine.xml"
    path.write_text(text)
    return path


def _ego_position(obs, scenario):
    x_low, x_high = scenario.env.x_range
    y_low, y_high = scenario.env.y_range
    features = obs["features"][0]
    return x_low + (features[1] + 1) * (x_high - x_low) / 2, y_low + (features[2] + 1) * (y_high - y_low) / 2


@pytest.mark.parametrize("case", ["shifted", "two-lane", "t-junction", "sidewalks"])
def test_user_net_loads_observes_in_the_junction_frame_and_runs_the_task(tmp_path, make, case):
    kwargs = {"shifted": {}, "two-lane": {"lanes": 2}, "t-junction": {"arms": ("s", "e", "w")},
              "sidewalks": {"lanes": 2, "pedestrians": True}}[case]
    net = build_user_net(tmp_path, **kwargs)
    scenario = load_scenario(user_scenario(tmp_path, net))
    info = scenario.net
    assert info.junction == "C" and info.centre != (0.0, 0.0)  # netconvert moved the origin
    assert set(info.entries) == {f"{a}_in" for a in kwargs.get("arms", ARMS)}
    assert all(exit[0] != entry[0] for entry, exit in info.routes)  # turnarounds ignored
    assert set(info.main_entries) == ({"n_in", "s_in"} & set(info.entries))
    assert info.edge_lengths["s_in"] == pytest.approx(50.0, abs=3.0)

    env = make(scenario=scenario, hv_count=0)
    obs, _ = env.reset(seed=0)
    x, y = _ego_position(obs, scenario)
    lane_offset = 3.5 * kwargs.get("lanes", 1)
    lane_offset += 2.0 * kwargs.get("pedestrians", False)  # netconvert's 2 m sidewalk at the kerb
    assert 0.0 < x < lane_offset + 0.5  # right-hand traffic: east of the centre line, in the junction's frame
    assert -60.0 < y < -5.0  # on the south arm, about 45 m before the junction centre
    results = run_episodes(env, make_policy("accelerate"), [0, 1])
    assert all(r.arrived and not r.crashed for r in results)  # the ego's left turn on the user's net
    env.close()

    busy = make(scenario=scenario)  # with its demand, the gap reference runs too
    crossed = run_episodes(busy, make_policy("gap", scenario), [2, 3, 4])
    assert all(r.length >= 1 for r in crossed)


def test_junction_named_in_the_scenario_and_bad_names(tmp_path):
    net = build_user_net(tmp_path)
    scenario = load_scenario(user_scenario(tmp_path, net, extra=' junction="C"'))
    assert scenario.junction == "C"
    with pytest.raises(InputError, match=r"<net> junction: node 'Q'"):
        load_scenario(user_scenario(tmp_path, net, extra=' junction="Q"'))
    with pytest.raises(InputError, match="dead_end|connects no incoming edge"):
        load_scenario(user_scenario(tmp_path, net, extra=' junction="N"'))
    with pytest.raises(InputError, match="not reachable|not an arm"):
        load_scenario(user_scenario(tmp_path, net, destination="s_out"))  # a U-turn


def test_fifty_metre_arms_keep_the_frame_and_arrival(tmp_path, make):
    net = build_user_net(tmp_path, arm=50.0, centre=(1500.0, -800.0))  # far from the origin, like an OSM import
    scenario = load_scenario(user_scenario(tmp_path, net))
    env = make(scenario=scenario, hv_count=0)
    obs, _ = env.reset(seed=0)
    x, y = _ego_position(obs, scenario)
    assert abs(x) < 5 and -60 < y < 0 and np.all(np.abs(obs["features"]) <= 1)


def wheel_city_net(name: str):
    """A city net imported from OpenStreetMap that SUMO's wheel ships (read in place)."""
    from pathlib import Path

    sumo = pytest.importorskip("sumo")
    path = Path(sumo.__file__).parent / "tools" / "game" / name
    if not path.is_file():
        pytest.skip(f"the installed SUMO has no {name}")
    return path


def test_a_junction_of_an_osm_city_net_keeps_walking_areas_and_sidewalks_out_of_the_task(tmp_path, make):
    import re

    net = wheel_city_net("DRT/osm.net.xml")  # sidewalks, walking areas, crossings, '#' and '-' in edge ids
    text = (SCENARIO_DIR / "left.xml").read_text()
    text = text.replace('<net file="../networks/intersection.net.xml"/>', f'<net file="{net}" junction="1560223636"/>')
    text = text.replace('origin="s_in" destination="w_out"', 'origin="38159999#4" destination="142575704#12"')
    path = tmp_path / "osm-left.xml"
    path.write_text(re.sub(r' arm_rates="[^"]*"', "", text))
    scenario = load_scenario(path)
    assert set(scenario.net.entries) == {"-142575704#12", "-38159999#5", "142575704#11", "38159999#4"}
    assert not any(exit.startswith(":") for _, exit in scenario.net.routes)  # no walking area is an exit
    for driver, policy in (("agent", "constant"), ("agent", "gap"), ("sumo", "constant")):
        env = make(scenario=scenario, ego_driver=driver)
        results = run_episodes(env, make_policy(policy, scenario), [0, 1, 2])  # the demand's HVs route on car lanes only
        assert all(r.length >= 1 for r in results)
        env.close()


def test_junctions_lists_the_task_junctions_with_their_arms_and_movements(tmp_path, cli):
    import json

    from cgrl_sumo.sim.junctions import task_junctions
    from cgrl_sumo.sim.network import NETWORK_DIR

    (bundled,) = task_junctions(NETWORK_DIR / "intersection.net.xml")
    assert (bundled.id, bundled.type, bundled.minor) == ("C", "priority", ("n_in", "s_in"))
    arms = {a.entry: a for a in bundled.arms}
    assert arms["s_in"].movements == {"right": "e_out", "straight": "n_out", "left": "w_out"} and arms["s_in"].exit == "s_out"
    assert abs(arms["e_in"].bearing - 90) < 5 and abs(arms["s_in"].bearing - 180) < 5  # compass: east 90, south 180
    assert bundled.tasks() == {"left": ["n_in", "s_in"], "straight": ["n_in", "s_in"], "right": ["n_in", "s_in"]}

    # the stem s has the higher priority, and netconvert's main road runs from it round into w
    # (s->w and w->s hold link state M): e and w yield on their straight movements
    t_tasks = {"left": ["e_in"], "straight": ["e_in", "w_in"], "right": ["w_in"]}
    for case, kwargs, tasks in (("t", {"arms": ("s", "e", "w")}, t_tasks),
                                ("rbl", {"junction_type": "right_before_left"}, None),
                                ("walks", {"pedestrians": True, "lanes": 2}, None)):
        folder = tmp_path / case
        folder.mkdir()
        (junction,) = task_junctions(build_user_net(folder, **kwargs))
        assert all(not a.entry.startswith(":") for a in junction.arms) and len(junction.arms) == len(kwargs.get("arms", ARMS))
        if tasks is not None:  # from the T's minor arm
            assert junction.tasks() == tasks
        if case == "rbl":  # equal arms: every one is minor
            assert junction.type == "right_before_left" and set(junction.minor) == {f"{a}_in" for a in ARMS}
        if case == "walks":
            assert {a.lanes for a in junction.arms} == {2}  # the sidewalk is not a car lane
    signals = tmp_path / "tls"
    signals.mkdir()
    net = build_user_net(signals, junction_type="traffic_light")
    assert task_junctions(net) == []
    done = cli("junctions", str(net))
    assert done.returncode == 0 and "no junction that can be a task" in done.stdout
    listed = json.loads(cli("junctions", str(NETWORK_DIR / "intersection.net.xml"), "--json", check=True).stdout)
    assert listed["junctions"][0]["id"] == "C" and listed["junctions"][0]["tasks"]["left"] == ["n_in", "s_in"]
    missing = cli("junctions", str(tmp_path / "nowhere.net.xml"))
    assert missing.returncode == 2 and missing.stderr.count("\n") == 1 and "nowhere.net.xml" in missing.stderr


def test_junctions_of_an_osm_city_net():
    from cgrl_sumo.sim.junctions import task_junctions

    found = {j.id: j for j in task_junctions(wheel_city_net("DRT/osm.net.xml"))}
    junction = found["1560223636"]
    assert {a.entry for a in junction.arms} == {"-142575704#12", "-38159999#5", "142575704#11", "38159999#4"}
    assert junction.tasks()["left"] == ["-38159999#5", "38159999#4"]  # the two minor arms, priority 4 against 5
    assert dict(junction.arms[[a.entry for a in junction.arms].index("38159999#4")].movements)["left"] == "142575704#12"
    assert all(j.type in ("priority", "priority_stop", "right_before_left", "allway_stop") for j in found.values())
    # three arms of equal edge priority 5: netconvert's main road is the straight pair, the stem yields
    assert found["cluster_1311767417_1560223614"].minor == ("38507369#3",)


def test_scenario_writes_each_task_of_a_junction_and_refuses_what_cannot_be_one(tmp_path, cli):
    from cgrl_sumo.sim.network import NETWORK_DIR

    out = tmp_path / "mine"
    import dataclasses

    done = cli("scenario", str(NETWORK_DIR / "intersection.net.xml"), "--junction", "C", "--out", str(out), "--cars-only",
               check=True)
    assert done.stdout.count("wrote ") == 3 and "cgrl-sumo train --scenario" in done.stdout
    for task in ("left", "straight", "right"):  # on the bundled net, the bundled tasks' own values with the roads' speeds
        mine, bundled = load_scenario(out / f"C-{task}.xml"), load_scenario(task)
        roads = dataclasses.replace(bundled.traffic, road_speeds=True, brake_in_junction=True, speed_dev=0.1)
        assert (mine.task, mine.junction, mine.ego, mine.traffic, mine.reward, mine.graph, mine.env) == (
            bundled.task, bundled.junction, bundled.ego, roads, bundled.reward, bundled.graph, bundled.env)
        assert not mine.mixed
    again = cli("scenario", str(NETWORK_DIR / "intersection.net.xml"), "--junction", "C", "--out", str(out), "--task", "left",
                "--cars-only")
    assert again.returncode == 2 and "exists already" in again.stderr and again.stderr.count("\n") == 1

    signals = tmp_path / "tls"
    signals.mkdir()
    walkers = tmp_path / "walkers"  # a junction of footpaths only
    walkers.mkdir()
    (walkers / "w.nod.xml").write_text('<nodes><node id="C" x="0" y="0" type="priority"/><node id="N" x="0" y="50"/>'
                                       '<node id="S" x="0" y="-50"/><node id="E" x="50" y="0"/></nodes>')
    (walkers / "w.edg.xml").write_text("<edges>" + "".join(f'<edge id="{a}{d}" from="{x}" to="{y}" allow="pedestrian"/>'
                                                           for a in "NSE" for d, x, y in (("_in", a, "C"), ("_out", "C", a)))
                                       + "</edges>")
    subprocess.run([netconvert_binary(), "-n", "w.nod.xml", "-e", "w.edg.xml", "-o", "w.net.xml"], cwd=walkers, check=True,
                   capture_output=True)
    city = wheel_city_net("DRT/osm.net.xml")
    for args, words in (
        ([str(NETWORK_DIR / "intersection.net.xml"), "--junction", "nowhere"], ["no junction 'nowhere'"]),
        ([str(build_user_net(signals, junction_type="traffic_light")), "--junction", "C"], ["traffic_light", "signalized"]),
        ([str(city), "--junction", "1560223254", "--task", "straight"], ["no straight movement", "left, right"]),
        ([str(walkers / "w.net.xml"), "--junction", "C"], ["junction C", "no lane that allows passenger cars"]),
    ):
        bad = cli("scenario", *args, "--out", str(tmp_path / "bad"))
        assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and all(w in bad.stderr for w in words), bad.stderr
        assert not (tmp_path / "bad").exists()  # nothing written


def test_roads_cut_into_chains_of_short_edges_are_arms_of_several_edges(tmp_path, make, cli):
    """As an OSM import leaves a road: cut into 15 m edges (ids with '#', '-', ':'), rotated,
    with sidewalks and crossings. An arm is the chain up to the junction; HVs enter at its far
    end, the ego's origin and destination are routes of several edges, and the gap rule plans
    on the whole path."""
    from cgrl_sumo.mdp.graph import EgoPath
    from cgrl_sumo.sim.junctions import APPROACH
    from cgrl_sumo.sim.network import read_net

    net = build_user_net(tmp_path, arm=50.0, pieces=4, rotation=30.0, pedestrians=True)
    info = read_net(net.resolve(), "C")
    assert info.entries == ("e:in#3", "n:in#3", "s:in#3", "w:in#3") and len(info.routes) == 12
    assert info.chain("s:in#3") == ("s:in#0", "s:in#1", "s:in#2", "s:in#3")
    assert info.chain("-w:in#0") == ("-w:in#0", "-w:in#1", "-w:in#2", "-w:in#3")
    assert len(info.edge_lengths) == 32 and info.spans == {}  # 52.5 m arms, inside the default 100 m
    assert info.route("s:in#1", "-w:in#0") == ("s:in#1", "s:in#2", "s:in#3", "-w:in#0", "-w:in#1", "-w:in#2", "-w:in#3")

    cli("scenario", str(net), "--junction", "C", "--out", str(tmp_path / "tasks"), check=True)
    scenario = load_scenario(tmp_path / "tasks" / "C-left.xml")
    ego = scenario.ego
    assert len(ego.origin_route) > 1 and ego.entry == "w:in#3" and len(ego.destination_route) > 1 and ego.exit == "-n:in#0"
    path = EgoPath.of(scenario)
    assert path.stop_line - ego.depart_pos == pytest.approx(APPROACH, abs=0.05)  # it starts 25 m before the junction, two edges out
    assert np.all(path.lengths > 0)

    env = make(scenario=scenario)
    constant = run_episodes(env, make_policy("constant", scenario), list(range(40)))
    gap = run_episodes(env, make_policy("gap", scenario), list(range(40)))
    assert sum(r.arrived for r in constant) > 20 and all(np.isfinite(r.crossing_time) for r in constant if r.arrived)
    assert sum(r.crashed for r in gap) < sum(r.crashed for r in constant)  # it sees the traffic on its path
    env.reset(seed=1)
    roads = set()
    for _ in range(8):
        env.step(1)
        sumo = env.unwrapped.backend.sumo
        roads |= {sumo.vehicle.getRoadID(v) for v in sumo.vehicle.getIDList() if v != "ego"}
    normal = {road for road in roads if not road.startswith(":")}
    assert normal <= set(info.edge_lengths) and normal & {chain[0] for chain in info.chains.values() if chain[-1] in info.entries}
    env.close()  # libsumo runs one simulation per process
    sumo_driver = make(scenario=scenario, ego_driver="sumo")  # SUMO's own driver on the same routes
    assert all(r.length >= 1 for r in run_episodes(sumo_driver, make_policy("constant", scenario), [0, 1, 2]))
    sumo_driver.close()
    options = {"graph__rule": "conflict", "graph__intentions": True, "graph__approach": True, "graph__approach_prediction": "route"}
    observed = make(scenario=scenario.with_overrides(**options))  # the conflict rule and route predictions on the chains
    obs, _ = observed.reset(seed=3)
    linked = 0
    for _ in range(6):
        obs, _, terminated, truncated, _ = observed.step(0)
        linked += int(obs["adjacency"][0].sum() > 0)
        assert np.all(np.isfinite(obs["features"]))
        if terminated or truncated:
            break
    assert linked > 0  # the ego is linked to the foes on its conflict lanes


def test_arm_length_ends_the_arms_inside_their_far_edges(tmp_path, make):
    from cgrl_sumo.sim.network import read_net

    net = build_user_net(tmp_path, arm=50.0, pieces=4)
    info = read_net(net.resolve(), "C", 40.0)  # 7.5 + 15 + 15 m < 40 m: the fourth edge reaches 52.5
    assert info.chain("s:in#3") == ("s:in#0", "s:in#1", "s:in#2", "s:in#3")
    assert info.span("s:in#0") == pytest.approx((12.5, 15.0)) and info.span("-s:in#3") == pytest.approx((0.0, 2.5))
    path = user_scenario(tmp_path, net, "w:in#2 w:in#3", "-n:in#0 -n:in#1", ' junction="C" arm_length="40"')
    path.write_text(path.read_text().replace('arrival_pos="25.0"', 'arrival_pos="10"').replace('arm_rates="s_in=0"', 'arm_rates="w:in#3=0"'))
    scenario = load_scenario(path)
    assert scenario.net.spans == info.spans
    env = make(scenario=scenario)
    backend = env.unwrapped.backend
    sumo, seen = backend.sumo, set()

    def check() -> None:
        for v in sumo.vehicle.getIDList():
            road, position = sumo.vehicle.getRoadID(v), sumo.vehicle.getLanePosition(v)
            if road in info.spans:  # HVs enter 40 m before the junction and leave 40 m after it
                start, end = info.spans[road]
                assert start - 0.01 <= position <= end + 1.5, (road, position)
                seen.add("entry" if start > 0 else "exit")

    for seed in range(3):
        env.reset(seed=seed)
        for _ in range(10):
            env.step(1)
            check()
        for _ in range(200):  # 20 s more of the simulation alone: the HVs drive on to their exits' ends
            backend.simulate_raw(1)
            check()
    assert seen == {"entry", "exit"}  # HVs stood on both kinds of cut edge


def test_an_origin_or_destination_off_the_junction_names_the_route_to_give(tmp_path, cli):
    net = build_user_net(tmp_path, arm=50.0, pieces=4)
    for origin, destination, extra, words in (
        ("w:in#2", "-n:in#0", "", ["<ego> origin", "does not meet junction", "'w:in#2 w:in#3'"]),
        ("w:in#3", "-n:in#1", "", ["<ego> destination", "'-n:in#0 -n:in#1'"]),
        ("w:in#1 w:in#3", "-n:in#0", "", ["<ego> origin", "no car lane of 'w:in#1' leads to 'w:in#3'"]),
        ("w:in#3", "-n:in#0", ' arm_length="0"', ["<net> arm_length", "'0'"]),
    ):
        path = user_scenario(tmp_path, net, origin, destination, extra)
        with pytest.raises(InputError) as error:
            load_scenario(path)
        assert all(w in str(error.value) for w in words), str(error.value)
        done = cli("simulate", "--scenario", str(path), "--episodes", "1")
        assert done.returncode == 2 and done.stderr.count("\n") == 1 and str(path) in done.stderr


def test_a_cut_keeps_the_junction_s_right_of_way_and_its_references(tmp_path, cli):
    """``scenario --radius``: the arms up to the radius as a net of their own. netconvert's own
    cut rebuilds the junction's request table (on the wheel's 2019 OSM import, another right of
    way); this one keeps it link by link, and constant's and SUMO's driver's C.R. on the cut
    agree with the city's within their intervals."""
    import json

    from cgrl_sumo.sim.cut import link_table
    from cgrl_sumo.sim.network import read_net, sumolib_net

    city = build_user_net(tmp_path, arm=150.0, pieces=8, pedestrians=True)  # 160 m roads in 20 m edges
    out = tmp_path / "cut"
    done = cli("scenario", str(city), "--junction", "C", "--out", str(out), "--task", "left", "--radius", "50", check=True)
    cut = out / "C.net.xml"
    assert f"wrote {cut}" in done.stdout and len(list(out.iterdir())) == 2
    assert link_table(cut, "C") == link_table(city, "C") and len(link_table(city, "C")) == 16 * 16  # 4 arms x 4 links (turnarounds too)
    assert len(sumolib_net(cut).getEdges()) < len(sumolib_net(city).getEdges())
    assert read_net(cut.resolve(), "C", 50.0).chains == read_net(city.resolve(), "C", 50.0).chains
    on_cut = load_scenario(out / "C-left.xml")
    assert (on_cut.net_file, on_cut.arm_length) == (cut.resolve(), 50.0)
    text = (out / "C-left.xml").read_text().replace('file="C.net.xml"', f'file="{city.resolve()}"')
    (tmp_path / "city-left.xml").write_text(text)  # the same task on the whole net
    rates = {}
    for name, path in (("city", tmp_path / "city-left.xml"), ("cut", out / "C-left.xml")):
        for policy in ("constant", "sumo"):
            shown = cli("simulate", "--scenario", str(path), "--policy", policy, "--episodes", "150", "--heldout", "--json", check=True)
            report = json.loads(shown.stdout)
            rates[(name, policy)] = (report["collision_pct"], report["collision_pct_ci95"])
    for policy in ("constant", "sumo"):
        (a, ci_a), (b, ci_b) = rates[("city", policy)], rates[("cut", policy)]
        assert abs(a - b) <= max(ci_a, ci_b), rates

    bad = cli("scenario", str(city), "--junction", "C", "--out", str(tmp_path / "short"), "--radius", "10")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "--radius 10 m" in bad.stderr
    assert not (tmp_path / "short").exists()
    again = cli("scenario", str(city), "--junction", "C", "--out", str(out), "--task", "left", "--radius", "50")
    assert again.returncode == 2 and "exists already" in again.stderr and cut.stat().st_size > 0


def test_the_cut_of_an_osm_city_junction_keeps_its_links_where_netconvert_s_does_not(tmp_path):
    from cgrl_sumo.sim.cut import cut_net, link_table
    from cgrl_sumo.sim.network import netconvert_binary, read_net

    city = wheel_city_net("DRT/osm.net.xml")
    kept = cut_net(city, "38918537", 100.0, tmp_path / "ours.net.xml")
    assert kept["links"] == 256 and link_table(tmp_path / "ours.net.xml", "38918537") == link_table(city, "38918537")
    edges = set(read_net(city, "38918537", 100.0).edge_lengths)
    subprocess.run([netconvert_binary(), "-s", str(city), "--keep-edges.explicit", ",".join(sorted(edges)),
                    "-o", str(tmp_path / "netconvert.net.xml")], check=True, capture_output=True)
    assert link_table(tmp_path / "netconvert.net.xml", "38918537") != link_table(city, "38918537")
