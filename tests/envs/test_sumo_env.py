"""The SUMO env for real: gymnasium's checker, determinism, scripted behaviour."""

import textwrap
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cgrl_sumo
from cgrl_sumo.mdp.policies import make_policy
from cgrl_sumo.mdp.rollout import run_episodes, summarize
from cgrl_sumo.sim.backends.sumo_setup import ego_speed_factor
from cgrl_sumo.sim.network import build_net


def test_check_env_passes_with_warnings_as_errors(make):
    """gymnasium's checker reports most of its findings as warnings: each one fails here."""
    env = make(scenario="left", seed=0, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)  # its render check builds a second env from a registry spec
        assert env.render().shape == (480, 480, 3)


def test_registered_with_gymnasium():
    env = gymnasium.make(cgrl_sumo.ENV_ID, scenario="right")
    try:
        obs, info = env.reset(seed=3)
        assert obs["features"].shape == (15, 11) and env.action_space.n == 3  # the bundled tasks: 7 + map features + accel
        obs, reward, terminated, truncated, info = env.step(0)
        assert set(info["reward_terms"]) == {"collision", "high_speed", "on_road", "task"}
        for key in ("crashed", "arrived", "on_road", "speed"):
            assert key in info
    finally:
        env.close()


def _trajectory(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs["features"].copy(), obs["adjacency"].copy()]
    rewards = []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        out += [obs["features"].copy(), obs["adjacency"].copy()]
        rewards.append(r)
        if term or trunc:
            break
    return out, rewards


def test_same_seed_same_trajectory(make):
    env = make(scenario="left")
    actions = np.random.default_rng(0).integers(0, 3, 13)
    first, r1 = _trajectory(env, 11, actions)
    second, r2 = _trajectory(env, 11, actions)
    other, _ = _trajectory(env, 12, actions)
    assert r1 == r2 and len(first) == len(second)
    assert all(np.array_equal(a, b) for a, b in zip(first, second))
    assert not np.array_equal(first[0], other[0])


def _episodes(env, seeds):
    """Every observation, reward and flag of one random-action episode per seed."""
    episodes = {}
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        record, done = [obs["features"].copy(), obs["adjacency"].copy()], False
        actions = iter(np.random.default_rng(seed).integers(0, 3, 13))
        while not done:
            obs, reward, terminated, truncated, info = env.step(int(next(actions)))
            record += [obs["features"].copy(), obs["adjacency"].copy(), (reward, info["crashed"], info["arrived"])]
            done = terminated or truncated
        episodes[seed] = record
    return episodes


@pytest.mark.parametrize("scenario,demand", [("left", "flow"), ("straight", "flow"), ("right", "keep")])
def test_a_reset_from_the_saved_state_gives_the_episodes_of_a_reload(make, scenario, demand):
    """Resets restore the time-0 state instead of reloading SUMO; the episodes are bitwise
    those of a reload with each episode's seed, in any order (SUMO's own RNG, which a
    reload reseeds and a restore does not, decides nothing in them). Every episode starts on
    SUMO's clock at 0: a clock that ran on across episodes changes a few junction decisions
    in a thousand, so an episode would depend on the ones before it."""
    env = make(scenario=scenario, traffic__demand=demand)
    assert env.backend.fast_reset
    seeds = list(range(100, 120))
    restored = _episodes(env, seeds[::-1])
    assert env.backend._state_file.exists()
    env.reset(seed=5)
    start = env.scenario.env.warmup + env.scenario.env.step_length  # the warm-up, then the ego's entry step
    assert env.backend.sumo.simulation.getTime() == pytest.approx(start)
    env.backend.fast_reset = False  # simulation.load(seed) at every reset, as before
    reloaded = _episodes(env, seeds)
    for seed in seeds:
        a, b = restored[seed], reloaded[seed]
        assert len(a) == len(b), seed
        assert all(np.array_equal(x, y) for x, y in zip(a, b)), seed
    if demand == "flow":  # collisions and arrivals are among the compared episodes
        flags = [step[1:] for record in reloaded.values() for step in record[4::3]]
        assert any(crashed for crashed, _ in flags) and any(arrived for _, arrived in flags)


def test_sumo_s_own_driver_restores_with_the_episodes_of_a_reload(make):
    """SUMO's driver for the ego draws its speed factor from the episode's seed (not from
    SUMO's RNG, which only a reload seeds): resets from the saved state give a reload's
    episodes, in any order, and the factor differs between episodes."""
    env = make(scenario="left", ego_driver="sumo")
    assert env.backend.fast_reset
    seeds = list(range(100, 115))
    restored = _episodes(env, seeds[::-1])
    env.backend.fast_reset = False
    reloaded = _episodes(env, seeds)
    for seed in seeds:
        a, b = restored[seed], reloaded[seed]
        assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b)), seed
    factors = {ego_speed_factor(seed) for seed in seeds}
    assert len(factors) == len(seeds) and all(0.5 < f < 1.5 for f in factors)


def test_drawn_hv_speeds_reload_at_each_reset(make):
    """SUMO draws each HV's speed factor when speed_dev > 0, from its RNG, which only a
    reload seeds: those envs reload, and an episode does not depend on the ones before it."""
    env = make(scenario="left", traffic__speed_dev=0.1)
    assert not env.backend.fast_reset
    alone, after_others = _episodes(env, [7, 2]), _episodes(env, [9, 8, 2, 3, 7])
    for seed in (7, 2):
        first, second = alone[seed], after_others[seed]
        assert len(first) == len(second) and all(np.array_equal(x, y) for x, y in zip(first, second)), seed


def test_fifteen_hvs_and_observation_contents(make):
    env = make(scenario="straight", traffic__demand="keep")
    present = []
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        present.append(obs["features"][:, 0].sum())
        ego = obs["features"][0]
        assert ego[0] == 1
        assert ego[5] == pytest.approx(0, abs=1e-3) and ego[6] == pytest.approx(1, abs=1e-3)  # driving north
        assert ego[2] < 0 and ego[4] > 0  # south arm, moving north
    # demand="keep" (the stress setting): 15 HVs whenever the short arms have room, most rows filled.
    assert np.mean(present) >= 9


def test_accelerate_on_left_collides_sometimes(make):
    env = make(scenario="left")
    summary = summarize(run_episodes(env, make_policy("accelerate"), list(range(30))))
    assert 0 < summary["collision_pct"] < 100
    assert summary["arrival_pct"] > 0


def test_empty_intersection_accelerate_always_arrives(make):
    for task in ("left", "straight", "right"):
        env = make(scenario=task, hv_count=0)
        results = run_episodes(env, make_policy("accelerate"), list(range(5)))
        env.close()
        assert all(r.arrived and not r.crashed for r in results)
        assert all(r.length < 13 for r in results)


def test_decelerate_stops_the_ego_without_crash(make):
    env = make(scenario="left", hv_count=0)
    obs, _ = env.reset(seed=0)
    for _ in range(13):
        obs, reward, terminated, truncated, info = env.step(2)
        if terminated or truncated:
            break
    assert truncated and not info["crashed"] and info["speed"] < 0.5 and reward == 0


def test_hvs_on_minor_arms_yield(make):
    """HVs approaching on the minor arms slow for the main road; main-road HVs do not."""
    env = make(scenario="left", traffic__main_rate=0.25, traffic__minor_rate=0.25, traffic__arm_rates="")
    backend = env.backend
    minor, main = [], []
    for seed in range(6):
        env.reset(seed=seed)
        for _ in range(13):
            _, _, terminated, truncated, _ = env.step(2)  # the ego stays out of the way
            v = backend.vehicles()
            speed = v.speed[1:]
            x, y = v.x[1:], v.y[1:]
            toward = (x * v.vx[1:] + y * v.vy[1:]) < 0  # moving towards the centre
            near = (np.hypot(x, y) > 8) & (np.hypot(x, y) < 20) & toward
            minor += list(speed[near & (np.abs(x) < 4)])
            main += list(speed[near & (np.abs(y) < 4)])
            if terminated or truncated:
                break
    assert len(minor) > 20 and len(main) > 20
    assert np.mean(minor) < 0.75 * np.mean(main)


def test_users_own_scenario_and_net(tmp_path, make):
    """Another netconvert intersection (45 m arms, own edge names) works without code changes."""
    (tmp_path / "t.nod.xml").write_text(textwrap.dedent("""\
        <nodes>
            <node id="J" x="0" y="0" type="priority"/>
            <node id="A" x="0" y="-55" type="dead_end"/> <node id="B" x="0" y="55" type="dead_end"/>
            <node id="P" x="55" y="0" type="dead_end"/>  <node id="Q" x="-55" y="0" type="dead_end"/>
        </nodes>"""))
    edges = "".join(
        f'<edge id="{a}{b}" from="{a}" to="{b}" numLanes="1" speed="12" priority="{p}"/>'
        for a, b, p in [("A", "J", 1), ("J", "A", 1), ("B", "J", 1), ("J", "B", 1),
                        ("P", "J", 3), ("J", "P", 3), ("Q", "J", 3), ("J", "Q", 3)]
    )
    (tmp_path / "t.edg.xml").write_text(f"<edges>{edges}</edges>")
    net = build_net(tmp_path / "t")
    scenario = tmp_path / "mine.xml"
    scenario.write_text(textwrap.dedent(f"""\
        <scenario task="mine">
            <net file="{net.name}"/>
            <env duration="15"/>
            <ego origin="AJ" destination="JP" depart_pos="10" depart_speed="4.5" arrival_pos="30"/>
            <traffic hv_count="8"/>
        </scenario>"""))
    env = make(scenario=str(scenario), seed=1)
    summary = summarize(run_episodes(env, make_policy("accelerate"), [1, 2, 3]))
    assert summary["episodes"] == 3 and summary["avg_length"] >= 1
    env.close()
    env = make(scenario=str(scenario), hv_count=0)
    result = run_episodes(env, make_policy("accelerate"), [0])[0]
    assert result.arrived and not result.crashed and result.mean_speed > 4.5


def test_traci_path_gives_the_libsumo_trajectory(make):
    """``--gui`` runs through TraCI; headless TraCI must reproduce libsumo exactly."""
    from cgrl_sumo.mdp.env import IntersectionEnv
    from cgrl_sumo.sim.backends.sumo import SumoBackend

    libsumo_env = make(scenario="left")
    actions = [1, 2, 0, 1, 1, 2, 0, 0, 1, 1, 1, 1, 1]
    expected = [_trajectory(libsumo_env, seed, actions) for seed in (5, 6)]  # the second from the saved state
    traci_env = IntersectionEnv(libsumo_env.scenario, backend=SumoBackend(libsumo_env.scenario, traci=True))
    try:
        got = [_trajectory(traci_env, seed, actions) for seed in (5, 6)]
    finally:
        traci_env.close()
    for (features, rewards), (traci_features, traci_rewards) in zip(expected, got):
        assert rewards == traci_rewards
        assert all(np.allclose(a, b, atol=1e-6) for a, b in zip(features, traci_features))


def test_a_second_env_in_one_process_runs_on_traci_with_the_same_episodes(make, caplog):
    """libsumo runs one simulation per process: the second and third envs of a process run on
    TraCI (said once, in the log), and every one plays the same episodes."""
    import logging

    from cgrl_sumo import log

    log.said.clear()
    first = make(scenario="left")
    with caplog.at_level(logging.WARNING, logger="cgrl_sumo"):
        second, third = make(scenario="left"), make(scenario="left")
    assert (first.backend.traci, second.backend.traci, third.backend.traci) == (False, True, True)
    assert sum("through TraCI" in record.getMessage() for record in caplog.records) == 1
    actions = [1, 2, 0, 1, 1, 2, 0, 0, 1, 1, 1, 1, 1]
    expected = _trajectory(first, 5, actions)
    for env in (third, second):  # interleaved: each env has its own connection
        features, rewards = _trajectory(env, 5, actions)
        assert rewards == expected[1]
        assert all(np.allclose(a, b, atol=1e-6) for a, b in zip(features, expected[0]))


@pytest.mark.parametrize("backend", ["sumo", "highway"])
def test_check_env_on_a_registered_env_with_warnings_as_errors(backend):
    """gymnasium's checker on a gym.make env, render modes included: it builds further envs
    from the spec, which on SUMO run on TraCI beside the first."""
    env = gymnasium.make(cgrl_sumo.ENV_ID, scenario="left", backend=backend, render_mode="rgb_array")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped)
    finally:
        env.close()


def _features_trajectory(env, seed=3):
    obs, _ = env.reset(seed=seed)
    features = [obs["features"].copy()]
    for action in (0, 1, 2, 0, 0, 1, 0):
        obs, reward, terminated, truncated, info = env.step(action)
        features.append(obs["features"].copy())
        if terminated or truncated:
            break
    return features


@pytest.mark.parametrize("backend,demand", [("sumo", "flow"), ("sumo", "keep"), ("highway", "flow")])
def test_reset_with_a_seed_ignores_what_the_env_did_before(make, backend, demand):
    """gymnasium's contract: reset(seed=s) gives the same episode after check_env as fresh."""
    import warnings

    env = make(backend=backend, scenario="left", traffic__demand=demand)
    fresh = _features_trajectory(env)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=True)
    env.reset(seed=11)
    env.step(1)  # leave it mid-episode
    again = _features_trajectory(env)
    assert len(again) == len(fresh) and all(np.array_equal(a, b) for a, b in zip(fresh, again))


def test_an_env_nobody_closed_leaves_no_temporary_folder(tmp_path):
    """Each SUMO backend writes its route file in a temporary folder; close() removes it, and
    so does the process's exit when a user (or a crashed script) never closed the env."""
    import subprocess
    import sys

    code = "import cgrl_sumo\nenv = cgrl_sumo.make_env(scenario='right')\nenv.reset(seed=1)\nprint(env.backend.work_dir)\n"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    folder = Path(done.stdout.strip().splitlines()[-1])
    assert folder.name.startswith("cgrl_sumo_") and not folder.exists()
    env = cgrl_sumo.make_env(scenario="right")
    try:
        folder = env.backend.work_dir
        assert (folder / "traffic.rou.xml").is_file()
    finally:
        env.close()
    assert not folder.exists()


def test_sumo_s_driver_departs_on_a_street_slower_than_half_its_departure_speed():
    """A factor above the distribution's bound is the one that lets the ego depart (a
    departure speed of 9 m/s on a 15 km/h street needs 2.16): drawn at once, not looked for
    forever; in reach of the distribution, a draw at or above what departing needs."""
    assert ego_speed_factor(3, least=9.0 / 4.17) == pytest.approx(9.0 / 4.17)
    assert all(0.9 <= ego_speed_factor(seed, least=0.9) <= 2.0 for seed in range(50))


@pytest.mark.parametrize("demand", ["flow", "keep"])
def test_the_observation_is_build_graphs_to_the_bit(make, demand):
    """The env builds its graph with the compiled builder where that covers the scenario's
    options (the bundled ones: ego frame, map features, accelerations); on real episodes it
    gives the numpy builder's bits."""
    from cgrl_sumo.mdp.graph import CompiledGraph, Road, build_graph

    env = make(traffic__demand=demand)
    road, policy, rng = Road.of(env.scenario), make_policy("random"), np.random.default_rng(0)
    from cgrl_sumo.mdp import graph as graph_module

    assert isinstance(env.graph_builder, CompiledGraph) == (graph_module._graph is not None)  # numpy's where the install has none
    present = 0
    for episode in range(12):
        obs, _ = env.reset(seed=episode)
        done = False
        while True:
            graph = build_graph(env.backend.vehicles(), env.scenario.graph, env.scenario.env, road)
            assert np.array_equal(obs["features"].view(np.uint32), graph.features.view(np.uint32))
            assert np.array_equal(obs["adjacency"], graph.adjacency)
            present += int(graph.rows.size)
            if done:
                break
            obs, _, terminated, truncated, _ = env.step(policy(obs, rng))
            done = terminated or truncated
    assert present > 100


def test_without_the_compiled_builder_the_numpy_one_runs_and_says_so_once():
    """An install that found no C compiler has no _graph module: the env builds the same
    observation with numpy, after one log line that says so. Two fresh processes, one of them
    as if the install had not built the module, play the same two episodes."""
    import subprocess
    import sys

    code = textwrap.dedent("""
        import hashlib, sys
        if sys.argv[1] == "missing":
            sys.modules["cgrl_sumo.mdp._graph"] = None  # as if the install had not built it
        import cgrl_sumo
        from cgrl_sumo.mdp import graph
        assert (graph._graph is None) == (sys.argv[1] == "missing")
        digest = hashlib.sha256()
        for _ in range(2):
            env = cgrl_sumo.make_env(seed=3)
            obs, _ = env.reset()
            for action in (1, 1, 0, 2, 1):
                obs, *_ = env.step(action)
                digest.update(obs["features"].tobytes() + obs["adjacency"].tobytes())
            env.close()
        print(digest.hexdigest())
    """)
    runs = {how: subprocess.run([sys.executable, "-c", code, how], capture_output=True, text=True, timeout=300)
            for how in ("missing", "built")}
    assert all(done.returncode == 0 for done in runs.values()), {how: done.stderr for how, done in runs.items()}
    assert runs["missing"].stderr.count("the observation's compiled builder is not installed") == 1
    assert "compiled builder" not in runs["built"].stderr
    assert runs["missing"].stdout.strip() == runs["built"].stdout.strip()  # the compiled builder's observations
