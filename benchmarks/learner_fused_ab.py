"""The fused GATv2 kernel against the pure PyTorch layers, update for update, in one process:
rounds alternate the two paths on the same learner and batches (A B A B ...), and each
path's median ms per update is printed with the ratio. The machines are noisy; the
alternation makes the ratio hold when their speed drifts.

    python benchmarks/learner_fused_ab.py --models gat-d3qn gcn-gat-d3qn cgrl --rounds 15 --updates 40
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from cgrl_sumo.experiments.bench import _saturated_transitions
from cgrl_sumo.learn.learner import DQNLearner
from cgrl_sumo.learn.nn.fused import fused_kernel
from cgrl_sumo.learn.nn.layers import DenseGATv2Conv
from cgrl_sumo.learn.runs import make_train_config


def set_fused(learner: DQNLearner, on: bool) -> None:
    for net in (learner.q_online, learner.q_target):
        for module in net.modules():
            if isinstance(module, DenseGATv2Conv):
                module.fused = on


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=["gat-d3qn", "gcn-gat-d3qn", "cgrl"])
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--updates", type=int, default=40, help="updates per path per round")
    parser.add_argument("--batch-size", type=int, default=64)
    args = parser.parse_args()
    torch.set_num_threads(1)
    assert fused_kernel() is not None, "the fused kernel could not be built"
    print(f"batch {args.batch_size}, 1 torch thread, {args.rounds} rounds x {args.updates} updates per path")
    for name in args.models:
        config = make_train_config(name, {}, {"learner.batch_size": args.batch_size})
        learner = DQNLearner(config.model, config.learner, config.causal, rows=15, seed=0)
        _saturated_transitions(learner, 1000, 15, 7)
        times = {False: [], True: []}
        for round_ in range(args.rounds + 1):
            for on in (False, True):
                set_fused(learner, on)
                start = time.perf_counter()
                for _ in range(args.updates):
                    learner.update(learner.buffer.sample(args.batch_size, learner.rng))
                if round_:  # the first round warms both paths up
                    times[on].append((time.perf_counter() - start) / args.updates * 1e3)
        pure, fused = statistics.median(times[False]), statistics.median(times[True])
        ratios = sorted(a / b for a, b in zip(times[False], times[True]))
        print(f"  {name:>14}  pure {pure:6.2f} ms  fused {fused:6.2f} ms  pure/fused median {statistics.median(ratios):.2f} "
              f"(min {ratios[0]:.2f}, max {ratios[-1]:.2f})")


if __name__ == "__main__":
    main()
