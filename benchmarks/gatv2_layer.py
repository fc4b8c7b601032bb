"""One GATv2 layer (64 graphs of 15 rows, 64 wide, 4 heads): the fused kernel against the pure
PyTorch layer, outputs and gradients compared, then forward and forward + backward timed.

    python benchmarks/gatv2_layer.py
"""
import time

import torch

torch.set_num_threads(1)
from cgrl_sumo.learn.nn.fused import fused_kernel
from cgrl_sumo.learn.nn.layers import DenseGATv2Conv, attention_pairs

t0=time.perf_counter(); fused_kernel(); print("build/load s", time.perf_counter()-t0)
torch.manual_seed(0)
B,N,F=64,15,64
x = torch.randn(B,N,F, requires_grad=True)
a = (torch.rand(B,N,N) < 0.15).float(); a = ((a + a.transpose(1,2)) > 0).float(); a[:, range(N), range(N)] = 0
w = (a * torch.rand(B,N,N)).requires_grad_()
layer = DenseGATv2Conv(F, 16, heads=4)
res = {}
for fused in (False, True):
    layer.fused = fused; x.grad = None; w.grad = None; layer.zero_grad()
    out = layer(x, w, None, attention_pairs(w, True, 4)); out.backward(torch.ones_like(out) * 0.1 + out.detach())
    res[fused] = (out.detach(), x.grad.clone(), w.grad.clone(), layer.att.grad.clone())
print("rel diffs", [ (p - q).abs().max().item() / (q.abs().max().item() + 1e-9) for p, q in zip(res[True], res[False])])
def t(f, n=100):
    for _ in range(5): f()
    s=time.perf_counter()
    for _ in range(n): f()
    return (time.perf_counter()-s)/n*1e6
p = attention_pairs(a, False, 4)
for fused in (False, True):
    layer.fused = fused
    with torch.no_grad(): print("fused" if fused else "pure", "fwd us", t(lambda: layer(x, a, None, p)))
    print("fused" if fused else "pure", "fwd+bwd us", t(lambda: layer(x, a, None, p).sum().backward()))
