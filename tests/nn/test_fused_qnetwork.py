"""The fused Q-network (``fused.cpp``'s qnet_forward / qnet_backward) computes what the pure
PyTorch network computes: Q and the gradient of every parameter, for every encoder, both
readouts and both heads, on padded graphs; the gradient of a weighted adjacency (CGRL's A_c)
on its edges; with and without autograd; and with an edge that breaks the "absent rows have
no edges" convention, where it still computes the pure network's Q."""

import pytest
import torch

from cgrl_sumo.config import CausalConfig, ModelConfig
from cgrl_sumo.learn.nn import fused
from cgrl_sumo.learn.qnetwork import QNetwork

pytestmark = pytest.mark.skipif(fused.fused_kernel() is None, reason="the fused kernel could not be built here")

MODELS = [  # (encoder, dueling): the six baselines' networks and CGRL's
    ("gcn", False), ("gcn", True), ("gat", True), ("gcn-gat", True), ("gcn-gat", False)]


def graphs(B=12, N=9, seed=0):
    """Padded observations: the ego present, 0-7 other present rows, absent rows all zero and edgeless."""
    g = torch.Generator().manual_seed(seed)
    features = torch.randn(B, N, 7, generator=g)
    present = torch.rand(B, N, generator=g) < 0.6
    present[:, 0] = True
    present[-1, 1:] = False  # a graph of the ego alone
    features[..., 0] = present.float()
    features[~present] = 0.0
    upper = torch.triu(torch.rand(B, N, N, generator=g) < 0.4, 1)
    adjacency = (upper | upper.transpose(1, 2)).float() * present.unsqueeze(1) * present.unsqueeze(2)
    return features, adjacency


def q_and_grads(net, features, adjacency, use_fused, weights=None):
    """Q, every parameter's gradient and (for a weighted adjacency) the adjacency's, of a fixed loss."""
    net.fused = use_fused
    net.zero_grad()
    adjacency = adjacency.clone().requires_grad_(weights is not None)
    a = adjacency if weights is None else adjacency * weights  # weighted: A_c-like values in (0, 1] on the edges
    q = net(features, a, sample=False)
    (q * torch.tensor([1.0, -2.0, 0.5])).sum().backward()
    grads = [p.grad.clone() if p.grad is not None else torch.zeros_like(p) for p in net.parameters()]
    return q.detach(), grads, (adjacency.grad * (adjacency > 0) if weights is not None else None)


@pytest.mark.parametrize("encoder,dueling", MODELS)
@pytest.mark.parametrize("readout", ["mean", "ego-mean"])
def test_fused_network_equals_pure(encoder, dueling, readout):
    torch.manual_seed(3)
    net = QNetwork(ModelConfig(encoder=encoder, dueling=dueling, readout=readout))
    features, adjacency = graphs()
    q_pure, grads_pure, _ = q_and_grads(net, features, adjacency, use_fused=False)
    q_fused, grads_fused, _ = q_and_grads(net, features, adjacency, use_fused=True)
    torch.testing.assert_close(q_fused, q_pure, rtol=1e-5, atol=1e-5)
    for (name, _), ours, theirs in zip(net.named_parameters(), grads_fused, grads_pure):
        torch.testing.assert_close(ours, theirs, rtol=1e-4, atol=1e-5 * max(1.0, theirs.abs().max().item()), msg=name)
    with torch.no_grad():  # outside autograd: one kernel call, the same Q
        torch.testing.assert_close(net(features, adjacency, sample=False), q_pure, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("encoder", ["gcn", "gat", "gcn-gat"])
def test_fused_weighted_adjacency_gradient(encoder):
    """A weighted adjacency (as CGRL's A_c) enters the GCN normalisation and GATv2's log-weights;
    its gradient on the edges (where A_c's own gradient is read) is the pure network's."""
    torch.manual_seed(4)
    net = QNetwork(ModelConfig(encoder=encoder, dueling=True))
    net.vgae = None
    features, adjacency = graphs(seed=5)
    weights = torch.rand(adjacency.shape, generator=torch.Generator().manual_seed(6)) * 0.9 + 0.1
    # a network reads log-weights when it has a VGAE; this one is told to without one
    original = net.fused_config
    net.fused_config = lambda: original()[:-1] + [1.0]
    pure_encoder = net.encoder.forward
    net.encoder.forward = lambda f, a, m, weighted=True: pure_encoder(f, a, m, weighted=True)
    q_pure, grads_pure, adj_pure = q_and_grads(net, features, adjacency, use_fused=False, weights=weights)
    q_fused, grads_fused, adj_fused = q_and_grads(net, features, adjacency, use_fused=True, weights=weights)
    torch.testing.assert_close(q_fused, q_pure, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(adj_fused, adj_pure, rtol=1e-4, atol=1e-5 * max(1.0, adj_pure.abs().max().item()))
    for ours, theirs in zip(grads_fused, grads_pure):
        torch.testing.assert_close(ours, theirs, rtol=1e-4, atol=1e-5 * max(1.0, theirs.abs().max().item()))


def test_fused_cgrl_gradients_reach_the_vgae():
    """CGRL: the Q-network runs fused on A_c, and A_c's gradient reaches the VGAE's parameters as in the pure path."""
    torch.manual_seed(7)
    net = QNetwork(ModelConfig(causal=True), CausalConfig())
    torch.nn.init.normal_(net.vgae.gate.out.weight)  # it starts at 0, which blocks the gradient to the gate's hidden layer
    features, adjacency = graphs(seed=8)
    _, grads_pure, _ = q_and_grads(net, features, adjacency, use_fused=False)
    _, grads_fused, _ = q_and_grads(net, features, adjacency, use_fused=True)
    vgae = {id(p) for p in net.vgae.parameters()}
    checked = 0
    for p, ours, theirs in zip(net.parameters(), grads_fused, grads_pure):
        torch.testing.assert_close(ours, theirs, rtol=1e-4, atol=1e-5 * max(1.0, theirs.abs().max().item()))
        checked += id(p) in vgae and theirs.abs().sum().item() > 0
    assert checked >= 4  # the gate's and the VGAE's weights had a gradient from Q


def test_fused_edge_to_an_absent_row():
    """An absent row with an edge is computed (and read) as in the pure network, so Q stays exact
    even when the convention that absent rows are edgeless is broken."""
    torch.manual_seed(9)
    net = QNetwork(ModelConfig(encoder="gcn-gat", dueling=True))
    features, adjacency = graphs(seed=10)
    absent = (features[0, :, 0] == 0).nonzero()[0].item()
    features[0, absent, 1:] = 0.3  # an absent row with features
    adjacency[0, 0, absent] = adjacency[0, absent, 0] = 1.0
    q_pure, _, _ = q_and_grads(net, features, adjacency, use_fused=False)
    q_fused, _, _ = q_and_grads(net, features, adjacency, use_fused=True)
    torch.testing.assert_close(q_fused, q_pure, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("mask", ["gate", "supervised"])
def test_fused_cgrl_objective_equals_pure(mask):
    """CGRL's fused training forward (gated VGAE, objective, Q) gives what forward_with_causal and
    causal_objective give on the same draws: Q, the objective, its logged terms and every
    parameter's gradient; and the fused no-grad forward (the target's) the pure Q. The gate is
    moved off its prior first, so its hidden layer has a gradient. The supervised mask: its BCE
    to relevance labels (some of the ego's edges relevant, some not) in place of the gate's KL."""
    from cgrl_sumo.learn.causal.objective import causal_objective

    torch.manual_seed(11)
    config = CausalConfig(mask=mask, lambda_supervised=2.0)
    net = QNetwork(ModelConfig(causal=True), config)
    torch.nn.init.normal_(net.vgae.gate.out.weight, std=0.5)
    features, adjacency = graphs(B=16, N=8, seed=12)
    relevant = None
    if mask == "supervised":
        relevant = (torch.rand(16, 8, generator=torch.Generator().manual_seed(16)) < 0.5).to(torch.uint8)
        ego_edges = adjacency[:, 0] > 0
        assert 0 < (relevant.bool() & ego_edges).sum() < ego_edges.sum()
    results = []
    for use_fused in (False, True):
        net.fused = use_fused
        net.zero_grad()
        torch.manual_seed(13)  # the same draws
        if use_fused:
            q, objective, terms = net.forward_with_objective(features, adjacency, rows=11, relevant=relevant)
        else:
            q, causal = net.forward_with_causal(features, adjacency, sample=True, rows=11)
            objective, terms = causal_objective(causal, q.detach().argmax(1), config, relevant)
        (q * torch.tensor([1.0, -2.0, 0.5])).sum().add(3.0 * objective).backward()
        with torch.no_grad():
            target_q = net(features, adjacency, sample=False)
        results.append((q.detach(), objective.detach(), terms, [p.grad.clone() for p in net.parameters()], target_q))
    (q_p, obj_p, terms_p, grads_p, target_p), (q_f, obj_f, terms_f, grads_f, target_f) = results
    torch.testing.assert_close(q_f, q_p, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(obj_f, obj_p, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(target_f, target_p, rtol=1e-5, atol=1e-5)
    assert terms_f.keys() == terms_p.keys() == {"sparsity", "vgae", "spread"} | ({"supervised"} if relevant is not None else set())
    for key in terms_p:
        assert abs(terms_f[key] - terms_p[key]) <= 1e-5 * max(1.0, abs(terms_p[key])), key
    for (name, _), ours, theirs in zip(net.named_parameters(), grads_f, grads_p):
        torch.testing.assert_close(ours, theirs, rtol=1e-4, atol=1e-5 * max(1.0, theirs.abs().max().item()), msg=name)
    assert all(g.abs().sum() > 0 for g in grads_p)  # every parameter, the VGAE's and the gate's included, was checked on a gradient


@pytest.mark.parametrize("overrides", [{"mask": "paper", "lambda_info": 1.0}, {"lambda_info": 0.5},
                                       {"mask": "supervised", "lambda_info": 0.5}])
def test_fused_objective_only_for_its_configuration(overrides):
    """The paper's mask and lambda_info > 0 train on the pure path (forward_with_objective returns
    None); their no-grad forward (fused for both gate masks, pure for the paper's) gives the pure Q."""
    torch.manual_seed(14)
    net = QNetwork(ModelConfig(causal=True), CausalConfig(**overrides))
    if net.vgae.gate is not None:
        torch.nn.init.normal_(net.vgae.gate.out.weight, std=0.5)
    features, adjacency = graphs(B=6, N=6, seed=15)
    assert net.forward_with_objective(features, adjacency) is None
    with torch.no_grad():
        fused_q = net(features, adjacency, sample=False)
        net.fused = False
        torch.testing.assert_close(fused_q, net(features, adjacency, sample=False), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("causal", [False, True])
def test_fused_forward_without_backward_frees_its_outputs(causal):
    """A forward with autograd on and no backward (a probe, an inspection) frees its outputs
    when they are dropped, with the garbage collector off: no output is held by its own node."""
    import gc
    import weakref

    net = QNetwork(ModelConfig(causal=causal), CausalConfig() if causal else None)
    features, adjacency = graphs(B=4, N=5)
    gc.disable()
    try:
        if causal:
            q, objective, _ = net.forward_with_objective(features, adjacency)
            refs = [weakref.ref(q), weakref.ref(objective)]
            del q, objective
        else:
            q = net(features, adjacency, sample=False)
            assert q.grad_fn is not None  # the fused Function recorded a node
            refs = [weakref.ref(q)]
            del q
        assert all(ref() is None for ref in refs)
    finally:
        gc.enable()


@pytest.mark.parametrize("causal", [False, True])
def test_the_fused_inputs_follow_new_parameters(causal):
    """The fused ops' parameter lists are built once; a load_state_dict that assigns new
    Parameter objects (or a dtype round trip) must not leave the kernel reading the old ones."""
    torch.manual_seed(11)
    net = QNetwork(ModelConfig(encoder="gcn-gat", dueling=True, causal=causal), CausalConfig() if causal else None).eval()
    other = QNetwork(ModelConfig(encoder="gcn-gat", dueling=True, causal=causal), CausalConfig() if causal else None).eval()
    features, adjacency = graphs(seed=12)
    with torch.no_grad():
        net(features, adjacency)  # the lists built
        net.load_state_dict(other.state_dict(), assign=True)
        torch.testing.assert_close(net(features, adjacency), other(features, adjacency), rtol=0, atol=0)
        net.double().float()
        with torch.no_grad():
            for p in other.parameters():
                p.mul_(0.5)
        net.load_state_dict(other.state_dict())
        torch.testing.assert_close(net(features, adjacency), other(features, adjacency), rtol=0, atol=0)
