"""The causal VGAE, the causal adjacency, and the CGRL objective on degenerate batches."""

import numpy as np
import pytest
import torch

from cgrl_sumo.config import CausalConfig
from cgrl_sumo.learn.causal.objective import causal_objective
from cgrl_sumo.learn.causal.vgae import CausalVGAE, vgae_loss
from cgrl_sumo.learn.learner import DQNLearner
from cgrl_sumo.learn.runs import make_train_config

N = 15


def graphs(B, seed=0, counts=None):
    """Graphs built like the env's: edges from positions (|dx| < 0.1, |dy| < 0.3 in the
    normalised units of 10 m and 30 m), vehicles within 40 m of the junction."""
    rng = np.random.default_rng(seed)
    features = np.zeros((B, N, 7), dtype=np.float32)
    adjacency = np.zeros((B, N, N), dtype=np.float32)
    for b in range(B):
        n = counts[b] if counts else int(rng.integers(2, N + 1))
        features[b, :n] = rng.uniform(-1, 1, (n, 7))
        features[b, :n, 1:3] *= 0.4
        features[b, :n, 0] = 1
        x, y = features[b, :n, 1], features[b, :n, 2]
        close = (np.abs(x[:, None] - x[None]) < 0.1) & (np.abs(y[:, None] - y[None]) < 0.3)
        np.fill_diagonal(close, False)
        adjacency[b, :n, :n] = close
    return torch.from_numpy(features), torch.from_numpy(adjacency)


def test_causal_adjacency_is_a_filter_of_observed_edges():
    torch.manual_seed(0)
    vgae = CausalVGAE(7, CausalConfig(mask="paper"))
    f, a = graphs(16)
    mask = f[..., 0] > 0.5
    out = vgae(f, a, mask)
    ac = out.causal_adjacency
    assert ((ac >= 0) & (ac <= 1)).all()
    assert (ac[a == 0] == 0).all()
    assert (ac[~mask] == 0).all() and (ac.transpose(1, 2)[~mask] == 0).all()
    assert (ac[a > 0] > 0).all()
    assert out.z_causal.shape[-1] == 8 and out.z_spurious.shape[-1] == 8
    assert not out.z_causal[~mask].any()
    again = vgae(f, a, mask)  # the sample varies, the causal adjacency (from the mean) does not
    assert torch.equal(again.causal_adjacency, ac) and not torch.equal(again.z_sample, out.z_sample)


def train_vgae(f, a, steps, lr, sample):
    """A fresh VGAE fitted to its ELBO alone; returns it and the loss history."""
    torch.manual_seed(0)
    vgae = CausalVGAE(7, CausalConfig(mask="paper"))
    mask = f[..., 0] > 0.5
    optimizer = torch.optim.Adam(vgae.parameters(), lr=lr)
    losses = []
    for _ in range(steps):
        loss = vgae_loss(vgae(f, a, mask, sample=sample))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    return vgae, losses


@pytest.mark.slow
def test_reconstruction_loss_falls_on_fixed_graphs():
    _, losses = train_vgae(*graphs(32, seed=1), steps=200, lr=1e-2, sample=False)
    assert losses[-1] < 0.7 * losses[0]


def _cgrl_gradients_finite(features, adjacency, actions, overrides):
    config = make_train_config("cgrl", {}, overrides)
    learner = DQNLearner(config.model, config.learner, config.causal, N, seed=0)
    q, causal = learner.q_online.forward_with_causal(features, adjacency)
    objective, terms = causal_objective(causal, actions, config.causal)
    loss = q.sum() + objective
    loss.backward()
    grads = [p.grad for p in learner.q_online.parameters() if p.grad is not None]
    assert np.isfinite(list(terms.values())).all() and torch.isfinite(loss)
    assert grads and all(torch.isfinite(g_).all() for g_ in grads)


@pytest.mark.parametrize("overrides", [{}, {"causal.mask": "paper", "causal.lambda_info": 1.0}], ids=["default", "paper"])
def test_gradients_finite_on_degenerate_batches(overrides):
    f, a = graphs(8, counts=[1] * 8)  # one vehicle, no edge
    _cgrl_gradients_finite(f, a, torch.zeros(8, dtype=torch.long), overrides)
    f, a = graphs(1)
    _cgrl_gradients_finite(f.repeat(8, 1, 1), a.repeat(8, 1, 1), torch.ones(8, dtype=torch.long), overrides)  # identical graphs
    f, a = graphs(2)
    _cgrl_gradients_finite(f, a, torch.tensor([2, 2]), overrides)  # B = 2, one action
    f, a = graphs(1)
    _cgrl_gradients_finite(f, a, torch.tensor([0]), overrides)  # B = 1


def test_information_terms_are_computed_only_when_weighted():
    f, a = graphs(8, seed=3)
    actions = torch.arange(8) % 3
    for lambda_info, logged in ((0.0, False), (1.0, True)):
        config = make_train_config("cgrl", {}, {"causal.lambda_info": lambda_info})
        learner = DQNLearner(config.model, config.learner, config.causal, N, seed=0)
        _, causal = learner.q_online.forward_with_causal(f, a)
        _, terms = causal_objective(causal, actions, config.causal)
        assert ("mi" in terms and "cmi" in terms) == logged and {"sparsity", "vgae", "spread"} <= set(terms)


@pytest.mark.slow
def test_cli_inspect_writes_png_and_rejects_non_causal_runs(tmp_path, cli):
    out = tmp_path / "runs"
    for model in ("cgrl", "gcn-dqn"):
        cli("train", "--model", model, "--episodes", "2", "--out", str(out), "--no-progress", "--set", "learner.learning_starts=1",
            "--set", "learner.batch_size=2", check=True)
    cli("inspect", str(out / "sumo__left__cgrl__s0"), "--episode-seed", "4", "--step", "1", check=True)
    png = out / "sumo__left__cgrl__s0" / "inspect_seed4_step1.png"
    from PIL import Image

    image = np.asarray(Image.open(png).convert("RGB")).astype(float)
    assert image.shape[1] > 1000 and image.shape[1] > 1.8 * image.shape[0]  # two panels side by side
    left, right = image[:, : image.shape[1] // 2], image[:, image.shape[1] // 2 :]
    red = lambda half: ((half[..., 0] > 180) & (half[..., 1] < 80) & (half[..., 2] < 80)).sum()  # the ego marker
    assert red(left) > 20 and red(right) > 20 and image.std() > 10
    done = cli("inspect", str(out / "sumo__left__gcn-dqn__s0"))
    assert done.returncode == 2 and "cgrl" in done.stderr and "Traceback" not in done.stderr


@pytest.mark.slow
def test_vgae_alone_learns_a_selective_causal_adjacency():
    """Trained on its ELBO only, the posterior does not collapse: A_c moves away from 0.5 A."""
    f, a = graphs(64, seed=2)
    vgae, _ = train_vgae(f, a, steps=300, lr=3e-3, sample=True)
    ac = vgae(f, a, f[..., 0] > 0.5, sample=False).causal_adjacency[a > 0]
    assert ac.std() > 0.05 and abs(ac.mean() - 0.5) > 0.05
