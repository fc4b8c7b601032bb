"""Soak: many resets of one SUMO env; memory growth, temp folders, processes, file handles.

    python benchmarks/soak.py [--resets 10000] [--scenario left]   # prints one JSON object

A benchmark, not a test: docs/RESULTS.md quotes its figures.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import tempfile
import time


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def children() -> int:
    return sum(1 for pid in os.listdir("/proc") if pid.isdigit() and _parent(pid) == os.getpid())


def _parent(pid: str) -> int:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return -1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resets", type=int, default=10_000)
    parser.add_argument("--scenario", default="left")
    parser.add_argument("--steps", type=int, default=1, help="decisions after each reset")
    args = parser.parse_args()
    import cgrl_sumo

    pattern = os.path.join(tempfile.gettempdir(), "cgrl_sumo_*")
    temp_before = set(glob.glob(pattern))
    env = cgrl_sumo.make_env(backend="sumo", scenario=args.scenario)
    env.reset(seed=0)
    rss = [(0, rss_mb())]
    fds_start = len(os.listdir("/proc/self/fd"))
    start = time.perf_counter()
    for k in range(1, args.resets + 1):
        env.reset(seed=k)
        for _ in range(args.steps):
            _, _, terminated, truncated, _ = env.step(0)
            if terminated or truncated:
                break
        if k % max(args.resets // 20, 1) == 0:
            rss.append((k, rss_mb()))
    wall = time.perf_counter() - start
    fds_end = len(os.listdir("/proc/self/fd"))
    children_open = children()
    own_folder = env.backend._dir  # the routes file's folder, removed by close()
    env.close()
    # other processes (a sweep, tests) may create folders meanwhile: only ours counts as a leak
    leaked = sorted(p for p in set(glob.glob(pattern)) - temp_before if p == str(own_folder))
    print(json.dumps({
        "resets": args.resets, "wall_s": round(wall, 1), "resets_per_s": round(args.resets / wall, 1),
        # after the first tenth (allocator and SUMO caches warm) to the end
        "rss_mb_first": round(rss[0][1], 1), "rss_mb_at_10pct": round(rss[2][1], 1) if len(rss) > 2 else None,
        "rss_mb_end": round(rss[-1][1], 1), "rss_growth_mb": round(rss[-1][1] - rss[0][1], 1),
        "rss_growth_after_10pct_mb": round(rss[-1][1] - rss[2][1], 1) if len(rss) > 2 else None,
        "open_fds_start": fds_start, "open_fds_end": fds_end, "child_processes": children_open,
        "temp_folders_leaked": leaked, "own_temp_folder_removed": not own_folder.exists(), "rss_curve": rss,
    }, indent=1))


if __name__ == "__main__":
    main()
