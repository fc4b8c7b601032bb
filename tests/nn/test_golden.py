"""The same bits on every x86 machine with AVX2: a few fused learner updates per model end in
weights whose hash is fixed here. The kernel's arithmetic is its source's (fixed ISA flags, no
contraction, fixed-width reductions); ATen's vector kernels and MKL's matrix products are
pinned by ATEN_CPU_CAPABILITY=avx2 and MKL_CBWR=AVX2,STRICT, the strictest mode a user can ask
for (docs/design.md). Each case runs in a fresh process, as a user's run would."""

import os
import subprocess
import sys

import pytest

from cgrl_sumo.learn.nn import fused

pytestmark = pytest.mark.skipif(fused.cpu_lacks() is not None or fused.fused_kernel() is None,
                                reason="the fused kernel cannot run here")

STRICT = {"ATEN_CPU_CAPABILITY": "avx2", "MKL_CBWR": "AVX2,STRICT"}
UPDATES = """
import hashlib, sys
import torch
from cgrl_sumo.experiments.bench import _saturated_transitions
from cgrl_sumo.learn.learner import DQNLearner
from cgrl_sumo.learn.nn import fused
from cgrl_sumo.learn.runs import make_train_config

flags = sys.argv[2:]
if flags:  # another build of the same source
    fused._state["module"] = fused.build(fused.SOURCE.read_bytes(), tuple(flags), announce=False)
assert fused.fused_kernel() is not None
torch.set_num_threads(1)
config = make_train_config(sys.argv[1], {}, {"learner.batch_size": 32, "learner.target_update": 5})
learner = DQNLearner(config.model, config.learner, config.causal, rows=15, seed=0, n_features=7)
_saturated_transitions(learner, 200, 15, 7, seed=0)
for _ in range(12):
    learner.update(learner.buffer.sample(32, learner.rng))
digest = hashlib.sha256()
for value in learner.q_online.state_dict().values():
    digest.update(value.detach().contiguous().numpy().tobytes())
print(digest.hexdigest()[:16])
"""
# sha256 of the online network's weights after 12 updates, on the fixed-flag build in the strict mode
GOLDEN = {
    "gcn-dqn": "0fb4ffc28f86af6f",
    "gat-d3qn": "1e236973bb18abe7",
    "gcn-gat-d3qn": "8125885e0ee18e61",
    "cgrl": "4d682348d5b76207",
}


def weights_hash(model: str, *flags: str) -> str:
    done = subprocess.run([sys.executable, "-c", UPDATES, model, *flags], capture_output=True, text=True, timeout=900,
                          env=os.environ | STRICT)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip().splitlines()[-1]


@pytest.mark.parametrize("model", list(GOLDEN))
def test_fused_updates_give_the_golden_weights(model):
    assert weights_hash(model) == GOLDEN[model]


@pytest.mark.slow
def test_a_build_tuned_for_this_cpu_gives_the_same_bits():
    """-march=native in place of the fixed ISA flags (another build, another tuning): the
    source fixes the arithmetic, so the weights are the same to the bit."""
    native = tuple("-march=native" if flag == "-mavx2" else flag for flag in fused.CFLAGS if flag != "-mfma")
    for model in ("gat-d3qn", "cgrl"):
        assert weights_hash(model, *native) == GOLDEN[model], model
