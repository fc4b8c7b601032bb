"""Torch ops dispatched per phase of one learner update (issue 16: the update's cost is
its ~1,300-2,600 small ops, not its matrix products), for whichever cgrl_sumo is on
PYTHONPATH:

    python benchmarks/update_ops.py gcn-gat-d3qn cgrl
    python benchmarks/update_ops.py gcn-gat-d3qn --profile 50    # where the time goes (self CPU)
    python benchmarks/update_ops.py gcn-gat-d3qn cgrl --greedy    # a batch-of-one greedy forward, fused and pure, warm and cold
    python benchmarks/update_ops.py --matmul                     # MKL's rate on the update's product shapes

Counts, not times (torch.profiler's aten:: events, nested ones included, so a composite op
counts with its parts): they do not depend on the machine or its load, and a lever that
removes ops shows here before any timing. The buffer is learner_ab.py's (1000 recorded
random-policy transitions of the bundled left task, --cache); batch 64, after 5 updates.
"""

import argparse

import torch
import torch.nn.functional as F
from gatv2_layer import timed_us  # this folder
from learner_ab import filled_learner, recorded_transitions  # this folder: the same recorded buffer
from torch.profiler import ProfilerActivity, profile


def aten_ops(fn):
    """fn's result and the aten:: events it dispatched."""
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        result = fn()
    return result, sum(e.count for e in prof.key_averages() if e.key.startswith("aten::"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="*")
    parser.add_argument("--cache", default="/tmp/cgrl-sumo-learner-ab.pkl")
    parser.add_argument("--profile", type=int, default=0, metavar="UPDATES",
                        help="instead of the counts, torch.profiler's self-time table over this many updates")
    parser.add_argument("--rows", type=int, default=25, help="rows of the --profile table")
    parser.add_argument("--greedy", action="store_true", help="instead: us per greedy_action, fused and pure, in one process")
    parser.add_argument("--matmul", action="store_true", help="instead: us and GFLOP/s of (M, 64) x (64, 128) products")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.matmul:
        return matmul_rates()
    transitions = recorded_transitions(args.cache)
    if args.greedy:
        for name in args.models:
            greedy_times(name, transitions)
        return
    if args.profile:
        for name in args.models:
            profile_updates(name, transitions, args.profile, args.rows)
        return
    print("| model | sample | crop | target on s' | online on s' | online on s | losses | backward | clip + step | total |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for name in args.models:
        counts = update_ops(name, transitions)
        print(f"| {name} | " + " | ".join(str(v) for v in counts.values()) + f" | {sum(counts.values())} |", flush=True)


def update_ops(name: str, transitions: list) -> dict[str, int]:
    """The aten:: ops of each phase of one update of a fresh learner of ``name`` (after 5 updates)."""
    from cgrl_sumo.learn.causal.objective import causal_objective

    learner = filled_learner(name, transitions)
    for _ in range(5):
        learner.update(learner.buffer.sample(64, learner.rng))
    counts = {}
    drawn, counts["sample"] = aten_ops(lambda: learner.buffer.sample(64, learner.rng))
    batch, counts["crop"] = aten_ops(drawn.cropped)
    uncropped = drawn.features.shape[1] if getattr(batch, "rows", None) is None else batch.rows  # older builds: no rows field
    with torch.no_grad():
        _, counts["target s'"] = aten_ops(lambda: learner.q_target(batch.next_features, batch.next_adjacency, sample=False))
        _, counts["online s'"] = aten_ops(lambda: learner.q_online(batch.next_features, batch.next_adjacency, sample=False))
    fused_forward = getattr(learner.q_online, "forward_with_objective", None)  # builds before 2026-12-17: none
    fused, counts["online s"] = aten_ops(lambda: fused_forward(batch.features, batch.adjacency, rows=uncropped) if fused_forward else None)
    if fused is None:  # the pure path (or a baseline, whose forward is fused inside forward_with_causal)
        (q, causal), counts["online s"] = aten_ops(
            lambda: learner.q_online.forward_with_causal(batch.features, batch.adjacency, sample=True, rows=uncropped))
    else:  # CGRL's fused forward computed its objective
        (q, objective, _), causal = fused, None

    def losses():
        td_loss = F.mse_loss(q.gather(1, batch.actions.unsqueeze(1)).squeeze(1), batch.rewards)
        if fused is not None:
            return td_loss + objective
        if causal is None:
            return td_loss
        return td_loss + causal_objective(causal, q.detach().argmax(1), learner.causal_config, batch.relevant)[0]

    loss, counts["losses"] = aten_ops(losses)
    _, counts["backward"] = aten_ops(loss.backward)
    params = learner.optimizer.param_groups[0]["params"]
    clip = getattr(learner.optimizer, "clip_grad_norm", None) or (lambda norm: torch.nn.utils.clip_grad_norm_(params, norm))
    _, counts["step"] = aten_ops(lambda: (clip(10.0), learner.optimizer.step()))
    return counts


def matmul_rates() -> None:
    """The (M, 64) x (64, 128) product of a GATv2 layer's W_l | W_r at M rows, into a preallocated output."""
    for rows in (1, 16, 64, 200, 400, 800):
        x, w, out = torch.randn(rows, 64), torch.randn(128, 64), torch.empty(rows, 128)
        us = timed_us(lambda: torch.mm(x, w.t(), out=out), 1000, 50)  # noqa: B023
        print(f"M = {rows:4d}: {us:7.1f} us, {2 * rows * 64 * 128 / us / 1e3:5.1f} GFLOP/s", flush=True)


def greedy_times(name: str, transitions: list) -> None:
    """us per QNetwork.greedy_action on 300 recorded observations, the fused kernel against the
    pure layers; then the fused one after a cache flush before each call (a 16 MiB buffer
    written, as an env step between two decisions would; the flush is not timed)."""
    import time

    import numpy as np

    learner = filled_learner(name, transitions)
    net, observations = learner.q_online, [t[0] for t in transitions[:300]]
    for fused in (True, False):
        net.fused = fused
        us = timed_us(lambda: [net.greedy_action(o) for o in observations], 3, 1) / len(observations)
        print(f"{name} greedy_action, {'fused' if fused else 'pure'}: {us:.0f} us", flush=True)
    net.fused = True
    junk = np.ones(4 * 1024 * 1024, dtype=np.float32)  # twice the L3 of a first-generation Zen core complex
    for _ in range(3):
        seconds = 0.0
        for o in observations:
            junk += 1.0
            start = time.perf_counter()
            net.greedy_action(o)
            seconds += time.perf_counter() - start
        print(f"{name} greedy_action, fused, after a cache flush: {seconds / len(observations) * 1e6:.0f} us", flush=True)


def profile_updates(name: str, transitions: list, updates: int, rows: int) -> None:
    """torch.profiler's table (self CPU time) over ``updates`` whole updates of ``name``."""
    learner = filled_learner(name, transitions)
    for _ in range(10):
        learner.update(learner.buffer.sample(64, learner.rng))
    batches = [learner.buffer.sample(64, learner.rng) for _ in range(updates)]
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for batch in batches:
            learner.update(batch)
    print(f"{name}: {updates} updates")
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=rows))


if __name__ == "__main__":
    main()
