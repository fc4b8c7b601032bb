"""A SUMO reset from the saved time-0 state against a reload, interleaved in one process.

    python benchmarks/reset_ab.py [--task left] [--resets 200] [--rounds 3]

Each round times ``--resets`` backend resets (the restart, the warm-up, the ego's entry:
everything ``env.reset`` asks of SUMO) with ``simulation.loadState`` (today's reset) and
then with ``simulation.load`` (the reset before it), on the same seeds, and prints ms per
reset for each. The episodes are bitwise the same either way
(tests/envs/test_sumo_env.py); this measures only what the restore saves.
"""

from __future__ import annotations

import argparse
import time

import cgrl_sumo


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="left")
    parser.add_argument("--resets", type=int, default=200)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    env = cgrl_sumo.make_env(scenario=args.task)
    backend = env.backend
    backend.reset(0)  # starts SUMO and saves the state
    seeds = range(1000, 1000 + args.resets)
    for round_ in range(1, args.rounds + 1):
        for fast in (True, False):
            backend.fast_reset = fast
            start = time.perf_counter()
            for seed in seeds:
                backend.reset(seed)
            ms = (time.perf_counter() - start) / args.resets * 1e3
            print(f"round {round_}: {'loadState' if fast else 'load     '} {ms:6.2f} ms per reset ({args.task}, {args.resets} resets)", flush=True)
    env.close()


if __name__ == "__main__":
    main()
