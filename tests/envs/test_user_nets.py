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
                   junction_type="priority"):
    """A priority junction at ``centre`` with a north-south main road, as a new user builds it;
    with ``pedestrians``, netconvert guesses sidewalks and crossings as an OSM import has them
    (a sidewalk lane on every edge, walking areas and crossings at the junction)."""
    cx, cy = centre
    nodes = [f'<node id="C" x="{cx}" y="{cy}" type="{junction_type}"/>']
    edges = []
    for name in arms:
        dx, dy = ARMS[name]
        nodes.append(f'<node id="{name.upper()}" x="{cx + dx * (arm + 10)}" y="{cy + dy * (arm + 10)}"/>')
        priority = 2 if name in "ns" else 1
        for edge, start, end in ((f"{name}_in", name.upper(), "C"), (f"{name}_out", "C", name.upper())):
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

    t_tasks = {"left": ["e_in"], "straight": ["e_in", "w_in"], "right": ["w_in"]}  # the stem s is the main road here
    for case, kwargs, tasks in (("t", {"arms": ("s", "e", "w")}, t_tasks),
                                ("rbl", {"junction_type": "right_before_left"}, None),
                                ("walks", {"pedestrians": True, "lanes": 2}, None)):
        folder = tmp_path / case
        folder.mkdir()
        (junction,) = task_junctions(build_user_net(folder, **kwargs))
        assert all(not a.entry.startswith(":") for a in junction.arms) and len(junction.arms) == len(kwargs.get("arms", ARMS))
        if tasks is not None:  # from the T's minor cross road: no left from the west, no right from the east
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


def test_scenario_writes_each_task_of_a_junction_and_refuses_what_cannot_be_one(tmp_path, cli):
    from cgrl_sumo.sim.network import NETWORK_DIR

    out = tmp_path / "mine"
    done = cli("scenario", str(NETWORK_DIR / "intersection.net.xml"), "--junction", "C", "--out", str(out), check=True)
    assert done.stdout.count("wrote ") == 3 and "cgrl-sumo train --scenario" in done.stdout
    for task in ("left", "straight", "right"):  # on the bundled net, the bundled tasks' own values
        mine, bundled = load_scenario(out / f"C-{task}.xml"), load_scenario(task)
        assert (mine.task, mine.junction, mine.ego, mine.traffic, mine.reward, mine.graph, mine.env) == (
            bundled.task, bundled.junction, bundled.ego, bundled.traffic, bundled.reward, bundled.graph, bundled.env)
    again = cli("scenario", str(NETWORK_DIR / "intersection.net.xml"), "--junction", "C", "--out", str(out), "--task", "left")
    assert again.returncode == 2 and "exists already" in again.stderr and again.stderr.count("\n") == 1

    signals = tmp_path / "tls"
    signals.mkdir()
    city = wheel_city_net("DRT/osm.net.xml")
    for args, words in (
        ([str(NETWORK_DIR / "intersection.net.xml"), "--junction", "nowhere"], ["no junction 'nowhere'"]),
        ([str(build_user_net(signals, junction_type="traffic_light")), "--junction", "C"], ["traffic_light", "signalized"]),
        ([str(city), "--junction", "1560223254", "--task", "straight"], ["no straight movement", "left, right"]),
    ):
        bad = cli("scenario", *args, "--out", str(tmp_path / "bad"))
        assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and all(w in bad.stderr for w in words), bad.stderr
        assert not (tmp_path / "bad").exists()  # nothing written
