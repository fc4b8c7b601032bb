"""ms per learner update on this build's fused kernel against another revision's, in one
process: the other revision's ``fused.cpp`` is built with its own flags (or loaded from the
torch extensions cache), and rounds alternate the two compiled kernels on the same learner
and batches (A B A B ...), so the ratio holds while the machine's speed drifts.

    python benchmarks/kernel_ab.py 934c8c0 --models gcn-gat-d3qn cgrl --rounds 10 --updates 100
    python benchmarks/kernel_ab.py 934c8c0 --flags "-O3 -march=native -fopenmp-simd"
    python benchmarks/kernel_ab.py 934c8c0 --same-bits --models gcn-dqn gat-d3qn gcn-gat-d3qn cgrl

``--same-bits`` times nothing: it trains two fresh learners of each model (seed 0, the same
batches), one on each kernel, for 60 updates, and prints whether their losses, parameters
and greedy actions on 200 recorded observations are bitwise equal.

The learner is learner_ab.py's (its recorded buffer of 1000 left transitions; batch 64, one
torch thread, 10 warm-up updates per kernel). ``--flags`` are the other revision's compiler
flags (default: those of the revisions before 2026-12-18, when CFLAGS was not in fused.py).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import time
from pathlib import Path

import torch
from learner_ab import filled_learner, recorded_transitions  # this folder: the same recorded buffer

from cgrl_sumo.learn.nn import fused

OLD_FLAGS = "-O3 -march=native -fopenmp-simd"


def other_kernel(revision: str, flags: str):
    """``revision``'s fused.cpp, compiled with ``flags`` (cached by torch under its own name)."""
    repo = Path(__file__).resolve().parents[1]
    code = subprocess.run(["git", "-C", str(repo), "show", f"{revision}:cgrl_sumo/learn/nn/fused.cpp"],
                          check=True, capture_output=True).stdout
    return fused.build(code, tuple(flags.split()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("revision", help="the other revision (a git name of this repository)")
    parser.add_argument("--flags", default=OLD_FLAGS, help="its compiler flags")
    parser.add_argument("--models", nargs="+", default=["gcn-gat-d3qn", "cgrl"])
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--updates", type=int, default=100, help="updates per round")
    parser.add_argument("--cache", default="/tmp/cgrl-sumo-learner-ab.pkl")
    parser.add_argument("--same-bits", action="store_true", help="instead of timing: bitwise equal training on both?")
    args = parser.parse_args()
    torch.set_num_threads(1)
    kernels = {"this build": fused.fused_kernel(), args.revision: other_kernel(args.revision, args.flags)}
    transitions = recorded_transitions(args.cache)
    if args.same_bits:
        for name in args.models:
            same_bits(name, kernels, transitions)
        fused._state["module"] = kernels["this build"]
        return
    print(f"| model | {args.revision} ms | this build ms | ratio (median of rounds) |")
    print("| --- | ---: | ---: | ---: |")
    for name in args.models:
        learner = filled_learner(name, transitions)
        times = {k: [] for k in kernels}
        for module in kernels.values():  # warm-up on each
            fused._state["module"] = module
            for _ in range(10):
                learner.update(learner.buffer.sample(64, learner.rng))
        for _ in range(args.rounds):
            for k, module in kernels.items():
                fused._state["module"] = module
                start = time.perf_counter()
                for _ in range(args.updates):
                    learner.update(learner.buffer.sample(64, learner.rng))
                times[k].append((time.perf_counter() - start) / args.updates * 1e3)
        old, new = times[args.revision], times["this build"]
        ratios = [o / n for o, n in zip(old, new)]
        print(f"| {name} | {statistics.median(old):.2f} ({min(old):.2f}-{max(old):.2f}) | "
              f"{statistics.median(new):.2f} ({min(new):.2f}-{max(new):.2f}) | "
              f"{statistics.median(ratios):.2f}x ({min(ratios):.2f}-{max(ratios):.2f}) |", flush=True)
    fused._state["module"] = kernels["this build"]


def same_bits(name: str, kernels: dict, transitions: list, updates: int = 60) -> None:
    """Whether a fresh learner of ``name`` trains to the same bits on each kernel."""
    runs = []
    for module in kernels.values():
        fused._state["module"] = module
        learner = filled_learner(name, transitions)
        torch.manual_seed(0)
        losses = [learner.update(learner.buffer.sample(64, learner.rng)).loss for _ in range(updates)]
        actions = [learner.q_online.greedy_action(t[0]) for t in transitions[:200]]
        runs.append((losses, learner.q_online.state_dict(), actions))
    (losses_a, params_a, actions_a), (losses_b, params_b, actions_b) = runs
    same_params = all(torch.equal(params_a[k], params_b[k]) for k in params_a)
    print(f"{name}: {updates} updates, losses {'equal' if losses_a == losses_b else 'differ'}, parameters "
          f"{'equal' if same_params else 'differ'}, greedy actions {'equal' if actions_a == actions_b else 'differ'} (bitwise)",
          flush=True)


if __name__ == "__main__":
    main()
