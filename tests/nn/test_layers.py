"""Dense layers against PyTorch Geometric's sparse ones, same weights, padded random graphs."""

import pytest
import torch
from torch_geometric.nn import GATv2Conv, GCN2Conv, GCNConv

from cgrl_sumo.learn.nn.layers import (
    DenseGATv2Conv,
    DenseGCN2Conv,
    DenseGCNConv,
    attention_pairs,
    masked_mean,
    normalized_adjacency,
)

pytestmark = pytest.mark.unit  # pure: no SUMO, no subprocess

B, N, F_ = 5, 7, 6


def random_graphs(dtype, weighted=False, seed=0):
    """Padded batch: graph b has n_b present nodes (1 to N), random symmetric edges."""
    g = torch.Generator().manual_seed(seed)
    counts = [1, 2, 4, 7, 5]
    x = torch.randn(B, N, F_, generator=g, dtype=dtype)
    mask = torch.zeros(B, N, dtype=torch.bool)
    adjacency = torch.zeros(B, N, N, dtype=dtype)
    for b, n in enumerate(counts):
        mask[b, :n] = True
        upper = torch.triu((torch.rand(n, n, generator=g) < 0.5).to(dtype), 1)
        if weighted:
            upper = upper * torch.rand(n, n, generator=g, dtype=dtype).clamp(min=0.05)
        adjacency[b, :n, :n] = upper + upper.T
    x = x * mask.unsqueeze(-1)
    return x, adjacency, mask, counts


def to_sparse(x, adjacency, mask):
    """Present nodes only, edges j -> i with their weights: what PyG sees."""
    index = torch.full(mask.shape, -1, dtype=torch.long)
    index[mask] = torch.arange(int(mask.sum()))
    b, i, j = adjacency.nonzero(as_tuple=True)
    edge_index = torch.stack([index[b, j], index[b, i]])
    return x[mask], edge_index, adjacency[b, i, j]


TOL = {torch.float64: 1e-5, torch.float32: 1e-4}


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("weighted", [False, True])
def test_gcn_matches_pyg(dtype, weighted):
    x, adjacency, mask, _ = random_graphs(dtype, weighted)
    dense = DenseGCNConv(F_, 4).to(dtype)
    torch.nn.init.normal_(dense.bias)
    pyg = GCNConv(F_, 4).to(dtype)
    pyg.lin.weight.data.copy_(dense.weight.data)
    pyg.bias.data.copy_(dense.bias.data)
    ours = dense(x, normalized_adjacency(adjacency), mask)[mask]
    xs, edge_index, weight = to_sparse(x, adjacency, mask)
    theirs = pyg(xs, edge_index, weight if weighted else None)
    assert (ours - theirs).abs().max() <= TOL[dtype]


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("weighted", [False, True])
def test_gcn2_matches_pyg(dtype, weighted):
    x, adjacency, mask, _ = random_graphs(dtype, weighted)
    x0 = torch.randn_like(x) * mask.unsqueeze(-1)
    for layer in (1, 2):
        dense = DenseGCN2Conv(F_, alpha=0.1, theta=0.5, layer=layer).to(dtype)
        pyg = GCN2Conv(F_, alpha=0.1, theta=0.5, layer=layer).to(dtype)
        pyg.weight1.data.copy_(dense.weight.data)
        ours = dense(x, x0, normalized_adjacency(adjacency), mask)[mask]
        xs, edge_index, weight = to_sparse(x, adjacency, mask)
        theirs = pyg(xs, x0[mask], edge_index, weight if weighted else None)
        assert (ours - theirs).abs().max() <= TOL[dtype]


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_gatv2_matches_pyg(dtype):
    x, adjacency, mask, _ = random_graphs(dtype)
    dense = DenseGATv2Conv(F_, 3, heads=2).to(dtype)
    for p in (dense.lin_l.bias, dense.lin_r.bias, dense.bias):
        torch.nn.init.normal_(p)
    pyg = GATv2Conv(F_, 3, heads=2).to(dtype)
    pyg.lin_l.weight.data.copy_(dense.lin_l.weight.data)
    pyg.lin_l.bias.data.copy_(dense.lin_l.bias.data)
    pyg.lin_r.weight.data.copy_(dense.lin_r.weight.data)
    pyg.lin_r.bias.data.copy_(dense.lin_r.bias.data)
    pyg.att.data.copy_(dense.att.data.unsqueeze(0))
    pyg.bias.data.copy_(dense.bias.data)
    ours = dense(x, adjacency, mask)[mask]
    xs, edge_index, _ = to_sparse(x, adjacency, mask)
    theirs = pyg(xs, edge_index)
    assert ours.shape == (int(mask.sum()), 6)
    assert (ours - theirs).abs().max() <= TOL[dtype]


def test_gatv2_weighted_edges_enter_as_attention_prior():
    """alpha_ij is proportional to w_ij exp(e_ij); an edge of weight 1 is an ordinary edge."""
    torch.manual_seed(0)
    layer = DenseGATv2Conv(2, 2, heads=1).double()
    x = torch.randn(1, 3, 2, dtype=torch.float64)
    mask = torch.ones(1, 3, dtype=torch.bool)
    w = torch.tensor([[[0, 0.25, 1.0], [0.25, 0, 0], [1.0, 0, 0]]], dtype=torch.float64, requires_grad=True)
    out = layer(x, w, mask)
    # by hand for node 0: neighbours {0 (self, w=1), 1 (w=0.25), 2 (w=1)}
    x_l, x_r = layer.lin_l(x[0]), layer.lin_r(x[0])
    e = torch.stack([(torch.nn.functional.leaky_relu(x_r[0] + x_l[j], 0.2) * layer.att[0]).sum() for j in range(3)])
    a = torch.tensor([1.0, 0.25, 1.0], dtype=torch.float64) * e.exp()
    a = a / a.sum()
    expected = (a.unsqueeze(-1) * x_l).sum(0) + layer.bias
    assert torch.allclose(out[0, 0], expected, atol=1e-10)
    out.sum().backward()
    assert torch.isfinite(w.grad).all() and w.grad[0, 0, 1] != 0
    # weight 1 everywhere equals the binary graph
    binary = (w.detach() > 0).double()
    assert torch.allclose(layer(x, binary, mask), layer(x, binary.clone(), mask, attention_pairs(binary)))
    # one set of pairs serves layers of any head count (the per-head slots are the layer's)
    two_heads = DenseGATv2Conv(2, 2, heads=2).double()
    assert torch.allclose(two_heads(x, binary, mask), two_heads(x, binary, mask, attention_pairs(binary)))


def test_padding_changes_nothing():
    """Growing N with absent rows, or filling absent rows with garbage, leaves present outputs."""
    x, adjacency, mask, _ = random_graphs(torch.float64)
    pad = 4
    x_big = torch.cat([x, torch.randn(B, pad, F_, dtype=torch.float64) * 0], 1)
    a_big = torch.nn.functional.pad(adjacency, (0, pad, 0, pad))
    m_big = torch.nn.functional.pad(mask, (0, pad))
    garbage = x + torch.randn_like(x) * (~mask).unsqueeze(-1)
    for layer in (DenseGCNConv(F_, 4), DenseGATv2Conv(F_, 2, heads=2)):
        layer = layer.double()
        norm = lambda a, layer=layer: normalized_adjacency(a) if isinstance(layer, DenseGCNConv) else a
        ref = layer(x, norm(adjacency), mask)
        assert torch.allclose(layer(x_big, norm(a_big), m_big)[:, :N], ref)
        assert torch.allclose(layer(garbage, norm(adjacency), mask), ref)
        assert not ref[~mask].any()


def test_masked_mean_ignores_absent_nodes():
    x = torch.tensor([[[1.0, 2.0], [3.0, 4.0], [100.0, 100.0]]])
    mask = torch.tensor([[True, True, False]])
    assert torch.equal(masked_mean(x, mask), torch.tensor([[2.0, 3.0]]))
    assert torch.equal(masked_mean(x, torch.zeros_like(mask)), torch.zeros(1, 2))


def test_normalized_adjacency_known_answer():
    # path 0-1 plus isolated 2: degrees with self-loops 2, 2, 1
    a = torch.tensor([[[0.0, 1, 0], [1, 0, 0], [0, 0, 0]]])
    expected = torch.tensor([[[0.5, 0.5, 0], [0.5, 0.5, 0], [0, 0, 1]]])
    assert torch.allclose(normalized_adjacency(a), expected)


def _same_networks(encoder: str, readout: str, dtype):
    """The dense Q-network and the PyG baseline with the same weights, and a padded batch."""
    from cgrl_sumo.config import ModelConfig
    from cgrl_sumo.experiments.pyg_baseline import PyGQNetwork
    from cgrl_sumo.learn.qnetwork import QNetwork

    torch.manual_seed(0)
    config = ModelConfig(encoder=encoder, readout=readout)
    dense, pyg = QNetwork(config).to(dtype).eval(), PyGQNetwork(config).to(dtype).eval()
    names = {}  # PyG's parameter name -> the dense network's
    state = {}
    for key, value in dense.state_dict().items():
        name = key.removeprefix("encoder.")
        if encoder == "gcn" and name.startswith("conv_") and name.endswith("weight"):
            name = name.replace("weight", "lin.weight")
        elif name.startswith("conv_") and name.endswith("weight"):
            name = name.replace("weight", "weight1")
        elif name.endswith(".att"):
            value = value.unsqueeze(0)  # PyG's att is (1, heads, C)
        state[name], names[name] = value, key
    pyg.load_state_dict(state)
    x, adjacency, mask, _ = random_graphs(dtype)
    features = torch.zeros(x.shape[0], x.shape[1], 7, dtype=dtype)
    features[..., 0] = mask.to(dtype)
    features[..., 1:] = torch.randn(*x.shape[:2], 6, dtype=dtype) * mask.unsqueeze(-1)
    features[:, 0, 0] = 1.0  # row 0, the ego, is always present
    adjacency = adjacency * features[..., 0].unsqueeze(-1) * features[..., 0].unsqueeze(-2)
    return dense, pyg, names, features, adjacency


@pytest.mark.parametrize("encoder", ["gcn", "gat", "gcn-gat"])
@pytest.mark.parametrize("readout", ["mean", "ego-mean"])
def test_pyg_baseline_is_the_same_network(encoder, readout):
    """bench learner's PyG baseline computes the dense Q-network's Q with the same weights,
    for every encoder and both readouts (so its timing compares like with like)."""
    dense, pyg, _, features, adjacency = _same_networks(encoder, readout, torch.float64)
    torch.testing.assert_close(pyg(features, adjacency), dense(features, adjacency), rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("encoder", ["gcn", "gat", "gcn-gat"])
def test_float32_gradients_match_pyg(encoder):
    """In float32, the path training takes (the fused kernel where it runs), Q and the gradient
    of every weight agree with PyTorch Geometric's layers to float32 rounding."""
    dense, pyg, names, features, adjacency = _same_networks(encoder, "mean", torch.float32)
    weights = torch.randn(features.shape[0], 3, generator=torch.Generator().manual_seed(1))
    q_dense, q_pyg = dense(features, adjacency), pyg(features, adjacency)
    torch.testing.assert_close(q_dense, q_pyg, rtol=1e-4, atol=1e-5)
    (q_dense * weights).sum().backward()
    (q_pyg * weights).sum().backward()
    grads = dict(dense.named_parameters())
    for name, parameter in pyg.named_parameters():
        expected = parameter.grad.reshape(grads[names[name]].shape)
        torch.testing.assert_close(grads[names[name]].grad, expected, rtol=1e-3, atol=1e-5, msg=lambda m, n=name: f"{n}: {m}")
