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
at::mm. It is built on first use with ``torch.utils.cpp_extension`` (gcc and ninja; about a
minute once per machine, cached under ``TORCH_EXTENSIONS_DIR`` or ``~/.cache/torch_extensions``;
``cgrl-sumo build-kernel`` builds it ahead of time) and used for float32 on an x86-64 CPU with
AVX2 and FMA; without a compiler, on another CPU, or with ``CGRL_SUMO_FUSED=0``, the layers run
the pure PyTorch path, which computes the same values (``tests/nn/test_fused.py``,
``tests/nn/test_fused_qnetwork.py``).
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings
from pathlib import Path

import torch
from torch import Tensor

SOURCE = Path(__file__).with_name("fused.cpp")
# The kernel's arithmetic is the source's on every machine: fixed instruction sets (AVX2 with
# FMA: one binary serves every such CPU; no -march=native, whose tuning changed how far gcc
# contracted multiply-adds and how wide it made reductions), no contraction of a * b + c into
# an FMA but where the source writes one (mul_add), and reductions written with a fixed number
# of lanes. -fno-trapping-math lets gcc vectorise the loops with a select (LeakyReLU's slope,
# the masks): with traps assumed it runs them scalar with a branch taken at random, and
# GATv2's attention several times slower. -fno-math-errno: expf without errno. Neither reorders arithmetic.
ISA_FLAGS = ("-mavx2", "-mfma")
CFLAGS = ("-O3", *ISA_FLAGS, "-ffp-contract=off", "-fopenmp-simd", "-fno-trapping-math", "-fno-math-errno")
CPU_FEATURES = ("avx2", "fma")  # what ISA_FLAGS need of the CPU at run time
_state: dict = {}


class KernelUnavailable(RuntimeError):
    """The kernel cannot be used here; the message is the cause, in one line."""


def fused_kernel():
    """The compiled module, or None when it cannot be used here (the cause warned once, and
    kept for the run's record: :func:`kernel_record`)."""
    if "module" not in _state:
        _state["module"], _state["cause"] = None, None
        if os.environ.get("CGRL_SUMO_FUSED", "1") == "0":
            _state["cause"] = "CGRL_SUMO_FUSED=0"
        else:
            try:
                _state["module"] = _build()
            except Exception as error:  # no compiler, no ninja, an old CPU, a read-only cache: the pure path still works
                _state["cause"] = str(error) if isinstance(error, KernelUnavailable) else compiler_cause(error)
                warnings.warn(f"fused kernel not used ({_state['cause']}); the pure PyTorch layers run instead "
                              "(the same maths, slower)", stacklevel=2)
    return _state["module"]


def kernel_record() -> dict:
    """How this process computes a network: ``path`` fused or pure, the kernel's name, why not
    fused (when not), and what else moves the last bits (the CPU, torch, its MKL and ATen's
    vector ISA). Runs write it beside their config; evaluations and sweep rows carry it."""
    module = fused_kernel()
    return {"path": "pure" if module is None else "fused", "kernel": None if module is None else kernel_name(),
            "cause": _state.get("cause"), "cpu": cpu_model(), "torch": torch.__version__, "mkl": mkl_version(),
            "aten_cpu_capability": torch.backends.cpu.get_cpu_capability()}


def _cpuinfo(key: str, path: str = "/proc/cpuinfo") -> str | None:
    """The first ``key : value`` of /proc/cpuinfo (Linux), or None where there is none."""
    try:
        with open(path) as f:
            return next((line.split(":", 1)[1].strip() for line in f if line.startswith(key)), None)
    except OSError:
        return None


def cpu_model(cpuinfo: str = "/proc/cpuinfo") -> str:
    """The CPU's model name and, where /proc/cpuinfo gives them, its family and model numbers
    (a cloud machine's name is often its vendor's line alone: "AMD EPYC" is Zen 1 to Zen 5),
    else the platform's processor string."""
    import platform

    name = _cpuinfo("model name", cpuinfo)
    if name is None:
        return platform.processor() or platform.machine()
    family, model = _cpuinfo("cpu family", cpuinfo), _cpuinfo("model\t", cpuinfo)
    return f"{name} (family {family}, model {model})" if family and model else name


def mkl_version() -> str | None:
    """The MKL torch was built with (``torch.__config__.show()``), or None."""
    for line in torch.__config__.show().splitlines():
        if "Math Kernel Library Version" in line:
            return line.split("Version", 1)[1].strip().split("-")[0]
    return None


def cpu_lacks(cpuinfo: str = "/proc/cpuinfo") -> str | None:
    """Why this CPU cannot run the kernel's instructions (None when it can)."""
    import platform

    if platform.machine().lower() not in ("x86_64", "amd64"):
        return f"not an x86-64 CPU ({platform.machine()})"
    flags = _cpuinfo("flags", cpuinfo)
    if flags is None:  # not Linux: ATen's own reading of the CPU
        capability = torch.backends.cpu.get_cpu_capability()
        return None if capability in ("AVX2", "AVX512") else f"the CPU has no AVX2 (ATen's capability: {capability})"
    missing = [flag for flag in CPU_FEATURES if flag not in flags.split()]
    return f"the CPU has no {' or '.join(flag.upper() for flag in missing)}" if missing else None


def compiler_version() -> str:
    """The first line of the C++ compiler's ``--version`` (torch builds with ``$CXX``, else ``c++``)."""
    import subprocess

    compiler = os.environ.get("CXX", "c++")
    try:
        done = subprocess.run([compiler, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        raise KernelUnavailable(f"no C++ compiler ({compiler} not found; install gcc or set CXX)") from None
    return (done.stdout.strip().splitlines() or [compiler])[0]


def compiler_cause(error: BaseException) -> str:
    """The line of a failed build that says why: the compiler's first ``error:``, else the
    message's first line (ninja missing, ...)."""
    text = str(error).strip()
    for line in text.splitlines():
        if "error:" in line or "fatal error" in line:
            return line.strip()[:300]
    return (text.splitlines()[0] if text else type(error).__name__)[:300]


def build_root() -> Path:
    """Where built kernels live: ``TORCH_EXTENSIONS_DIR`` (torch's own override), else torch's default cache."""
    from torch.utils.cpp_extension import get_default_build_root

    return Path(os.environ.get("TORCH_EXTENSIONS_DIR") or get_default_build_root())


def _build():
    reason = cpu_lacks()
    if reason:
        raise KernelUnavailable(reason)
    return build(SOURCE.read_bytes(), CFLAGS)


def build(code: bytes, flags: tuple[str, ...], announce: bool = True):
    """Loads the finished build of source ``code`` with ``flags`` (read only: also from a
    read-only cache), or compiles it first (``announce``: saying so, once, before the pause).
    The build lives in ``build_root() / kernel_name(...)``, so every checkout or install of the
    same source in one environment shares it. A broken entry (a library that does not load)
    is built again where the cache is writable."""
    name = kernel_name(code, flags)
    folder = build_root() / name
    library = folder / f"{name}.so"
    if library.is_file():
        try:
            return _import(name, library)
        except ImportError as error:
            if not os.access(folder, os.W_OK):
                raise KernelUnavailable(f"the cached build {library} does not load ({compiler_cause(error)}) and "
                                        "its folder is read-only") from None
            library.unlink()  # broken: built again below
    try:
        folder.mkdir(parents=True, exist_ok=True)
        source = folder / SOURCE.name
        if not source.is_file() or source.read_bytes() != code:
            tmp = folder / f"{SOURCE.name}.{os.getpid()}.tmp"
            tmp.write_bytes(code)
            os.replace(tmp, source)  # atomic: a concurrent builder reads a whole file
    except OSError as error:
        raise KernelUnavailable(f"{folder}: cannot write the build ({error.strerror}); build it once where the cache is "
                                "writable (cgrl-sumo build-kernel) or set TORCH_EXTENSIONS_DIR") from None
    if announce:
        print(f"cgrl-sumo: building the fused kernel for this machine, once (about a minute; cached in {folder})",
              file=sys.stderr, flush=True)
    from torch.utils.cpp_extension import load

    with _build_lock(folder / "build.flock", folder / "lock"), _our_ninja():
        module = load(name=name, sources=[str(source)], extra_cflags=list(flags), build_directory=str(folder), verbose=False)
    import json

    (folder / "key.json").write_text(json.dumps(kernel_key(code, flags, _state.get("compiler")), indent=1))
    return module


def _import(name: str, library: Path):
    """A built extension module, imported from its file (no build, no lock: read-only is enough)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, library)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def kernel_key(code: bytes | None = None, flags: tuple[str, ...] = CFLAGS, compiler: str | None = None) -> dict:
    """What a build depends on: the source's hash, the flags, the compiler's version and the
    torch it is built against (its version and path: another environment's include paths
    make another build command)."""
    import hashlib

    code = SOURCE.read_bytes() if code is None else code
    return {"source": hashlib.sha256(code).hexdigest(), "flags": " ".join(flags),
            "compiler": compiler_version() if compiler is None else compiler, "torch": torch.__version__, "torch_path": torch.__file__}


def kernel_name(code: bytes | None = None, flags: tuple[str, ...] = CFLAGS) -> str:
    """The extension's name: a hash of :func:`kernel_key`, so one build serves every copy of
    the source in one environment, and a build made with another compiler or torch is never
    loaded in its place. Without a compiler, the name of a finished build of this source,
    flags and torch (made ahead of time: ``cgrl-sumo build-kernel``), if the cache holds one."""
    import hashlib
    import json

    if "compiler" not in _state:
        try:
            _state["compiler"] = compiler_version()
        except KernelUnavailable:
            _state["compiler"] = None
    if _state["compiler"] is None:
        wanted = {k: v for k, v in kernel_key(code, flags, compiler="").items() if k != "compiler"}
        for key_file in sorted(build_root().glob("cgrl_sumo_gatv2_*/key.json")):
            try:
                found = json.loads(key_file.read_text())
            except (OSError, ValueError):
                continue
            if {k: v for k, v in found.items() if k != "compiler"} == wanted and (key_file.parent / f"{key_file.parent.name}.so").is_file():
                return key_file.parent.name
        compiler_version()  # raises: no compiler, and no build made ahead of time
    key = kernel_key(code, flags, _state["compiler"])
    return f"cgrl_sumo_gatv2_{hashlib.sha256(repr(sorted(key.items())).encode()).hexdigest()[:12]}"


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
