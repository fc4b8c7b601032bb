"""Torch ops dispatched per phase of one learner update (issue 16: the update's cost is
its ~1,300-2,600 small ops, not its matrix products), for whichever cgrl_sumo is on
PYTHONPATH:

    python benchmarks/update_ops.py gcn-gat-d3qn cgrl

Counts, not times (torch.profiler's aten:: events, nested ones included, so a composite op
counts with its parts): they do not depend on the machine or its load, and a lever that
removes ops shows here before any timing. The buffer is learner_ab.py's (1000 recorded
random-policy transitions of the bundled left task, --cache); batch 64, after 5 updates.
"""

import argparse

import torch
import torch.nn.functional as F
from learner_ab import filled_learner, recorded_transitions  # this folder: the same recorded buffer
from torch.profiler import ProfilerActivity, profile


def aten_ops(fn):
    """fn's result and the aten:: events it dispatched."""
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        result = fn()
    return result, sum(e.count for e in prof.key_averages() if e.key.startswith("aten::"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+")
    parser.add_argument("--cache", default="/tmp/cgrl-sumo-learner-ab.pkl")
    args = parser.parse_args()
    torch.set_num_threads(1)
    transitions = recorded_transitions(args.cache)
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
    (q, causal), counts["online s"] = aten_ops(
        lambda: learner.q_online.forward_with_causal(batch.features, batch.adjacency, sample=True, rows=uncropped))

    def losses():
        td_loss = F.mse_loss(q.gather(1, batch.actions.unsqueeze(1)).squeeze(1), batch.rewards)
        if causal is None:
            return td_loss
        return td_loss + causal_objective(causal, q.detach().argmax(1), learner.causal_config, batch.relevant)[0]

    loss, counts["losses"] = aten_ops(losses)
    _, counts["backward"] = aten_ops(loss.backward)
    params = learner.optimizer.param_groups[0]["params"]
    _, counts["step"] = aten_ops(lambda: (torch.nn.utils.clip_grad_norm_(params, 10.0), learner.optimizer.step()))
    return counts


if __name__ == "__main__":
    main()
