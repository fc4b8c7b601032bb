"""ms per learner update, the fast learner against the implementation issue 16 was filed
against (``tests/reference_impl``, kept verbatim for the equivalence tests), in the same
process and the same minutes: the speed-up on whatever machine this runs on.

    python benchmarks/learner_vs_reference.py [MODELS ...] [--rounds 2] [--updates 100] [--saturated]

Both learners get the same 1000 transitions: random-policy episodes of the bundled left task
in the 7 feature columns the reference knows (absolute frame, no map features, no
accelerations), or with ``--saturated`` the synthetic graphs of 8-15 present vehicles that
``bench learner`` timed when the issue was filed. Batch 64, one torch thread, sample +
update as ``bench learner`` times them, 10 warm-up updates; the two implementations
alternate, model by model, for ``--rounds`` rounds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from reference_impl.learner import DQNLearner as ReferenceLearner  # noqa: E402

from cgrl_sumo.experiments.bench import _saturated_transitions, record_transitions  # noqa: E402
from cgrl_sumo.learn.learner import DQNLearner  # noqa: E402
from cgrl_sumo.learn.presets import MODELS  # noqa: E402
from cgrl_sumo.learn.runs import make_train_config  # noqa: E402

ROWS, COLUMNS = 15, 7
REFERENCE_GRAPH = {"graph__frame": "absolute", "graph__map_features": False, "graph__accelerations": False}


def _learner(kind: str, name: str, transitions: list, saturated: bool):
    config = make_train_config(name, {}, {"learner.batch_size": 64})
    if kind == "reference":
        learner = ReferenceLearner(config.model, config.learner, config.causal, ROWS, seed=0)
    else:
        learner = DQNLearner(config.model, config.learner, config.causal, rows=ROWS, seed=0, n_features=COLUMNS)
    if saturated:
        _saturated_transitions(learner, 1000, ROWS, COLUMNS)
    for obs, action, reward, next_obs, terminated in transitions:
        learner.buffer.add(obs, action, reward, next_obs, terminated, learner.config.gamma)
    return learner


def _ms_per_update(learner, updates: int) -> float:
    for _ in range(10):
        learner.update(learner.buffer.sample(64, learner.rng))
    start = time.perf_counter()
    for _ in range(updates):
        learner.update(learner.buffer.sample(64, learner.rng))
    return (time.perf_counter() - start) / updates * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="*", default=list(MODELS))
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--updates", type=int, default=100)
    parser.add_argument("--saturated", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    transitions = [] if args.saturated else record_transitions("sumo", "left", 1000, overrides=REFERENCE_GRAPH)
    if transitions:
        present = np.array([t[0]["features"][:, 0].sum() for t in transitions])
        print(f"left's graphs, {COLUMNS} columns: {present.mean():.1f} present rows on average, at most {int(present.max())}")
    else:
        print("saturated graphs: 8-15 present rows")
    times: dict[tuple[str, str], list[float]] = {}
    for _ in range(args.rounds):
        for name in args.models:
            for kind in ("reference", "fast"):
                ms = _ms_per_update(_learner(kind, name, transitions, args.saturated), args.updates)
                times.setdefault((name, kind), []).append(ms)
    print(f"ms per update (batch 64, 1 torch thread, {args.updates} updates, {args.rounds} alternated rounds):")
    for name in args.models:
        ref, fast = times[(name, "reference")], times[(name, "fast")]
        ratios = [r / f for r, f in zip(ref, fast)]
        print(f"{name:>16}  reference {' / '.join(f'{t:6.2f}' for t in ref)}   fast {' / '.join(f'{t:5.2f}' for t in fast)}"
              f"   speed-up {min(ratios):.1f}-{max(ratios):.1f}x", flush=True)


if __name__ == "__main__":
    main()
