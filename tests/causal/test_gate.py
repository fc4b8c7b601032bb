"""The ``gate`` causal mask: a GSAT-style stochastic edge gate on the normalised Z_c."""

import numpy as np
import pytest
import torch

from cgrl_sumo.config import CausalConfig, ModelConfig
from cgrl_sumo.errors import ConfigError
from cgrl_sumo.learn.causal.objective import causal_objective
from cgrl_sumo.learn.causal.probe import star_task
from cgrl_sumo.learn.causal.vgae import CausalVGAE, bernoulli_kl
from cgrl_sumo.learn.qnetwork import QNetwork

pytestmark = pytest.mark.unit  # pure: no SUMO, no subprocess


def test_gates_start_at_the_prior_sample_in_training_and_are_deterministic_in_evaluation():
    torch.manual_seed(0)
    config = CausalConfig(mask="gate", gate_prior=0.7)
    vgae = CausalVGAE(7, config)
    f, a, _, _ = star_task(8, np.random.default_rng(0))
    mask = f[..., 0] > 0.5
    evaluation = vgae(f, a, mask, sample=False)
    assert torch.allclose(evaluation.edge_probability, 0.7 * a)  # the prior on every observed edge, 0 off them
    logits = vgae.gate(vgae(f, a, mask, sample=False).z_causal)  # the dense gate agrees on the edges
    assert torch.allclose(torch.sigmoid(logits)[a > 0], evaluation.edge_probability[a > 0])
    assert torch.allclose(evaluation.causal_adjacency, 0.7 * a)
    one, two = vgae(f, a, mask, sample=True), vgae(f, a, mask, sample=True)
    edges = a > 0
    assert not torch.equal(one.causal_adjacency, two.causal_adjacency)  # relaxed Bernoulli samples
    assert (one.causal_adjacency[~edges] == 0).all() and ((one.causal_adjacency[edges] > 0) & (one.causal_adjacency[edges] < 1)).all()
    assert torch.equal(vgae(f, a, mask, sample=False).causal_adjacency, evaluation.causal_adjacency)


def test_gate_regulariser_is_the_kl_to_the_prior():
    p = torch.tensor([0.7, 0.2, 0.99])
    kl = bernoulli_kl(p, 0.7)
    expected = p * torch.log(p / 0.7) + (1 - p) * torch.log((1 - p) / 0.3)
    assert kl[0].abs() < 1e-6 and torch.allclose(kl, expected) and (kl[1:] > 0.1).all()
    f, a, _, _ = star_task(8, np.random.default_rng(1))
    vgae = CausalVGAE(7, CausalConfig(mask="gate"))
    out = vgae(f, a, f[..., 0] > 0.5, sample=False)
    actions = torch.zeros(8, dtype=torch.long)
    weighted, terms = causal_objective(out, actions, CausalConfig(mask="gate", lambda_gate=5.0))
    plain, _ = causal_objective(out, actions, CausalConfig(mask="gate", lambda_gate=0.0))
    assert torch.allclose(weighted, plain, atol=1e-6)  # at the prior the KL is 0 whatever its weight
    assert terms["spread"] == pytest.approx(0.0, abs=1e-6)  # every gate at r: no spread yet


def test_td_loss_gradient_reaches_the_gate():
    torch.manual_seed(0)
    q = QNetwork(ModelConfig(causal=True), CausalConfig(mask="gate"))
    f, a, _, y = star_task(8, np.random.default_rng(2))
    optimiser = torch.optim.SGD(q.parameters(), lr=0.1)
    for _ in range(2):
        optimiser.zero_grad()
        (q(f, a)[:, 0] - y).pow(2).mean().backward()
        assert q.vgae.gate.out.weight.grad.abs().sum() > 0
        optimiser.step()
    # the gate's output layer starts at zero (every gate at r); from the second step the TD
    # gradient flows through it into the VGAE's mean head
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in q.vgae.gcn_mu.parameters())


def test_unknown_mask_is_a_config_error():
    with pytest.raises(ConfigError, match="mask"):
        CausalConfig(mask="top-k")
    with pytest.raises(ConfigError, match="gate_prior"):
        CausalConfig(mask="gate", gate_prior=1.0)
