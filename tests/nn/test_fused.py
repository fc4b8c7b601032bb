"""The fused GATv2 kernel computes what the pure PyTorch layer computes: outputs and every
gradient (features, weights, attention vector, edge weights), on binary and weighted graphs
with absent rows; and the layer falls back to the pure path when the kernel is unavailable."""

from pathlib import Path

import pytest
import torch

from cgrl_sumo.learn.nn import fused
from cgrl_sumo.learn.nn.layers import DenseGATv2Conv, attention_pairs

pytestmark = pytest.mark.skipif(fused.fused_kernel() is None, reason="the fused kernel could not be built here")


def graphs(B=16, N=15, F=12, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(B, N, F, generator=g)
    present = torch.rand(B, N, generator=g) < 0.75
    present[:, 0] = True
    upper = torch.triu(torch.rand(B, N, N, generator=g) < 0.3, 1)
    a = (upper | upper.transpose(1, 2)).float() * present.unsqueeze(1) * present.unsqueeze(2)
    return x, a, present


def run(layer, x, adjacency, mask, weighted, use_fused):
    layer.fused = use_fused
    x = x.clone().requires_grad_()
    adjacency = adjacency.clone().requires_grad_(weighted)
    layer.zero_grad()
    out = layer(x, adjacency, mask, attention_pairs(adjacency, weighted))
    (out * torch.linspace(-1, 1, out.numel()).view_as(out)).sum().backward()
    grads = [x.grad, layer.att.grad, layer.lin_l.weight.grad, layer.lin_r.weight.grad, layer.lin_l.bias.grad, layer.lin_r.bias.grad]
    return out.detach(), grads + ([adjacency.grad] if weighted else [])


@pytest.mark.parametrize("weighted", [False, True])
@pytest.mark.parametrize("heads", [1, 4])
def test_fused_equals_pure(weighted, heads):
    torch.manual_seed(1)
    x, a, mask = graphs()
    adjacency = a * torch.rand_like(a) if weighted else a
    layer = DenseGATv2Conv(12, 16, heads=heads)
    for p in (layer.lin_l.bias, layer.lin_r.bias, layer.bias):
        torch.nn.init.normal_(p)
    out_pure, grads_pure = run(layer, x, adjacency, mask, weighted, use_fused=False)
    out_fused, grads_fused = run(layer, x, adjacency, mask, weighted, use_fused=True)
    torch.testing.assert_close(out_fused, out_pure, rtol=1e-5, atol=1e-5)
    for ours, theirs in zip(grads_fused, grads_pure):
        torch.testing.assert_close(ours, theirs, rtol=1e-4, atol=1e-4 * theirs.abs().max().item() + 1e-6)
    assert not out_fused[~mask].any()


def test_fused_gradcheck_small():
    """Finite differences on the kernel itself (float32, a tiny graph, loose tolerance)."""
    torch.manual_seed(2)
    _, a, _ = graphs(B=2, N=4, F=3)
    pairs = attention_pairs(a, False)
    both = torch.randn(8, 8, requires_grad=True)
    att = torch.randn(2, 2, requires_grad=True)
    fn = lambda b, t: fused.FusedGATv2.apply(b, t, pairs.rowptr, pairs.source, b.new_empty(0), 0.2)
    assert torch.autograd.gradcheck(fn, (both, att), eps=1e-2, atol=5e-2, rtol=5e-2)


def test_the_pure_path_when_the_kernel_is_missing(monkeypatch):
    x, a, mask = graphs()
    layer = DenseGATv2Conv(12, 8, heads=2)
    with_kernel = layer(x, a, mask)
    monkeypatch.setitem(fused._state, "module", None)
    assert not fused.fused_usable(x)
    torch.testing.assert_close(layer(x, a, mask), with_kernel, rtol=1e-5, atol=1e-5)
    assert fused.fused_usable(x.double()) is False  # float64 always takes the pure path


def test_a_builder_killed_mid_build_does_not_hang_the_next_process():
    """torch's build lock is a file its holder deletes; one left by a killed builder made
    every later process wait forever (seen on a sweep). The kernel now loads past it."""
    import fcntl
    import subprocess
    import sys

    from torch.utils.cpp_extension import get_default_build_root

    name = fused.kernel_name()
    baton = fused._baton(name)
    with (Path(get_default_build_root()) / f"{name}_source" / "build.flock").open("a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)  # no builder is between acquire and release now
        baton.touch()  # what a builder killed between acquire and release leaves
    try:
        done = subprocess.run([sys.executable, "-c", "from cgrl_sumo.learn.nn.fused import fused_kernel; "
                               "assert fused_kernel() is not None"], capture_output=True, text=True, timeout=300)
    finally:
        left = baton.exists()
        baton.unlink(missing_ok=True)
    assert done.returncode == 0, done.stderr
    assert not left


def test_the_build_runs_the_ninja_package_whatever_path_says(monkeypatch):
    """Two ninjas (the package's and the system's) hash build commands differently, so a
    build under each in turn rebuilt the kernel every time; the build now runs the package's."""
    import os
    import shutil

    import ninja

    monkeypatch.setenv("PATH", "/usr/bin:/bin")  # as a venv's python run without activating the venv
    with fused._our_ninja():
        assert Path(shutil.which("ninja")).parent == Path(ninja.BIN_DIR)
    assert os.environ["PATH"] == "/usr/bin:/bin"
