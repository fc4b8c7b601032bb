"""Pedestrians, cyclists and the vehicle mix on real SUMO: persons on the crossings of a net
netconvert builds here, hit by ``constant`` and waited for by ``gap`` and SUMO's driver;
every road user a node of the graph with its type and size; collisions named by type; the
mixed tasks' episodes a function of their seed; bad input in one line."""

import json
import shutil

import numpy as np
import pytest

from cgrl_sumo.config import KINDS
from cgrl_sumo.errors import InputError
from cgrl_sumo.mdp.graph import ROAD_USER_FEATURES, build_graph, feature_names, graph_builder
from cgrl_sumo.mdp.policies import ego_driver, make_policy
from cgrl_sumo.mdp.rollout import run_episodes, summarize
from cgrl_sumo.sim.network import NETWORK_DIR, build_net
from cgrl_sumo.sim.road_users import BICYCLE, PERSON_LENGTH, VEHICLE_TYPES
from cgrl_sumo.sim.scenario import SCENARIO_DIR, load_scenario


@pytest.fixture(scope="module")
def walk_net(tmp_path_factory):
    """The bundled junction with sidewalks and zebra crossings, built by netconvert here."""
    folder = tmp_path_factory.mktemp("walk")
    for ext in (".nod.xml", ".edg.xml", ".typ.xml", ".crossings.xml"):
        shutil.copy(NETWORK_DIR / f"intersection{ext}", folder / f"intersection{ext}")
    return build_net(folder / "intersection", mixed=True)


def _scenario(folder, net, pedestrians='rate="0.3" crossings="w_out"', cyclists="", mix="", hv_count=0):
    text = (SCENARIO_DIR / "left-mixed.xml").read_text()
    text = text.replace('<net file="../networks/intersection-mixed.net.xml"/>', f'<net file="{net}"/>')
    text = text.replace('hv_count="15"', f'hv_count="{hv_count}"')
    start = text.index("<pedestrians")
    text = text[:start] + f"<pedestrians {pedestrians}/>" + text[text.index("/>", start) + 2:]
    start = text.index("<cyclists")
    cyclists = cyclists or 'rate="0"'
    text = text[:start] + f"<cyclists {cyclists}/>" + text[text.index("/>", start) + 2:]
    start = text.index(' mix="')
    text = text[:start] + f' mix="{mix}"' + text[text.index('"', start + 6) + 1:]
    path = folder / "mine.xml"
    path.write_text(text)
    return load_scenario(path)


def _episodes(make, scenario, policy, seeds):
    env = make(scenario=scenario, ego_driver=ego_driver(policy))
    try:
        return run_episodes(env, make_policy(policy, scenario), seeds)
    finally:
        env.close()


def test_a_person_on_the_exit_crossing_is_hit_by_constant_and_waited_for_by_gap_and_sumo(tmp_path, make, walk_net):
    scenario = _scenario(tmp_path, walk_net)  # no HV, persons on the ego's exit crossing only
    assert scenario.mixed and scenario.pedestrians.crossings == ("w_out",)
    seeds = list(range(40))
    constant = _episodes(make, scenario, "constant", seeds)
    hit = [r.seed for r in constant if r.crashed]
    assert hit, "constant never hit a person on the exit crossing"
    assert {r.collided_with for r in constant if r.crashed} == {"pedestrian"}
    for policy in ("gap", "sumo"):
        results = _episodes(make, scenario, policy, hit)
        assert not any(r.crashed for r in results), f"{policy} hit a person it should have waited for"
    # the C.R. by type sums to the C.R.
    summary = summarize(constant)
    assert summary["collision_pct_by_type"]["pedestrian"] == pytest.approx(summary["collision_pct"])
    assert set(summary["collision_pct_by_type"]) == set(KINDS)


def test_every_road_user_is_a_node_with_its_type_and_size(make):
    scenario = load_scenario("left-mixed")
    names = feature_names(scenario.graph)
    assert names[-len(ROAD_USER_FEATURES):] == ROAD_USER_FEATURES and scenario.graph.rows > 15
    env = make(scenario="left-mixed")
    builder = graph_builder(scenario.graph, scenario.env, env._road)
    column = names.index("type_car")
    seen = set()
    for seed in range(6):
        env.reset(seed=seed)
        for _ in range(4):
            obs, _, terminated, truncated, _ = env.step(0)
            vehicles = env.backend.vehicles()
            graph = builder(vehicles)
            # the compiled builder and numpy's: the same bits, type columns included
            reference = build_graph(vehicles, scenario.graph, scenario.env, env._road)
            assert np.array_equal(graph.features, reference.features) and np.array_equal(graph.adjacency, reference.adjacency)
            kinds = vehicles.kinds[graph.rows]
            types = graph.features[: graph.rows.size, column : column + 4]
            assert np.array_equal(np.argmax(types, axis=1), kinds) and np.all(types.sum(axis=1) == 1)
            lengths = (graph.features[: graph.rows.size, column + 4] + 1) / 2 * scenario.graph.size_scale
            assert np.allclose(lengths, vehicles.length[graph.rows], atol=1e-5)
            for vid, kind, length in zip(vehicles.ids, vehicles.kinds, vehicles.length):
                seen.add(KINDS[kind])
                if vid.startswith("ped"):
                    assert KINDS[kind] == "pedestrian" and length == PERSON_LENGTH
                elif vid.startswith("bike"):
                    assert KINDS[kind] == "two_wheeler" and length == BICYCLE.length
                elif vid != "ego":
                    assert length in (scenario.traffic.length, *(v.length for v in VEHICLE_TYPES.values()))
            if terminated or truncated:
                break
    assert {"car", "pedestrian", "two_wheeler"} <= seen


def test_a_mixed_episode_is_a_function_of_its_seed(make):
    env = make(scenario="left-mixed")

    def trace(seed):
        obs, _ = env.reset(seed=seed)
        frames = [obs["features"].copy()]
        for _ in range(5):
            obs, _, terminated, truncated, info = env.step(0)
            frames.append(obs["features"].copy())
            if terminated or truncated:
                break
        return np.stack(frames), info["crashed"], info["collided_with"]

    first = trace(11)
    trace(12)  # another episode between: nothing of it may carry over
    again = trace(11)
    assert np.array_equal(first[0], again[0]) and first[1:] == again[1:]


def test_sumo_names_the_persons_that_constrain_the_ego(make):
    scenario = load_scenario("left-mixed")
    env = make(scenario="left-mixed", relevance=True, ego_driver="sumo")
    column = feature_names(scenario.graph).index("type_pedestrian")
    relevant_persons = 0
    for seed in range(8):
        obs, info = env.reset(seed=seed)
        for _ in range(13):
            obs, _, terminated, truncated, info = env.step(0)
            relevant_persons += int((info["relevant"] & (obs["features"][:, column] == 1)).sum())
            if terminated or truncated:
                break
    assert relevant_persons > 0


def test_bad_road_user_input_is_one_line(tmp_path, cli):
    cases = [
        (("--set", "pedestrians.rate=-1"), "rate"),
        (("--set", "traffic.mix=passenger=0.5 tank=0.5"), "unknown type 'tank'"),
        (("--set", "traffic.mix=passenger=0.5 truck=0.4"), "sum to 1"),
        (("--set", "cyclists.arm_rates=x_in=1"), "not an arm entry"),
    ]
    for extra, words in cases:
        done = cli("simulate", "--scenario", "left-mixed", "--episodes", "1", *extra)
        assert done.returncode == 2 and words in done.stderr and "Traceback" not in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
    done = cli("simulate", "--scenario", "left", "--episodes", "1", "--set", "pedestrians.rate=0.1")
    assert done.returncode == 2 and "has no pedestrian crossing" in done.stderr and "left.xml" in done.stderr
    done = cli("simulate", "--scenario", "left-mixed", "--backend", "highway", "--episodes", "1")
    assert done.returncode == 2 and "highway backend has no pedestrians" in done.stderr


def test_the_mix_s_types_reach_highway_env(make):
    env = make(backend="highway", scenario="left", traffic__mix=("passenger=0.5", "truck=0.5"), graph__road_users=True,
               traffic__hv_count=15)
    lengths = set()
    for seed in range(3):
        env.reset(seed=seed)
        env.step(0)
        vehicles = env.backend.vehicles()
        lengths |= set(vehicles.length[1:].round(2).tolist())
        assert set(KINDS[k] for k in vehicles.kinds[1:]) <= {"car", "heavy"}
    assert {5.0, 7.1} <= lengths


def test_simulate_reports_the_collision_rate_by_type(cli):
    done = cli("simulate", "--scenario", "right-mixed", "--policy", "constant", "--episodes", "30", "--json", check=True)
    summary = json.loads(done.stdout)
    by_type = summary["collision_pct_by_type"]
    assert set(by_type) == set(KINDS) and sum(by_type.values()) == pytest.approx(summary["collision_pct"])
    assert by_type["pedestrian"] > 0


def test_a_net_without_crossings_cannot_have_pedestrians():
    with pytest.raises(InputError, match="has no pedestrian crossing"):
        load_scenario("left").with_overrides(pedestrians__rate=0.1)


def test_scenario_writes_a_junction_s_road_users_and_its_roads_speeds(tmp_path, cli):
    # the bundled junction on a 20 km/h street, with sidewalks and crossings, built by netconvert here
    for ext in (".nod.xml", ".edg.xml", ".crossings.xml"):
        shutil.copy(NETWORK_DIR / f"intersection{ext}", tmp_path / f"slow{ext}")
    (tmp_path / "slow.typ.xml").write_text((NETWORK_DIR / "intersection.typ.xml").read_text().replace('speed="10.0"', 'speed="5.56"'))
    net = build_net(tmp_path / "slow", mixed=True)
    listed = cli("junctions", str(net), check=True).stdout
    assert listed.count("| yes | shared") == 4  # a crossing over every arm, bicycles on the car lanes
    done = cli("scenario", str(net), "--junction", "C", "--out", str(tmp_path / "tasks"), "--task", "left", check=True)
    assert "--radius 100" in done.stdout  # persons reload the net at every reset: the cut is the fast way
    mine = load_scenario(tmp_path / "tasks" / "C-left.xml")
    assert mine.pedestrians.enabled and mine.cyclists.enabled and mine.traffic.mix and mine.graph.road_users
    assert mine.traffic.road_speeds and mine.traffic.brake_in_junction
    assert mine.ego.target_speeds == (0.0, 2.5, 5.0) and mine.ego.depart_speed == 5.0 and mine.reward.speed_range == (3.89, 5.0)
    # the HVs drive the street's limit times their factor, the ego's ladder stays under it
    from cgrl_sumo.mdp.simulate import simulate_policy

    summary = simulate_policy(mine, "constant", 10)
    assert 4.0 < summary["avg_speed"] <= 5.0
    cars = cli("scenario", str(net), "--junction", "C", "--out", str(tmp_path / "cars"), "--task", "left", "--cars-only",
               check=True)
    assert "--radius" not in cars.stdout
    car = load_scenario(tmp_path / "cars" / "C-left.xml")
    assert not car.mixed and car.traffic.road_speeds and max(car.ego.target_speeds) == 5.0


def test_build_net_mixed_regenerates_the_bundled_mixed_net(walk_net):
    from cgrl_sumo.sim.network import sumolib_net

    ours, theirs = sumolib_net(NETWORK_DIR / "intersection-mixed.net.xml"), sumolib_net(walk_net)
    assert sorted(e.getID() for e in ours.getEdges(withInternal=True)) == sorted(e.getID() for e in theirs.getEdges(withInternal=True))
    for edge in ours.getEdges(withInternal=True):
        other = theirs.getEdge(edge.getID())
        assert [lane.getShape() for lane in other.getLanes()] == [lane.getShape() for lane in edge.getLanes()]


def test_frames_draw_each_road_user_by_its_kind(make):
    from cgrl_sumo.mdp.render import KIND_COLOURS

    env = make(scenario="left-mixed", render_mode="rgb_array")
    drawn = set()
    for seed in range(4):
        env.reset(seed=seed)
        env.step(0)
        frame, kinds = env.render(), set(env.backend.vehicles().kinds[1:].tolist())
        colours = {tuple(c) for c in frame.reshape(-1, 3)}
        for kind in kinds:
            assert KIND_COLOURS[kind] in colours, KINDS[kind]
        drawn |= kinds
    assert {0, 3} <= drawn  # cars and persons at least


def test_experiment_files_and_set_name_the_road_user_sections(tmp_path):
    from cgrl_sumo.config import SCENARIO_SECTIONS, experiment_pairs, read_experiment
    from cgrl_sumo.config.settings import split_settings

    path = tmp_path / "mixed.toml"
    path.write_text('[pedestrians]\nrate = 0.1\ncrossings = ["ego"]\n[cyclists]\nrate = 0.02\n'
                    '[traffic]\nmix = ["passenger=0.9", "truck=0.1"]\n')
    pairs = experiment_pairs(read_experiment(path, SCENARIO_SECTIONS))
    scenario_settings = split_settings(pairs)[1]
    scenario = load_scenario("left-mixed").with_overrides(**scenario_settings)
    assert scenario.pedestrians.rate == 0.1 and scenario.pedestrians.crossings == ("ego",)
    assert scenario.cyclists.rate == 0.02 and scenario.traffic.mix_shares == {"passenger": 0.9, "truck": 0.1}
    path.write_text("[pedestrians]\nspeeed = 1.0\n")
    with pytest.raises(InputError, match="speeed"):
        read_experiment(path, SCENARIO_SECTIONS)


def test_cyclists_ride_the_bike_lanes_where_the_net_has_them(tmp_path, make):
    import subprocess

    from cgrl_sumo.sim.network import netconvert_binary, sumolib_net

    for ext in (".nod.xml", ".edg.xml", ".typ.xml", ".crossings.xml"):
        shutil.copy(NETWORK_DIR / f"intersection{ext}", tmp_path / f"b{ext}")
    subprocess.run([netconvert_binary(), "-n", "b.nod.xml", "-e", "b.edg.xml", "-t", "b.typ.xml", "-x", "b.crossings.xml",
                    "--sidewalks.guess", "true", "--sidewalks.guess.min-speed", "0", "--bikelanes.guess", "true",
                    "--bikelanes.guess.min-speed", "0", "--no-turnarounds", "true", "--offset.disable-normalization", "true",
                    "-o", "b.net.xml"], cwd=tmp_path, check=True, capture_output=True)
    net = sumolib_net(tmp_path / "b.net.xml")
    bike_lanes = {lane.getID() for edge in net.getEdges() for lane in edge.getLanes()
                  if lane.allows("bicycle") and not lane.allows("passenger")}
    assert bike_lanes
    scenario = _scenario(tmp_path, "b.net.xml", pedestrians='rate="0"', cyclists='rate="0.2" arm_rates="s_in=0"')
    env = make(scenario=scenario)
    sumo, seen = env.backend.sumo, set()
    for seed in range(4):
        env.reset(seed=seed)
        for _ in range(6):
            env.step(1)
            seen |= {sumo.vehicle.getLaneID(v) for v in sumo.vehicle.getIDList() if v.startswith("bike")}
    on_edges = {lane for lane in seen if not lane.startswith(":")}
    assert on_edges and on_edges <= bike_lanes  # never on a car lane
