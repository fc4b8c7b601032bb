"""The privileged masks: ``oracle`` (SUMO's relevant HVs as the ego's edges, at
training and evaluation: an upper bound) and ``supervised`` (the gate trained on SUMO's
labels, stored with each transition; nothing privileged at evaluation)."""

import numpy as np
import pytest
import torch

from cgrl_sumo.config import CausalConfig, ModelConfig
from cgrl_sumo.learn.causal.objective import causal_objective, supervised_loss
from cgrl_sumo.learn.causal.probe import star_task
from cgrl_sumo.learn.qnetwork import QNetwork


@pytest.mark.unit
def test_supervised_loss_reaches_the_gate_and_the_encoder_below_it_only():
    torch.manual_seed(0)
    q = QNetwork(ModelConfig(causal=True), CausalConfig(mask="supervised"))
    f, a, _, _ = star_task(8, np.random.default_rng(3))
    relevant = torch.zeros(8, 15)
    relevant[:, 1] = 1.0
    optimiser = torch.optim.SGD(q.parameters(), lr=0.1)
    for _ in range(2):  # the gate's output layer starts at zero: from the second step the BCE flows below it
        optimiser.zero_grad()
        loss = supervised_loss(q.forward_with_causal(f, a, sample=True).causal, relevant)
        assert loss.item() > 0
        loss.backward()
        optimiser.step()
    reached = {name for name, p in q.named_parameters() if p.grad is not None and p.grad.abs().sum() > 0}
    assert reached and all(name.startswith("vgae.") for name in reached)  # not the Q-network's encoder or head
    assert {"vgae.gate.out.bias", "vgae.gcn.weight", "vgae.gcn_mu.weight"} <= reached  # the gate and the encoder below it
    # in the objective it replaces the KL: its weight scales exactly its part
    q.zero_grad()
    out = q.forward_with_causal(f, a, sample=False).causal
    actions = torch.zeros(8, dtype=torch.long)
    full, terms = causal_objective(out, actions, CausalConfig(mask="supervised", lambda_supervised=2.0), relevant)
    none, _ = causal_objective(out, actions, CausalConfig(mask="supervised", lambda_supervised=0.0), relevant)
    assert (full - none).item() == pytest.approx(2.0 * terms["supervised"], rel=1e-5)
    with pytest.raises(ValueError, match="relevance labels"):
        causal_objective(out, actions, CausalConfig(mask="supervised"))


@pytest.mark.unit
def test_the_oracle_has_no_vgae_and_runs_on_the_given_adjacency():
    q = QNetwork(ModelConfig(causal=True), CausalConfig(mask="oracle"))
    assert q.vgae is None
    f, a, _, _ = star_task(4, np.random.default_rng(0))
    assert q.forward_with_causal(f, a).causal is None


def test_oracle_edges_are_the_relevance_labels_and_the_rest_is_the_box():
    from cgrl_sumo.mdp.env import make_env

    oracle = make_env(backend="sumo", scenario="left", oracle_edges=True)
    try:
        checked = 0
        for seed in (1, 2, 3):
            obs, info = oracle.reset(seed=seed)
            done = False
            while not done:
                assert np.array_equal(obs["adjacency"][0], info["relevant"].astype(np.float32))
                assert np.array_equal(obs["adjacency"][:, 0], info["relevant"].astype(np.float32))
                vehicles = oracle.backend.vehicles()
                from cgrl_sumo.mdp.graph import build_graph

                box = build_graph(vehicles, oracle.scenario.graph, oracle.scenario.env, oracle._road).adjacency
                assert np.array_equal(obs["adjacency"][1:, 1:], box[1:, 1:])  # HV-HV edges as the graph rule gives them
                checked += int(info["relevant"].any())
                obs, _, terminated, truncated, info = oracle.step(2)
                done = terminated or truncated
        assert checked > 0  # some steps had relevant HVs
    finally:
        oracle.close()


def test_the_oracle_sees_the_same_graph_on_the_box_and_on_the_conflict_rule():
    """The oracle's ego row is SUMO's relevant set whatever the rule, and the conflict rule's
    HV-HV edges are the box's: the oracle on the conflict graph is the same observation, so
    the neighbours study trains it once (docs/studies/neighbours)."""
    from cgrl_sumo.mdp.env import make_env

    recorded = {}
    for rule in ("paper", "conflict"):
        env = make_env(backend="sumo", scenario="left", oracle_edges=True, graph__rule=rule)
        try:
            steps = []
            for seed in (4, 5):
                obs, info = env.reset(seed=seed)
                done, t = False, 0
                while not done:
                    steps.append((obs["features"].copy(), obs["adjacency"].copy()))
                    obs, _, terminated, truncated, info = env.step((1, 2, 0)[t % 3])
                    done, t = terminated or truncated, t + 1
            recorded[rule] = steps
        finally:
            env.close()
    assert len(recorded["paper"]) == len(recorded["conflict"]) > 10
    box_edges = 0
    for (f_box, a_box), (f_conflict, a_conflict) in zip(recorded["paper"], recorded["conflict"], strict=True):
        assert np.array_equal(f_box, f_conflict) and np.array_equal(a_box, a_conflict)
        box_edges += int(a_box[1:, 1:].sum())
    assert box_edges > 0  # some HV-HV edges were compared


def test_privileged_masks_refuse_highway(cli, tmp_path):
    for mask in ("oracle", "supervised"):
        done = cli("train", "--backend", "highway", "--episodes", "1", "--out", str(tmp_path), "--set", f"causal.mask={mask}")
        assert done.returncode == 2 and f"causal.mask={mask}" in done.stderr and "Traceback" not in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())


def test_supervised_run_stores_labels_and_evaluation_never_reads_them(tmp_path, monkeypatch):
    from cgrl_sumo.learn.evaluate import evaluate
    from cgrl_sumo.learn.runs import make_train_config
    from cgrl_sumo.learn.train import Trainer
    from cgrl_sumo.sim.backends.sumo import SumoBackend

    config = make_train_config("cgrl", {"scenario": "left", "episodes": 12, "out": str(tmp_path)},
                               {"learner.learning_starts": 8, "learner.batch_size": 8, "causal.mask": "supervised"})
    trainer = Trainer.create(config, progress=False)
    assert trainer.run_dir.name == "sumo__left__cgrl-supervised__s0"  # labelled wherever the run is named
    trainer.run()
    buffer = trainer.learner.buffer
    assert buffer.relevant[: buffer.size].any()  # labels stored with the transitions
    import pandas as pd

    log = pd.read_csv(trainer.run_dir / "episodes.csv")
    assert pd.to_numeric(log["supervised"], errors="coerce").notna().any()  # its BCE logged

    def no_labels(self, *args, **kwargs):
        raise AssertionError("evaluation asked SUMO for relevance labels")

    monkeypatch.setattr(SumoBackend, "relevant_ids", no_labels)
    report = evaluate(trainer.run_dir, episodes=3, progress=False)
    assert report["episodes"] == 3


def test_render_of_an_oracle_run_plays_and_draws_its_privileged_edges(cli, tmp_path):
    """render plays an oracle run on the observation it was trained and evaluated on (the
    ego's edges SUMO's relevant HVs, which the frames draw), and refuses highway in one line."""
    from cgrl_sumo.experiments.render import episode_source

    done = cli("train", "--episodes", "1", "--out", str(tmp_path), "--set", "causal.mask=oracle", "--no-progress")
    assert done.returncode == 0, done.stderr
    (run,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    assert "cgrl-oracle" in run.name
    assert episode_source(run).env_options == {"relevance": False, "oracle_edges": True}
    gif = tmp_path / "oracle.gif"
    assert cli("render", str(run), "--episode-seed", "3", "--out", str(gif)).returncode == 0 and gif.stat().st_size > 0
    bad = cli("render", str(run), "--backend", "highway", "--out", str(tmp_path / "bad.gif"))
    assert bad.returncode == 2 and "causal.mask=oracle" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "bad.gif").exists()
