"""``cgrl-sumo``: the command line.

Bad input (a scenario, a model or task name, a run folder, a checkpoint) prints one line
naming the file and field to stderr and exits with code 2, with no traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from cgrl_sumo.errors import InputError


def _json_default(value):
    if isinstance(value, float) and math.isnan(value):
        return None
    return str(value)


def _print_json(obj) -> None:
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list):
            return [clean(x) for x in v]
        return v

    print(json.dumps(clean(obj), indent=2, default=_json_default))


def _scenario_args(parser: argparse.ArgumentParser, backend: bool = True) -> None:
    parser.add_argument("--scenario", default="left", help="bundled task (left, straight, right) or a scenario XML path (default: left)")
    if backend:
        parser.add_argument("--backend", default="sumo", help="simulator: sumo (default) or highway")
    parser.add_argument("--hv-count", type=int, default=None, help="override the scenario's HV count")


def _overrides(args) -> dict:
    return {} if getattr(args, "hv_count", None) is None else {"hv_count": args.hv_count}


# --------------------------------------------------------------------------- commands


def cmd_build_net(args) -> int:
    from cgrl_sumo.network import build_net

    output = build_net(args.prefix, args.output) if args.prefix else build_net(output=args.output)
    print(f"wrote {output}")
    return 0


def _metrics_table(summary: dict) -> str:
    rows = [
        ("episodes", f"{summary['episodes']}"),
        ("collision rate", f"{100 * summary['collision_rate']:.1f} %"),
        ("arrival rate", f"{100 * summary['arrival_rate']:.1f} %"),
        ("mean return", f"{summary['avg_reward']:.3f}"),
        ("mean ego speed", f"{summary['avg_speed']:.2f} m/s"),
        ("mean length", f"{summary['avg_length']:.2f} decisions"),
        ("crossing time", f"{summary['crossing_time']:.2f} s"),
        ("env steps/s", f"{summary['steps_per_s']:.0f}"),
    ]
    return "\n".join(f"{name:>16}  {value}" for name, value in rows)


def cmd_simulate(args) -> int:
    from cgrl_sumo.env import make_env
    from cgrl_sumo.rollout import run_episodes, scripted_policy, summarize, train_episode_seed

    policy = scripted_policy(args.policy)
    env = make_env(backend=args.backend, scenario=args.scenario, gui=args.gui, **_overrides(args))
    try:
        results = run_episodes(env, policy, [train_episode_seed(args.seed, i) for i in range(args.episodes)])
    finally:
        env.close()
    summary = summarize(results)
    keys = ("collision_rate", "arrival_rate", "avg_reward", "avg_speed", "avg_length", "episodes")
    if args.json:
        _print_json({k: summary[k] for k in keys} | {"crossing_time": summary["crossing_time"], "steps_per_s": summary["steps_per_s"]})
    else:
        print(f"{args.policy} policy on {args.scenario} ({args.backend})")
        print(_metrics_table(summary))
    return 0


def cmd_bench(args) -> int:
    from cgrl_sumo import bench

    if args.what == "env":
        result = bench.bench_env(backend=args.backend, scenario=args.scenario, steps=args.steps, seed=args.seed)
        if args.json:
            _print_json(result)
        else:
            print(
                f"env: {result['env_steps_per_s']:.0f} decision steps/s over {result['decision_steps']} steps; "
                f"raw SUMO: {result['raw_sim_steps_per_s']:.0f} sim steps/s "
                f"({result['raw_decision_steps_per_s']:.0f} decisions/s, {result['sim_steps_per_decision']} sim steps each); "
                f"env cost / raw cost = {result['env_over_raw']:.2f}"
            )
        return 0
    result = bench.bench_learner(models=args.models, batch_size=args.batch_size, repeats=args.repeats, pyg=not args.no_pyg)
    if args.json:
        _print_json(result)
    else:
        print(f"learner update, batch {result['batch_size']}, {result['torch_threads']} torch thread(s):")
        for model, ms in result["update_ms"].items():
            pyg = result["pyg_update_ms"].get(model)
            extra = f"   PyG sparse {pyg:7.2f} ms  (x{pyg / ms:.1f})" if pyg else ""
            print(f"  {model:>16}  {ms:7.2f} ms{extra}")
    return 0


# --------------------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cgrl-sumo",
        description="Causal graph RL (CGRL) for an unsignalized intersection on SUMO (and highway-env).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("build-net", help="rebuild the bundled net (or yours) from plain-XML sources with netconvert")
    p.add_argument("--prefix", default=None, help="sources PREFIX.nod.xml, PREFIX.edg.xml[, PREFIX.typ.xml] (default: networks/intersection)")
    p.add_argument("--output", default=None, help="output .net.xml (default: PREFIX.net.xml)")
    p.set_defaults(func=cmd_build_net)

    p = sub.add_parser("simulate", help="run a scripted policy and print collision/arrival rates, return, speed")
    _scenario_args(p)
    p.add_argument("--policy", default="constant", choices=["constant", "accelerate", "decelerate", "random"])
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--gui", action="store_true", help="watch it in sumo-gui (TraCI)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("bench", help="benchmarks: 'env' (decision steps/s vs raw SUMO) or 'learner' (update ms per model)")
    p.add_argument("what", choices=["env", "learner"])
    _scenario_args(p)
    p.add_argument("--steps", type=int, default=2000, help="env: decision steps to time (default 2000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--models", nargs="*", default=None, help="learner: models to time (default: all)")
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--repeats", type=int, default=50, help="learner: timed updates per model")
    p.add_argument("--no-pyg", action="store_true", help="learner: skip the PyG sparse baseline")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)

    _add_learning_commands(sub)
    return parser


def _add_learning_commands(sub) -> None:
    """train / evaluate / plot / compare / inspect (added by the learner modules)."""
    try:
        from cgrl_sumo import commands
    except ImportError:
        return
    commands.add_commands(sub, _scenario_args, _print_json, _metrics_table)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as error:
        print(f"cgrl-sumo: error: {error}", file=sys.stderr)
        return error.exit_code


if __name__ == "__main__":
    sys.exit(main())
