"""Ground truth of which HVs matter (SUMO's leader and junction foes) and the relevance report."""

import json

import numpy as np
import pytest
import torch

from cgrl_sumo.config import CausalConfig, ModelConfig
from cgrl_sumo.learn.qnetwork import QNetwork
from cgrl_sumo.mdp.policies import make_policy
from cgrl_sumo.mdp.rollout import episode_steps
from cgrl_sumo.stats import roc_auc


def test_roc_auc_against_hand_counts():
    labels = np.array([1, 0, 1, 0, 0], dtype=bool)
    assert roc_auc(np.array([0.9, 0.1, 0.8, 0.3, 0.2]), labels) == 1.0
    assert roc_auc(np.array([0.1, 0.9, 0.2, 0.8, 0.7]), labels) == 0.0
    # pairs (pos, neg): 0.5 beats 0.4, ties 0.5, loses to 0.6; 0.4 ties 0.4, loses twice: (1 + .5 + .5) / 6
    assert roc_auc(np.array([0.5, 0.4, 0.4, 0.5, 0.6]), labels) == pytest.approx(2 / 6)
    assert np.isnan(roc_auc(np.array([0.1, 0.2]), np.array([False, False])))


def test_relevant_rows_are_present_hvs_that_constrain_the_ego(make):
    env = make(scenario="left", relevance=True, traffic__main_rate=0.3, traffic__minor_rate=0.15)
    found = hvs = 0
    for seed in range(8):
        for step in episode_steps(env, make_policy("decelerate"), seed, None):
            relevant = step.obs_info["relevant"]
            present = step.obs["features"][:, 0] > 0.5
            assert relevant.shape == (15,) and not relevant[0] and not (relevant & ~present).any()
            found, hvs = found + int(relevant.sum()), hvs + int(present[1:].sum())
    assert 0.05 < found / hvs < 0.8  # it selects: some HVs constrain the ego, most do not
    env.close()
    plain = make(scenario="left")
    _, info = plain.reset(seed=0)
    assert "relevant" not in info  # opt-in: not computed on every training step
    plain.close()
    with_highway = make(backend="highway", scenario="left", relevance=True)
    _, info = with_highway.reset(seed=0)
    assert "relevant" not in info  # SUMO only: privileged ground truth


def test_td_loss_gradient_reaches_the_vgae_through_the_paper_causal_adjacency():
    # (the gate's own version: tests/causal/test_gate.py)
    torch.manual_seed(0)
    q = QNetwork(ModelConfig(causal=True), CausalConfig(mask="paper"))
    features = torch.zeros(4, 15, 7)
    features[:, :6, 0] = 1
    features[:, :6, 1:] = torch.randn(4, 6, 6) * 0.3
    adjacency = torch.zeros(4, 15, 15)
    adjacency[:, :6, :6] = 1 - torch.eye(6)
    td_loss = (q(features, adjacency)[:, 0] - 1.0).pow(2).mean()  # no causal objective at all
    td_loss.backward()
    # A_c is decoded from the posterior mean: the encoder and the mean head get the TD gradient,
    # the log-variance head only the ELBO's
    for layer in (q.vgae.gcn, q.vgae.gcn_mu):
        assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in layer.parameters())
    # (mu and log sigma^2 propagate as one stacked product, so the head's gradient is zero, not None)
    assert all(p.grad is None or not p.grad.any() for p in q.vgae.gcn_logvar.parameters())


@pytest.mark.slow
def test_inspect_relevance_cli(tmp_path, cli):
    out = tmp_path / "runs"
    cli("train", "--model", "cgrl", "--episodes", "2", "--scenario", "left", "--out", str(out), "--no-progress",
        "--set", "learner.learning_starts=4", "--set", "learner.batch_size=4", check=True)
    run_dir = out / "sumo__left__cgrl__s0"
    figure = tmp_path / "rel.png"
    done = cli("inspect", str(run_dir), "--relevance", "--episodes", "8", "--out", str(figure), "--json", check=True)
    report = json.loads(done.stdout)
    assert set(report["auc"]) == {"a_c", "attention", "inverse_distance"}
    assert report["relevant_rows"] > 0 and report["relevant_rows"] < report["hv_rows"]  # both classes: AUCs defined
    assert all(auc is not None and 0.0 <= auc <= 1.0 for auc in report["auc"].values()), report["auc"]
    assert report["hv_rows"] > 0 and 0 <= report["a_c_mean"] <= 1 and report["a_c_std"] >= 0
    ego = report["a_c_ego"]  # the ego's edges alone: fewer than all edges, both scores in [0, 1]
    assert 0 < ego["edges"] <= report["hv_rows"] and 0 <= ego["relevant_pct"] <= 100
    share = ego["relevant_pct"] / 100  # the labels' std is a Bernoulli's
    assert 0 <= ego["std"] <= 0.5 and ego["label_std"] == pytest.approx((share * (1 - share)) ** 0.5)
    # its relevant edges are the relevant rows the rule links to the ego, counted the other way
    assert ego["edges"] * share == pytest.approx(report["relevant_rows"] * report["relevant_adjacent_pct"] / 100)
    assert figure.stat().st_size > 5_000 and json.loads(figure.with_suffix(".json").read_text())["episodes"] == 8
