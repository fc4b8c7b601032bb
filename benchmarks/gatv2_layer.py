"""One GATv2 layer (64 graphs of 15 rows, 64 wide, 4 heads): the fused kernel against the pure
PyTorch layer, outputs and gradients compared on a weighted graph, then forward and
forward + backward timed on a binary one.

    python benchmarks/gatv2_layer.py
"""

from __future__ import annotations

import time

import torch

from cgrl_sumo.learn.nn.fused import fused_kernel
from cgrl_sumo.learn.nn.layers import DenseGATv2Conv, attention_pairs

B, N, F = 64, 15, 64


def timed_us(fn, repeats: int = 100, warmup: int = 5) -> float:
    """us per call of ``fn`` over ``repeats`` calls, after ``warmup`` untimed ones."""
    for _ in range(warmup):
        fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats * 1e6


def main() -> None:
    torch.set_num_threads(1)
    start = time.perf_counter()
    assert fused_kernel() is not None, "the fused kernel could not be built"
    print(f"kernel build or load: {time.perf_counter() - start:.2f} s")
    torch.manual_seed(0)
    x = torch.randn(B, N, F, requires_grad=True)
    upper = torch.triu(torch.rand(B, N, N) < 0.15, 1)
    binary = (upper | upper.transpose(1, 2)).float()
    weighted = (binary * torch.rand(B, N, N)).requires_grad_()
    layer = DenseGATv2Conv(F, 16, heads=4)
    results = {}
    for fused in (False, True):
        layer.fused = fused
        x.grad, weighted.grad = None, None
        layer.zero_grad()
        out = layer(x, weighted, None, attention_pairs(weighted, True))
        out.backward(0.1 + out.detach())
        results[fused] = (out.detach(), x.grad.clone(), weighted.grad.clone(), layer.att.grad.clone())
    differences = [((a - b).abs().max() / (b.abs().max() + 1e-9)).item() for a, b in zip(results[True], results[False])]
    print("largest relative differences (output, d/dx, d/dw, d/datt):", ", ".join(f"{d:.1e}" for d in differences))
    pairs = attention_pairs(binary, False)
    for fused in (False, True):
        layer.fused = fused
        with torch.no_grad():
            forward = timed_us(lambda: layer(x, binary, None, pairs))
        both = timed_us(lambda: layer(x, binary, None, pairs).sum().backward())
        print(f"{'fused' if fused else 'pure ':>5}: forward {forward:7.0f} us, forward + backward {both:7.0f} us")


if __name__ == "__main__":
    main()
