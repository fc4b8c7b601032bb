"""The fused GATv2 kernel computes what the pure PyTorch layer computes: outputs and every
gradient (features, weights, attention vector, edge weights), on binary and weighted graphs
with absent rows; and the layer falls back to the pure path when the kernel is unavailable."""

import json
import os
import shutil
import subprocess
import sys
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


def _python(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=os.environ | env)


def _copy_of_the_build(tmp_path: Path) -> Path:
    """A cache holding this machine's finished build of the kernel, and nothing else."""
    name = fused.kernel_name()
    root = tmp_path / "extensions"
    shutil.copytree(fused.build_root() / name, root / name, ignore=shutil.ignore_patterns("*.o", "build.ninja", ".ninja*"))
    return root


@pytest.mark.slow  # builds the kernel once more, in a cache of its own
def test_a_builder_killed_mid_build_does_not_hang_the_next_process(tmp_path):
    """torch's build lock is a file its holder deletes; one left by a killed builder made
    every later process wait forever. A builder holds an flock first, so a baton it finds is
    such a leftover and goes (here: a cache with the source and the baton, no library yet)."""
    import fcntl

    root = tmp_path / "extensions"
    folder = root / fused.kernel_name()
    folder.mkdir(parents=True)
    with (folder / "build.flock").open("a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)  # no builder is between acquire and release now
        (folder / "lock").touch()  # what a builder killed between acquire and release leaves
    done = _python("from cgrl_sumo.learn.nn.fused import fused_kernel; assert fused_kernel() is not None",
                   TORCH_EXTENSIONS_DIR=str(root))
    assert done.returncode == 0, done.stderr
    assert not (folder / "lock").exists() and "building the fused kernel for this machine, once" in done.stderr


def test_a_finished_build_loads_from_a_read_only_cache_named_by_torch_extensions_dir(tmp_path):
    """A finished build is imported as it is: no lock, no ninja, nothing written (torch's load
    would need its lock file writable); TORCH_EXTENSIONS_DIR says where it is."""
    root = _copy_of_the_build(tmp_path)
    before = sorted((p.name, p.stat().st_mtime_ns) for p in root.rglob("*"))
    done = _python("import torch.utils.cpp_extension as ext\n"
                   "ext.load = None  # a build would fail here\n"
                   "from cgrl_sumo.learn.nn import fused\n"
                   "module = fused.fused_kernel()\n"
                   "print(module.__file__, fused.kernel_record()['path'])", TORCH_EXTENSIONS_DIR=str(root))
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == [str(root / fused.kernel_name() / f"{fused.kernel_name()}.so"), "fused"]
    assert sorted((p.name, p.stat().st_mtime_ns) for p in root.rglob("*")) == before


def test_without_a_compiler_a_build_made_ahead_of_time_loads(tmp_path):
    root = _copy_of_the_build(tmp_path)
    done = _python("from cgrl_sumo.learn.nn import fused; print(fused.kernel_record()['path'])",
                   TORCH_EXTENSIONS_DIR=str(root), CXX=str(tmp_path / "no-such-compiler"))
    assert done.returncode == 0 and done.stdout.strip() == "fused", done.stderr


@pytest.mark.parametrize("case", ["no compiler", "old cpu", "broken read-only entry"])
def test_the_pure_path_with_one_line_naming_the_cause(tmp_path, case):
    code = "import warnings\nfrom cgrl_sumo.learn.nn import fused\n"
    env = {"TORCH_EXTENSIONS_DIR": str(tmp_path / "empty")}
    if case == "no compiler":
        env["CXX"] = str(tmp_path / "no-such-compiler")
        cause = "no C++ compiler"
    elif case == "old cpu":
        (tmp_path / "cpuinfo").write_text("model name\t: An old CPU\nflags\t\t: fpu sse sse2 avx\n")
        code += f"fused.cpu_lacks = lambda original=fused.cpu_lacks: original({str(tmp_path / 'cpuinfo')!r})\n"
        cause = "the CPU has no AVX2 or FMA"
    else:
        root = _copy_of_the_build(tmp_path)
        library = root / fused.kernel_name() / f"{fused.kernel_name()}.so"
        library.write_bytes(b"not a library")
        env["TORCH_EXTENSIONS_DIR"] = str(root)
        code += "import os\nos.access = lambda path, mode: False  # read-only, as for a user without write access\n"
        cause = f"the cached build {library} does not load"
    code += ("with warnings.catch_warnings(record=True) as caught:\n    warnings.simplefilter('always')\n"
             "    assert fused.fused_kernel() is None\n"
             "print(len(caught)); print(caught[0].message); print(fused.kernel_record()['cause'])")
    done = _python(code, **env)
    assert done.returncode == 0, done.stderr
    count, message, recorded = done.stdout.strip().splitlines()
    assert count == "1" and cause in message and "pure PyTorch" in message and cause in recorded, done.stdout


def test_training_carries_on_without_a_compiler(tmp_path, cli):
    env_run = subprocess.run([sys.executable, "-m", "cgrl_sumo.cli", "train", "--model", "gcn-dqn", "--scenario", "right",
                              "--episodes", "1", "--out", str(tmp_path / "runs"), "--no-progress"], capture_output=True, text=True,
                             timeout=600, env=os.environ | {"CXX": str(tmp_path / "none"), "TORCH_EXTENSIONS_DIR": str(tmp_path / "x")})
    assert env_run.returncode == 0, env_run.stderr
    assert sum("no C++ compiler" in line for line in env_run.stderr.splitlines()) == 1
    (run,) = (tmp_path / "runs").iterdir()
    compute = json.loads((run / "config.json").read_text())["compute"]
    assert compute["path"] == "pure" and compute["kernel"] is None and "no C++ compiler" in compute["cause"]


def test_cpu_lacks_reads_the_cpu_flags(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("flags\t\t: fpu avx avx2 fma\n")
    assert fused.cpu_lacks(str(info)) is None
    info.write_text("flags\t\t: fpu avx fma\n")
    assert fused.cpu_lacks(str(info)) == "the CPU has no AVX2"


def test_the_cpu_is_named_with_its_family_and_model(tmp_path):
    """A cloud machine's model name is often its vendor's line alone; the family and model
    numbers tell its generations apart (Zen 3 is family 25 model 1, Zen 4 family 25 model 17)."""
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\ncpu family\t: 25\nmodel\t\t: 17\nmodel name\t: AMD EPYC\nflags\t\t: avx2 fma\n")
    assert fused.cpu_model(str(info)) == "AMD EPYC (family 25, model 17)"
    info.write_text("model name\t: Some CPU\n")
    assert fused.cpu_model(str(info)) == "Some CPU"


def test_a_failed_build_is_named_by_the_compilers_error():
    message = ("Error building extension 'cgrl_sumo_gatv2_x': [1/2] c++ -MMD -MF fused.o.d -O3 ...\nFAILED: fused.o\n"
               "fused.cpp:12:3: error: 'foo' was not declared in this scope\nninja: build stopped")
    assert fused.compiler_cause(RuntimeError(message)) == "fused.cpp:12:3: error: 'foo' was not declared in this scope"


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
