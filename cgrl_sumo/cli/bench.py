"""``bench``: the benchmarks anyone can rerun, and ``build-kernel``, the fused C++ kernel
built ahead of time."""

from __future__ import annotations

from cgrl_sumo.cli.common import overrides_of, print_json, scenario_args
from cgrl_sumo.errors import InputError


def add_build_kernel(sub) -> None:
    p = sub.add_parser("build-kernel", help="build the fused C++ kernel now (once per machine; TORCH_EXTENSIONS_DIR sets "
                                            "where), instead of at the first training run")
    p.set_defaults(func=cmd_build_kernel)


def cmd_build_kernel(args) -> int:
    """Builds the fused kernel ahead of time (containers, clusters, CI), or says why it cannot."""
    from cgrl_sumo.learn.nn import fused

    module = fused.fused_kernel()
    record = fused.kernel_record()
    if module is None:
        raise InputError(f"build-kernel: the fused kernel cannot be used here: {record['cause']}")
    print(f"fused kernel {record['kernel']} ready in {fused.build_root() / record['kernel']} (flags {' '.join(fused.CFLAGS)}; "
          f"CPU {record['cpu']}, torch {record['torch']}, MKL {record['mkl']})")
    return 0


def add_bench(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks: 'env' (decision steps/s vs raw SUMO), 'learner' (update ms per model), "
                                     "'render' (frames/s), 'cell' (where a sweep cell's seconds go), 'soak' (many resets: "
                                     "memory, files)")
    p.add_argument("what", choices=list(BENCHES))
    scenario_args(p)
    p.add_argument("--steps", type=int, default=2000, help="env, and bench env after a cell: decision steps to time (default 2000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--models", nargs="*", default=None, help="learner: models to time (default: all); cell: default gcn-gat-d3qn")
    p.add_argument("--episodes", type=int, default=100, help="cell: training episodes (default 100; a Table III cell has 1000)")
    p.add_argument("--eval-episodes", type=int, default=200, help="cell: held-out episodes (default 200; Table III: 2000)")
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--repeats", type=int, default=50, help="learner: timed updates per model")
    p.add_argument("--no-pyg", action="store_true", help="learner: skip the PyG sparse baseline")
    p.add_argument("--saturated", action="store_true",
                   help="learner: synthetic graphs of 8-15 present vehicles (15 HVs kept in the scene) instead of "
                        "the task's own transitions")
    p.add_argument("--threads", type=int, default=None, help="learner: torch threads (default: the trainer's, 1)")
    p.add_argument("--resets", type=int, default=10_000, help="soak: resets of one env (default 10000)")
    p.add_argument("--split", action="store_true", help="env: where a decision's time goes (SUMO's steps, the start state, "
                                                        "the rest of the steps' loop, the observation, the rest)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)


def _env(bench, args) -> tuple[dict, str]:
    if args.split:
        if args.backend != "sumo":
            raise InputError("bench env --split: the split times the SUMO backend's parts (--backend sumo)")
        result = bench.env_split(scenario=args.scenario, steps=args.steps, seed=args.seed, overrides=overrides_of(args))
        return result, bench.format_env_split(result)
    result = bench.bench_env(backend=args.backend, scenario=args.scenario, steps=args.steps, seed=args.seed,
                             overrides=overrides_of(args))
    return result, bench.format_env(result)


def _learner(bench, args) -> tuple[dict, str]:
    result = bench.bench_learner(models=args.models, batch_size=args.batch_size, repeats=args.repeats, pyg=not args.no_pyg,
                                 threads=args.threads, backend=args.backend, scenario=args.scenario, saturated=args.saturated,
                                 overrides=overrides_of(args))
    return result, bench.format_learner(result)


def _render(bench, args) -> tuple[dict, str]:
    result = bench.bench_render(backend=args.backend, scenario=args.scenario, frames=args.steps // 5, seed=args.seed)
    return result, bench.format_render(result)


def _soak(bench, args) -> tuple[dict, str]:
    result = bench.soak(backend=args.backend, scenario=args.scenario, resets=args.resets, every=max(1, args.resets // 5))
    return result, bench.format_soak(result)


def _cells(bench, args) -> list[tuple[dict, str]]:
    results = [bench.bench_cell(model=model, scenario=args.scenario, episodes=args.episodes, eval_episodes=args.eval_episodes,
                                seed=args.seed, env_steps=args.steps) for model in args.models or ["gcn-gat-d3qn"]]
    return [(result, bench.format_cell(result, args.steps)) for result in results]


# what -> its results with their text (a cell per model; every other benchmark one result)
BENCHES = {"env": _env, "learner": _learner, "render": _render, "cell": _cells, "soak": _soak}


def cmd_bench(args) -> int:
    from cgrl_sumo.experiments import bench

    results = BENCHES[args.what](bench, args)
    for result, text in results if isinstance(results, list) else [results]:
        print_json(result) if args.json else print(text)
    return 0
