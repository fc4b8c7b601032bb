"""The fused kernels (``fused.cpp``, C++): the GATv2 attention of
:class:`~cgrl_sumo.learn.nn.layers.DenseGATv2Conv` (scores, softmax and aggregation in one
pass over each target's pairs), and the whole Q-network of
:class:`~cgrl_sumo.learn.qnetwork.QNetwork` (encoder, readout, head) as one op forward and
one backward (:class:`FusedQNetwork`), forward and backward written by hand.

At this size the network's cost is the number of ops, not arithmetic: a pure forward is
about 90 small ops (each microseconds, with autograd's bookkeeping) around a few matrix
products; the fused network is one op from Python, runs the graph-local work
(normalisation, propagation, ReLU + LayerNorm, masks, pooling) as plain loops on the rows
that matter (present ones; padding rows are skipped) and hands the weight products to
at::mm. It is built on first use with ``torch.utils.cpp_extension`` (gcc and ninja; about
25-70 s once per machine, cached under ``~/.cache/torch_extensions``) and used for float32
on the CPU; without a compiler, or with ``CGRL_SUMO_FUSED=0``, the layers run the pure
PyTorch path, which computes the same values (``tests/nn/test_fused.py``,
``tests/nn/test_fused_qnetwork.py``).
"""

from __future__ import annotations

import contextlib
import os
import warnings
from pathlib import Path

import torch
from torch import Tensor

SOURCE = Path(__file__).with_name("fused.cpp")
# -fno-trapping-math lets gcc vectorise the loops with a select (LeakyReLU's slope, the masks):
# with traps assumed it will not compute both sides of one, and ran them scalar with a branch
# taken at random (GATv2's attention 4-5x slower). -fno-math-errno: expf without errno. Both as
# PyTorch's own build; neither reorders arithmetic.
CFLAGS = ("-O3", "-march=native", "-fopenmp-simd", "-fno-trapping-math", "-fno-math-errno")
_state: dict = {}


def fused_kernel():
    """The compiled module, or None when it cannot be built (the reason warned once)."""
    if "module" not in _state:
        _state["module"] = None
        if os.environ.get("CGRL_SUMO_FUSED", "1") != "0":
            try:
                _state["module"] = _build()
            except Exception as error:  # no compiler, no ninja, a read-only cache: the pure path still works
                first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
                warnings.warn(f"fused GATv2 kernel not built ({first[:200]}); using the pure PyTorch layers", stacklevel=2)
    return _state["module"]


def _build():
    return build(SOURCE.read_bytes(), CFLAGS)


def build(code: bytes, flags: tuple[str, ...]):
    """Compiles (or loads the cached) kernel of source ``code`` with ``flags`` (this one's:
    ``SOURCE`` and ``CFLAGS``, or another revision's source to compare against). The source
    is copied to a folder named by :func:`kernel_name` first, so every checkout or install of
    the same source in one environment shares one build: built from each package's own path,
    ninja would rebuild whenever another copy had built last."""
    from torch.utils.cpp_extension import get_default_build_root, load

    name = kernel_name(code, flags)
    folder = Path(get_default_build_root()) / f"{name}_source"
    folder.mkdir(parents=True, exist_ok=True)
    source = folder / SOURCE.name
    if not source.is_file() or source.read_bytes() != code:
        tmp = folder / f"{SOURCE.name}.{os.getpid()}.tmp"
        tmp.write_bytes(code)
        os.replace(tmp, source)  # atomic: a concurrent builder reads a whole file
    with _build_lock(folder / "build.flock", _baton(name)), _our_ninja():
        return load(name=name, sources=[str(source)], extra_cflags=list(flags), verbose=False)


def kernel_name(code: bytes | None = None, flags: tuple[str, ...] = CFLAGS) -> str:
    """The extension's name: the hash of the source, its flags and the torch it is built against, so
    one build serves every copy of the source in one environment, and two environments
    (a venv and CI's, whose torch include paths make another build command) do not rebuild
    over each other's."""
    import hashlib

    code = SOURCE.read_bytes() if code is None else code
    flagged = " ".join(flags).encode()
    return f"cgrl_sumo_gatv2_{hashlib.sha256(code + flagged + torch.__file__.encode()).hexdigest()[:12]}"


@contextlib.contextmanager
def _our_ninja():
    """The ninja of the ``ninja`` package we depend on first on PATH while torch builds.
    torch runs whichever ``ninja`` PATH finds; a venv's python run without activating the
    venv finds the system's (1.11 here) and an activated one the package's (1.13), whose
    command hashes differ, so each alternation rebuilt the kernel (25-180 s) in the shared
    cache: seen between a sweep's workers and a pytest run of the same checkout."""
    try:
        import ninja

        bin_dir = str(ninja.BIN_DIR)
    except (ImportError, AttributeError):
        yield
        return
    old = os.environ.get("PATH", "")
    os.environ["PATH"] = bin_dir + os.pathsep + old
    try:
        yield
    finally:
        os.environ["PATH"] = old


def _baton(name: str) -> Path | None:
    """torch's lock file of the build (its build folder's ``lock``), if this torch says where."""
    try:
        from torch.utils.cpp_extension import _get_build_directory
    except ImportError:
        return None
    return Path(_get_build_directory(name, verbose=False)) / "lock"


@contextlib.contextmanager
def _build_lock(path: Path, baton: Path | None):
    """One builder at a time, by an flock that the kernel releases when its holder dies.
    torch's own lock (``baton``, a file created and deleted by its holder) outlives a builder
    killed mid-build (a sweep's worker killed by Ray, a SIGKILL), and every later process
    then waits on it forever; every builder of this name holds the flock first, so a baton
    found while holding it is such a leftover, and is removed."""
    try:
        import fcntl
    except ImportError:  # no flock (Windows): torch's lock alone
        yield
        return
    with path.open("a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            if baton is not None:
                baton.unlink(missing_ok=True)
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def fused_usable(x: Tensor) -> bool:
    return x.dtype == torch.float32 and x.device.type == "cpu" and fused_kernel() is not None


class FusedGATv2(torch.autograd.Function):
    """out_i = sum_{e in pairs of i} softmax_e(a . LeakyReLU(x_r[i] + x_l[j_e]) + log w_e) x_l[j_e], per head.

    Shapes: both (V, 2 H C) contiguous float32, each row W_l x | W_r x; att (H, C); rowptr
    (V + 1,) offsets of each target's pairs (sorted by target); source (E,); log_weight (E,)
    or an empty tensor -> (V, H, C)
    """

    @staticmethod
    def forward(ctx, both: Tensor, att: Tensor, rowptr: Tensor, source: Tensor, log_weight: Tensor, slope: float) -> Tensor:
        att = att.contiguous()
        out, alpha = fused_kernel().forward(both, att, rowptr, source, log_weight, slope)
        ctx.save_for_backward(both, att, rowptr, source, alpha)
        ctx.weighted, ctx.slope = log_weight.numel() > 0, slope
        return out

    @staticmethod
    def backward(ctx, grad_out: Tensor):
        both, att, rowptr, source, alpha = ctx.saved_tensors
        g_both, g_att, g_lw = fused_kernel().backward(grad_out.contiguous(), both, att, rowptr, source, alpha,
                                                      ctx.weighted, ctx.slope)
        return g_both, g_att, None, None, (g_lw if ctx.weighted else None), None


class FusedQNetwork(torch.autograd.Function):
    """The whole Q-network of :class:`~cgrl_sumo.learn.qnetwork.QNetwork` (encoder, readout,
    head) as one op forward and one backward (``fused.cpp``'s ``qnet_forward`` and
    ``qnet_backward``), with the gradient of every parameter and, when the adjacency needs
    one (CGRL's A_c), of the adjacency.

    Shapes: features (B, N, F) float32, adjacency (B, N, N) float32 -> Q (B, A)
    """

    @staticmethod
    def forward(ctx, config: list, features: Tensor, adjacency: Tensor, *params: Tensor) -> Tensor:
        q, *saved = fused_kernel().qnet_forward(config, features, adjacency, list(params), True)
        ctx.config, ctx.saved, ctx.params = config, saved, params  # not Q: an output held by its own node is a cycle
        return q

    @staticmethod
    def backward(ctx, grad_q: Tensor):
        adjacency_grad = ctx.needs_input_grad[2]
        *grads, g_adj = fused_kernel().qnet_backward(ctx.config, grad_q, ctx.saved, list(ctx.params), adjacency_grad)
        ctx.saved = None
        return (None, None, g_adj if adjacency_grad else None, *grads)


def fused_q(config: list, features: Tensor, adjacency: Tensor, params: list[Tensor]) -> Tensor:
    """Q of the fused network; outside autograd (no grad needed anywhere) one kernel call and no graph."""
    if torch.is_grad_enabled() and (adjacency.requires_grad or any(p.requires_grad for p in params)):
        return FusedQNetwork.apply(config, features, adjacency, *params)
    return fused_kernel().qnet_forward(config, features, adjacency, params, False)[0]


class FusedCausalVGAE(torch.autograd.Function):
    """CGRL's gated VGAE and, in training, its objective (lambda_info = 0) as one op forward and
    one backward (``fused.cpp``'s ``vgae_forward`` and ``vgae_backward``): the causal adjacency
    A_c, the objective lambda_vgae (reconstruction + KL) + lambda_gate KL(gate || prior) (the
    supervised mask: + lambda_supervised BCE(ego's gates, ``labels``) instead of the KL), and the
    logged terms (vgae, sparsity, spread, supervised; no gradient). ``noise`` (S, R, L) and
    ``uniforms`` (S, R, R) are the training draws of the first S graphs, made by the caller as the
    pure path makes them; ``labels`` (B, N) the relevance labels (empty for the gate mask).

    Shapes: features (B, N, F), adjacency (B, N, N) binary -> A_c (B, N, N), objective (), terms (4,)
    """

    @staticmethod
    def forward(ctx, config: list, features: Tensor, adjacency: Tensor, noise: Tensor, uniforms: Tensor, labels: Tensor,
                *params: Tensor):
        a_c, objective, terms, *saved = fused_kernel().vgae_forward(config, features, adjacency, list(params), noise, uniforms,
                                                                     labels, True)
        ctx.config, ctx.saved, ctx.params = config, saved, params  # not the outputs: each would hold its own node
        ctx.mark_non_differentiable(terms)
        return a_c, objective, terms

    @staticmethod
    def backward(ctx, grad_ac: Tensor | None, grad_objective: Tensor | None, _grad_terms):
        grad_ac = grad_ac if grad_ac is not None else _EMPTY
        g_obj = float(grad_objective) if grad_objective is not None else 0.0
        grads = fused_kernel().vgae_backward(ctx.config, grad_ac, g_obj, ctx.saved, list(ctx.params))
        ctx.saved = None
        return (None, None, None, None, None, None, *grads)


_EMPTY = torch.empty(0)


def fused_causal_adjacency(config: list, features: Tensor, adjacency: Tensor, params: list[Tensor]) -> Tensor:
    """A_c of the gated VGAE from its posterior mean (no sampling), outside autograd: one kernel call."""
    return fused_kernel().vgae_forward(config, features, adjacency, params, _EMPTY, _EMPTY, _EMPTY, False)[0]
