"""RLlib's DQN and PPO train on the project's graph networks (real RLlib, real libsumo), and
what they train is the network the project evaluates."""

import json

import numpy as np
import pytest
import torch

pytest.importorskip("ray.rllib")

from cgrl_sumo.errors import InputError  # noqa: E402
from cgrl_sumo.learn.qnetwork import QNetwork  # noqa: E402
from cgrl_sumo.learn.runs import make_train_config, scenario_of  # noqa: E402
from cgrl_sumo.mdp.graph import feature_names  # noqa: E402

TINY = {"learner.learning_starts": 16, "learner.batch_size": 16, "learner.target_update": 20, "learner.epsilon_decay_steps": 50}


@pytest.fixture(scope="module")
def ray_local():
    import ray

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def build(algorithm: str, model: str, **settings):
    from cgrl_sumo.learn.rllib import algorithm_config, for_algorithm

    config = make_train_config(model, {"scenario": "left", "seed": 3}, (TINY if algorithm == "dqn" else {}) | settings)
    scenario = scenario_of(config, {})
    algo = algorithm_config(algorithm, config, scenario, iteration_steps=40).build_algo()
    return algo, for_algorithm(config, algorithm), scenario


def observations(scenario, count: int = 6) -> list[dict]:
    """Observations of the task, from a few gap-rule steps (real SUMO)."""
    from cgrl_sumo.mdp.env import make_env
    from cgrl_sumo.mdp.policies import make_policy

    env = make_env(backend="sumo", scenario=scenario)
    gap, rng, found = make_policy("gap", env.scenario), np.random.default_rng(0), []
    try:
        obs, _ = env.reset(seed=11)
        while len(found) < count:
            found.append(obs)
            obs, _, terminated, truncated, _ = env.step(gap(obs, rng))
            if terminated or truncated:
                obs, _ = env.reset(seed=11 + len(found))
    finally:
        env.close()
    return found


def as_network(module, config, scenario) -> QNetwork:
    from cgrl_sumo.learn.rllib import q_state_dict

    q = QNetwork(config.model, config.causal, in_features=len(feature_names(scenario.graph)))
    q.load_state_dict(q_state_dict(module))
    return q.eval()


def batch_of(observations: list[dict]) -> dict:
    return {key: torch.as_tensor(np.stack([o[key] for o in observations])) for key in ("features", "adjacency")}


@pytest.mark.parametrize("model", ["gcn-gat-d3qn", "gcn-dqn"])
def test_rllib_dqn_trains_the_graph_network_and_its_q_values_are_the_project_network(ray_local, model):
    from ray.rllib.algorithms.dqn.default_dqn_rl_module import QF_PREDS
    from ray.rllib.core.columns import Columns

    from cgrl_sumo.learn.rllib import GraphTrunk

    algo, config, scenario = build("dqn", model)
    try:
        module = algo.get_module()
        assert isinstance(module.encoder, GraphTrunk) and module.uses_dueling == config.model.dueling
        before = {k: v.clone() for k, v in module.state_dict().items()}
        for _ in range(3):
            result = algo.train()
        module = algo.get_module()
        trained = result["learners"]["default_policy"]
        assert trained["num_module_steps_trained_lifetime"] > 0
        changed = [k for k, v in module.state_dict().items() if k.startswith("encoder.") and not torch.equal(v, before[k])]
        assert any("encoder.net.encoder." in k for k in changed) and any("encoder.net.head.fc" in k for k in changed), changed
        obs = observations(scenario)
        with torch.no_grad():
            q_rllib = module.compute_q_values({Columns.OBS: batch_of(obs)})[QF_PREDS]
        q = as_network(module, config, scenario)
        with torch.no_grad():
            mine = torch.cat([q(*[torch.as_tensor(o[k])[None] for k in ("features", "adjacency")], sample=False) for o in obs])
        torch.testing.assert_close(q_rllib, mine, rtol=1e-4, atol=1e-5)
        assert len({tuple(row) for row in np.round(mine.numpy(), 5)}) > 1  # the Q values depend on the graph
    finally:
        algo.stop()


@pytest.mark.slow
def test_rllib_dqn_trains_cgrl_with_its_causal_objective(ray_local):
    algo, config, scenario = build("dqn", "cgrl")
    try:
        vgae = {k: v.clone() for k, v in algo.get_module().state_dict().items() if ".vgae." in k}
        assert vgae
        for _ in range(3):
            result = algo.train()
        trained = result["learners"]["default_policy"]
        assert {"cgrl_vgae", "cgrl_sparsity"} <= set(trained), sorted(trained)
        after = algo.get_module().state_dict()
        assert any(not torch.equal(after[k], v) for k, v in vgae.items())
        q = as_network(algo.get_module(), config, scenario)  # the causal network loads as CGRL's QNetwork
        assert q.vgae is not None
    finally:
        algo.stop()


def test_rllib_ppo_trains_the_graph_network_and_its_greedy_policy_is_a_q_network(ray_local):
    from ray.rllib.core.columns import Columns

    from cgrl_sumo.learn.rllib import GraphActorCritic

    algo, config, scenario = build("ppo", "gcn-gat-d3qn")
    try:
        assert isinstance(algo.get_module().encoder, GraphActorCritic) and not config.model.dueling
        before = {k: v.clone() for k, v in algo.get_module().state_dict().items()}
        for _ in range(2):
            algo.train()
        module = algo.get_module()
        assert any(not torch.equal(v, before[k]) for k, v in module.state_dict().items() if k.startswith("encoder.trunk.net.encoder."))
        obs = observations(scenario)
        with torch.no_grad():
            logits = module.forward_inference({Columns.OBS: batch_of(obs)})[Columns.ACTION_DIST_INPUTS]
        q = as_network(module, config, scenario)
        assert [q.greedy_action(o) for o in obs] == logits.argmax(-1).tolist()
    finally:
        algo.stop()


def test_what_rllib_cannot_run_is_one_error_naming_it():
    from cgrl_sumo.learn.rllib import check_config

    for settings, field in (({"learner.demo_episodes": 5}, "learner.demo_episodes"),
                            ({"learner.target_collision_pct": 5.0}, "learner.target_collision_pct"),
                            ({"causal.mask": "supervised"}, "causal.mask=supervised")):
        with pytest.raises(InputError, match=field):
            check_config("dqn", make_train_config("cgrl", {}, settings))
    with pytest.raises(InputError, match="--algo sac"):
        check_config("sac", make_train_config("cgrl", {}))
    with pytest.raises(InputError, match="learner.n_step"):  # a DQN field PPO has no counterpart for
        check_config("ppo", make_train_config("cgrl", {}, {"learner.n_step": 5}))
    check_config("ppo", make_train_config("gcn-dqn", {}))  # a model preset's double flag is moot for PPO, not refused


@pytest.mark.slow
def test_cgrl_sumo_rllib_writes_a_run_folder_that_evaluate_reads_and_resumes_it(cli, tmp_path):
    out = tmp_path / "runs"
    args = ["rllib", "--model", "gcn-d3qn", "--seed", "1", "--out", str(out), "--no-progress",
            "--set", "learner.learning_starts=16", "--set", "learner.batch_size=16"]
    done = cli(*args, "--episodes", "10", check=True)
    run_dir = out / "sumo__left__gcn-d3qn__s1__rllib-dqn"
    assert f"run folder: {run_dir}" in done.stdout
    record = json.loads((run_dir / "rllib.json").read_text())
    assert record["algorithm"] == "dqn" and record["episodes"] >= 10 and (run_dir / "rllib").is_dir()
    again = cli(*args, "--episodes", "25", "--eval-episodes", "5", check=True)  # resumes the RLlib checkpoint, then evaluates
    resumed = json.loads((run_dir / "rllib.json").read_text())
    assert resumed["episodes"] >= 25 and resumed["iterations"] > record["iterations"]
    assert "gcn-d3qn on left (sumo), 5 episodes" in again.stdout and "C.R." in again.stdout
    report = json.loads((run_dir / "evaluation" / "sumo__seed0__n5.json").read_text())
    assert report["trained_episodes"] == resumed["episodes"]
    other = cli(*args, "--episodes", "25", "--set", "learner.lr=0.001")  # the same folder, another configuration
    assert other.returncode == 2 and "holds another configuration's run" in other.stderr and "Traceback" not in other.stderr
    bad = cli("rllib", "--out", str(out), "--set", "learner.demo_episodes=5")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "learner.demo_episodes" in bad.stderr


def test_a_bad_address_is_one_line(cli, tmp_path):
    done = cli("rllib", "--out", str(tmp_path), "--address", "127.0.0.1:9", "--episodes", "5")
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "no Ray head node" in done.stderr, done.stderr
    assert not any(tmp_path.iterdir())  # nothing written
