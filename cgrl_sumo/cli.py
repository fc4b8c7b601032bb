"""``cgrl-sumo``: the command line.

Bad input (a scenario, a model or task name, a run folder, a checkpoint) prints one line
naming the file and field to stderr and exits with code 2, with no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings

from cgrl_sumo.config import RunConfig, split_settings
from cgrl_sumo.errors import ConfigError, InputError
from cgrl_sumo.learn.presets import LEARNER_PRESETS, MODELS
from cgrl_sumo.mdp.policies import POLICIES
from cgrl_sumo.sim.scenario import TASKS


def _print_json(obj) -> None:
    """One JSON object; NaN and inf (e.g. no crossing observed) become null."""
    from cgrl_sumo.files import json_clean

    print(json.dumps(json_clean(obj), indent=2, default=str))


def _scenario_args(parser: argparse.ArgumentParser, backend: bool = True) -> None:
    parser.add_argument("--scenario", default="left", help="bundled task (left, straight, right) or a scenario XML path (default: left)")
    if backend:
        parser.add_argument("--backend", default="sumo", help="simulator: sumo (default) or highway")
    parser.add_argument("--hv-count", type=int, default=None, help="override the scenario's HV count (same as --set traffic.hv_count=N)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                        help="any config field: scenario sections (env, ego, traffic, reward, graph), e.g. traffic.main_rate=0.2, "
                             "and for train also run, model, learner, causal (repeatable)")


def _settings(args, train: bool = False) -> tuple[dict, dict]:
    """``--set`` pairs (and ``--hv-count``) split into train settings and scenario overrides."""
    settings, scenario = split_settings(args.set, train)
    if getattr(args, "hv_count", None) is not None:
        scenario["traffic__hv_count"] = args.hv_count
    return settings, scenario


def _overrides(args) -> dict:
    return _settings(args)[1]


# --------------------------------------------------------------------------- commands


def cmd_build_net(args) -> int:
    from pathlib import Path

    from cgrl_sumo.sim.network import build_net
    from cgrl_sumo.sim.scenario import NETWORK_DIR

    output = args.output
    installed = any(part.endswith("-packages") for part in NETWORK_DIR.parts)
    if output is None and args.prefix is None and installed:
        output = Path.cwd() / "intersection.net.xml"  # an installed wheel: never write into site-packages
    output = build_net(args.prefix, output) if args.prefix else build_net(output=output)
    print(f"wrote {output}")
    return 0


def _metrics_table(summary: dict) -> str:
    rows = [
        ("episodes", f"{summary['episodes']}"),
        ("collision rate", f"{summary['collision_pct']:.1f} % +- {summary['collision_pct_ci95']:.1f}"),
        ("arrival rate", f"{summary['arrival_pct']:.1f} % +- {summary['arrival_pct_ci95']:.1f}"),
        ("mean return", f"{summary['avg_reward']:.3f} +- {summary['avg_reward_ci95']:.3f}"),
        ("mean ego speed", f"{summary['avg_speed']:.2f} m/s"),
        ("mean length", f"{summary['avg_length']:.2f} decisions"),
        ("crossing time", f"{summary['crossing_time']:.2f} s"),
        ("env steps/s", f"{summary['steps_per_s']:.0f}"),
    ]
    return "\n".join(f"{name:>16}  {value}" for name, value in rows)


def cmd_simulate(args) -> int:
    from cgrl_sumo.mdp.simulate import simulate_policy

    overrides = _overrides(args)
    if args.demand_sweep:
        return _demand_sweep(args, overrides)
    summary = simulate_policy(args.scenario, args.policy, args.episodes, args.seed, args.backend, overrides,
                              heldout=args.heldout, gui=args.gui)
    if args.json:
        _print_json(summary | {"policy": args.policy, "backend": args.backend})
    else:
        print(f"{args.policy} policy on {args.scenario} ({args.backend})")
        print(_metrics_table(summary))
    return 0


def _demand_sweep(args, overrides: dict) -> int:
    """``simulate --demand-sweep``: the policies at each main-road rate, a row each."""
    from cgrl_sumo.experiments.calibration import demand_sweep, plot_demand
    from cgrl_sumo.sim.scenario import load_scenario


    for scenario in args.tasks or [args.scenario]:
        load_scenario(scenario).with_overrides(**overrides)  # bad input fails before any run
    if args.backend != "sumo" and "sumo" in args.policies:
        raise InputError(f"--policies sumo: SUMO's own driver runs on --backend sumo only, not {args.backend!r}")
    if args.figure and not args.figure.endswith(".png"):
        raise InputError(f"--figure {args.figure}: must be a .png path")
    rows = []
    for scenario in args.tasks or [args.scenario]:
        rows += demand_sweep(scenario, args.demand_sweep, args.policies, args.episodes, args.seed, args.backend,
                             overrides, heldout=args.heldout, progress=not args.json)
    if args.figure:
        plot_demand(rows, args.figure, calibrated=args.calibrated)
    if args.json:
        _print_json(rows)
    else:
        for row in rows:
            print(f"main_rate {row['main_rate']:.3f} minor_rate {row['minor_rate']:.3f}  {row['policy']:>8}: "
                  f"C.R. {row['collision_pct']:5.1f} %  arrival {row['arrival_pct']:5.1f} %  A.R. {row['avg_reward']:.2f}")
        if args.figure:
            print(f"wrote {args.figure}")
    return 0


def cmd_compare(args) -> int:
    import pandas as pd

    from cgrl_sumo.mdp.simulate import simulate_policy

    keys = ("collision_pct", "arrival_pct", "avg_reward", "avg_speed", "avg_length", "episodes", "crossing_time", "steps_per_s")
    results = {}
    for backend in ("sumo", "highway"):
        summary = simulate_policy(args.scenario, args.policy, args.episodes, args.seed, backend, _overrides(args))
        results[backend] = {k: summary[k] for k in keys}
    ratio = results["sumo"]["steps_per_s"] / results["highway"]["steps_per_s"]
    if args.json:
        _print_json(results | {"speed_ratio": ratio})
        return 0
    table = pd.DataFrame(results).rename(index={
        "collision_pct": "collision rate [%]", "arrival_pct": "arrival rate [%]", "avg_reward": "mean return",
        "avg_speed": "mean ego speed [m/s]", "avg_length": "mean length [decisions]", "crossing_time": "crossing time [s]",
        "steps_per_s": "env steps/s"})
    print(f"{args.policy} policy on {args.scenario}, {args.episodes} episodes, same seeds on both backends")
    print(table.to_string(float_format=lambda v: f"{v:.3f}"))
    print(f"SUMO / highway-env steps per second: {ratio:.1f}x")
    return 0


def cmd_bench(args) -> int:
    from cgrl_sumo.experiments import bench

    if args.what == "env":
        result = bench.bench_env(backend=args.backend, scenario=args.scenario, steps=args.steps, seed=args.seed,
                                 overrides=_overrides(args))
        if args.json:
            _print_json(result)
        else:
            print(
                f"env: {result['env_steps_per_s']:.0f} decision steps/s over {result['decision_steps']} steps; "
                f"raw {'SUMO' if args.backend == 'sumo' else args.backend}: {result['raw_sim_steps_per_s']:.0f} sim steps/s "
                f"({result['raw_decision_steps_per_s']:.0f} decisions/s, {result['sim_steps_per_decision']} sim steps each); "
                f"env cost / raw cost = {result['env_over_raw']:.2f}; a reset {result['reset_ms']:.1f} ms"
            )
        return 0
    if args.what == "cell":
        for model in args.models or ["gcn-gat-d3qn"]:
            result = bench.bench_cell(model=model, scenario=args.scenario, episodes=args.episodes, eval_episodes=args.eval_episodes,
                                      seed=args.seed, env_steps=args.steps)
            if args.json:
                _print_json(result)
                continue
            s, n = result["seconds"], result["counts"]
            print(f"cell {model} on {args.scenario}: {args.episodes} training + {args.eval_episodes} held-out episodes, "
                  f"{result['total_s']:.1f} s ({result['train_decisions_per_s']:.0f} training decisions/s, "
                  f"{result['ms_per_update']:.2f} ms per update)")
            if "train_over_env" in result:  # --steps 0 skips bench env
                print(f"  training ran at {100 * result['train_over_env']:.0f} % of the env's {result['env_steps_per_s']:.0f} "
                      f"random-policy decisions/s (bench env, {args.steps} steps, measured after the cell in this process)")
            for key, label in (("startup", "start-up"), ("env_step", f"env steps ({n['decisions']})"), ("act", "action selection"),
                               ("update", f"updates ({n['updates']})"), ("train_other", "training loop, rest"),
                               ("eval_env_step", f"evaluation env steps ({n['eval_decisions']})"),
                               ("eval_forward", "evaluation greedy forwards"), ("eval_other", "evaluation, rest")):
                print(f"  {label:>34}  {s[key]:7.2f} s  {100 * s[key] / result['total_s']:5.1f} %")
        return 0
    if args.what == "render":
        result = bench.bench_render(backend=args.backend, scenario=args.scenario, frames=args.steps // 5, seed=args.seed)
        if args.json:
            _print_json(result)
        else:
            print(f"render: {result['render_fps']:.0f} frames/s of {tuple(result['frame_shape'])}; env "
                  f"{result['env_steps_per_s_render_none']:.0f} decision steps/s with render_mode=None, "
                  f"{result['env_steps_per_s_rgb_array']:.0f} with rgb_array (frames not drawn)")
        return 0
    result = bench.bench_learner(models=args.models, batch_size=args.batch_size, repeats=args.repeats, pyg=not args.no_pyg,
                                 threads=args.threads, backend=args.backend, scenario=args.scenario, saturated=args.saturated,
                                 overrides=_overrides(args))
    if args.json:
        _print_json(result)
    else:
        print(f"learner update, batch {result['batch_size']}, {result['torch_threads']} torch thread(s), graphs of "
              f"{result['graphs']}: {result['rows']} rows, {result['present_mean']:.1f} present on average "
              f"(at most {result['present_max']}):")
        for model, ms in result["update_ms"].items():
            pyg = result["pyg_update_ms"].get(model)
            extra = f"   PyG sparse {pyg:7.2f} ms  (x{pyg / ms:.1f})" if pyg else ""
            print(f"  {model:>16}  {ms:7.2f} ms{extra}")
    return 0


def cmd_train(args) -> int:
    from cgrl_sumo.learn.runs import make_train_config
    from cgrl_sumo.learn.train import Trainer

    if args.resume:
        trainer = Trainer.resume(args.resume, episodes=args.episodes, progress=not args.no_progress)
    else:
        episodes = RunConfig().episodes if args.episodes is None else args.episodes
        run = {"backend": args.backend, "scenario": args.scenario, "episodes": episodes, "seed": args.seed,
               "out": args.out, "checkpoint_every": args.checkpoint_every, "preset": args.preset}
        settings, scenario_overrides = _settings(args, train=True)
        config = make_train_config(args.model, run, settings)  # a bad --set value: ConfigError, printed by main
        trainer = Trainer.create(config, scenario_overrides, progress=not args.no_progress)
    run_dir = trainer.run()
    print(f"run folder: {run_dir} ({trainer.episode}/{trainer.config.run.episodes} episodes)")
    if trainer.episode:
        s = trainer.summary()
        print(f"last {s['episodes']} training episodes: C.R. {s['collision_pct']:.1f} %, arrival {s['arrival_pct']:.1f} %, "
              f"A.R. {s['avg_reward']:.2f}, A.V. {s['avg_speed']:.2f} m/s")
    if trainer.done:
        print("next:")
        print(f"  cgrl-sumo evaluate {run_dir} --episodes 2000     # held-out C.R. / A.R. / A.V.")
        print(f"  cgrl-sumo plot {run_dir} --out {run_dir}/curves.png")
    else:
        print(f"continue: cgrl-sumo train --resume {run_dir}")
    return 0


def cmd_sweep(args) -> int:
    from cgrl_sumo.experiments.sweep import SweepSpec, run_sweep

    spec = SweepSpec(
        models=tuple(args.models), tasks=tuple(args.tasks), seeds=tuple(args.seeds), backend=args.backend,
        episodes=args.episodes, eval_episodes=args.eval_episodes, preset=args.preset, settings=tuple(args.set),
        references=not args.no_references, checkpoint_every=args.checkpoint_every,
    )
    settings, scenario_overrides = split_settings(list(spec.settings), train=True)  # bad --set fails before Ray starts
    from cgrl_sumo.learn.runs import make_train_config
    from cgrl_sumo.sim.scenario import load_scenario

    for task in spec.tasks:
        load_scenario(task).with_overrides(**scenario_overrides)
    make_train_config(spec.models[0], {"preset": spec.preset}, settings)
    out = run_sweep(spec, args.out, address=args.address, workers=args.workers, progress=not args.no_progress,
                    results_from=args.results_from)
    print((out / "table3.md").read_text())
    return 0


def cmd_evaluate(args) -> int:
    from cgrl_sumo.config import split_settings
    from cgrl_sumo.learn.evaluate import evaluate

    _, overrides = split_settings(args.set)
    report = evaluate(args.run_dir, episodes=args.episodes, seed=args.seed, backend=args.backend, progress=not args.no_progress,
                      workers=args.workers, scenario=args.scenario, overrides=overrides)
    if args.json:
        _print_json(report)
    else:
        changed = "".join(f", {k}={v}" for k, v in report["overrides"].items())
        print(f"{report['model']} on {report['scenario']}{changed} ({report['backend']}), {report['episodes']} episodes:")
        print(f"  C.R. {report['collision_pct']:.2f} % +- {report['collision_pct_ci95']:.2f}")
        print(f"  arrival {report['arrival_pct']:.2f} % +- {report['arrival_pct_ci95']:.2f}")
        print(f"  A.R. {report['avg_reward']:.3f} +- {report['avg_reward_ci95']:.3f}")
        print(f"  A.V. {report['avg_speed']:.3f} +- {report['avg_speed_ci95']:.3f} m/s")
        print(f"  saved to {report['saved_to']}")
    return 0


def cmd_plot(args) -> int:
    from pathlib import Path

    from cgrl_sumo.experiments.plot import plot_runs

    first = Path(args.run_dirs[0])
    out = Path(args.out) if args.out else first / "curves.png"
    if (first / "sweep.json").is_file():  # a sweep folder: the paper's Fig. 3
        from cgrl_sumo.experiments.plot import plot_sweep

        print(f"wrote {plot_sweep(first, out, window=args.window)}")
        return 0
    print(f"wrote {plot_runs([Path(d) for d in args.run_dirs], out, window=args.window)}")
    return 0


def cmd_frontier(args) -> int:
    from pathlib import Path

    from cgrl_sumo.experiments.frontier import frontier
    from cgrl_sumo.sim.backends import check_backend

    check_backend(args.backend, "--backend")
    if args.workers < 1 or args.episodes < 1:
        raise InputError("--workers/--episodes: must be >= 1")
    for task in args.tasks:
        from cgrl_sumo.sim.scenario import resolve_path

        resolve_path(task)
    for figure in frontier(args.sweeps, Path(args.out), args.tasks, args.episodes, Path(args.cache) if args.cache else None,
                           args.workers, args.backend, tuple(args.distances), tuple(args.horizons), progress=not args.no_progress,
                           route=args.route_rule):
        print(f"wrote {figure} and {figure.with_suffix('.md')}")
    return 0


def cmd_budget(args) -> int:
    from pathlib import Path

    from cgrl_sumo.experiments.budget import budget

    if args.workers < 1 or args.episodes < 1:
        raise InputError("--workers/--episodes: must be >= 1")
    figure = budget(args.runs, Path(args.out), args.episodes, args.workers, progress=not args.no_progress,
                    tasks=args.tasks, models=args.models)
    print(f"wrote {figure} and {figure.with_suffix('.md')}")
    return 0


def cmd_inspect(args) -> int:
    if args.relevance:
        return _relevance(args)
    from cgrl_sumo.experiments.inspect import inspect_state

    print(f"wrote {inspect_state(args.run_dir, args.episode_seed, args.step, args.out)}")
    return 0


def _relevance(args) -> int:
    """``inspect --relevance``: AUCs of the run's A_c and attention against SUMO's relevant HVs."""
    from pathlib import Path

    from cgrl_sumo.experiments.relevance import plot_roc, public, relevance, write_report

    report = relevance(Path(args.run_dir), episodes=args.episodes, seed=args.seed)
    out = Path(args.out) if args.out else Path(args.run_dir) / "relevance.png"
    if out.suffix != ".png":
        raise InputError(f"--out {out}: must be a .png path (the JSON goes beside it)")
    plot_roc(report, out)
    write_report(report, out.with_suffix(".json"))
    if args.json:
        _print_json(public(report))
    else:
        print(f"{report['model']}: {report['hv_rows']} HV rows over {report['episodes']} episodes, "
              f"{report['relevant_rows']} relevant (SUMO), {report['relevant_adjacent_pct']:.1f} % of them adjacent to the ego")
        for name, auc in report["auc"].items():
            print(f"  AUC {name:>16}: {auc:.3f} (adjacent rows only: {report['auc_adjacent'][name]:.3f})")
        if "a_c_mean" in report:
            print(f"  A_c over present edges: mean {report['a_c_mean']:.3f}, std {report['a_c_std']:.3f}")
        if "a_c_ego" in report:
            ego = report["a_c_ego"]
            print(f"  A_c on the ego's {ego['edges']} edges ({ego['relevant_pct']:.1f} % relevant): relevant {ego['relevant_mean']:.3f}, "
                  f"other {ego['other_mean']:.3f}, std {ego['std']:.3f} (the labels' {ego['label_std']:.3f})")
        print(f"wrote {out} and {out.with_suffix('.json')}")
    return 0


# --------------------------------------------------------------------------- parser


def _render_source(args):
    """What ``render`` plays: (scenario, backend, policy, label, edge_weights or None, env
    options), from a run folder (its greedy policy on the observation it was evaluated on:
    an oracle run's privileged edges, drawn; CGRL's A_c row drawn) or a named policy on a
    scenario."""
    from pathlib import Path

    if not args.run:
        from cgrl_sumo.mdp.policies import make_policy
        from cgrl_sumo.sim.scenario import load_scenario

        name = args.policy or "constant"
        scenario = load_scenario(args.scenario).with_overrides(**_overrides(args))
        backend = args.backend or "sumo"
        return scenario, backend, make_policy(name, scenario, backend), f"{name} on {args.scenario}", None, {}
    import torch

    from cgrl_sumo.learn.evaluate import greedy_policy, load_policy
    from cgrl_sumo.learn.nn.layers import as_batch
    from cgrl_sumo.learn.runs import privileged_env, run_scenario

    if args.policy:
        raise InputError("--policy: give a run folder or --policy, not both")
    loaded = load_policy(Path(args.run))
    q = loaded.q
    edge_weights = None
    if q.vgae is not None:  # draw CGRL's A_c row of the ego
        def edge_weights(obs):
            with torch.inference_mode():
                return q.forward_with_causal(*as_batch(obs)).causal.causal_adjacency[0, 0].numpy()
    scenario = run_scenario(loaded.saved).with_overrides(**_overrides(args))
    backend = args.backend or loaded.config.run.backend
    options = privileged_env(loaded.config, training=False)  # the oracle's edges: its policy reads them, the frames draw them
    if options["oracle_edges"] and backend != "sumo":
        raise InputError(f"--backend {backend}: {Path(args.run).name} uses causal.mask=oracle, SUMO's relevance (sumo backend only)")
    return scenario, backend, greedy_policy(q), f"{Path(args.run).name} (greedy)", edge_weights, options


def cmd_render(args) -> int:
    """One episode as frames: a scripted policy on a scenario, or a run's greedy policy."""
    from pathlib import Path

    import numpy as np

    from cgrl_sumo.mdp.env import make_env
    from cgrl_sumo.mdp.render import record_episode, write_animation

    out = Path(args.out)
    if out.suffix.lower() not in (".gif", ".png", ".mp4"):
        raise InputError(f"--out {args.out}: must end in .gif, .png (the last frame) or .mp4")
    if not out.parent.is_dir():
        raise InputError(f"--out {args.out}: folder {out.parent} does not exist")
    scenario, backend, policy, label, edge_weights, options = _render_source(args)
    env = make_env(backend=backend, scenario=scenario, render_mode="rgb_array",
                   ego_driver="sumo" if (not args.run and args.policy == "sumo") else "agent", **options)
    try:
        frames, info = record_episode(env, policy, args.episode_seed, np.random.default_rng(args.episode_seed), edge_weights)
    finally:
        env.close()
    write_animation(frames, out)
    outcome = "collision" if info.get("crashed") else "arrived" if info.get("arrived") else "time out"
    print(f"{label}, episode seed {args.episode_seed}: {len(frames)} frames, {outcome}; wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cgrl-sumo",
        description="Causal graph RL (CGRL) for an unsignalized intersection on SUMO (and highway-env).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_build_net(sub)
    _add_simulate(sub)
    _add_render(sub)
    _add_compare(sub)
    _add_bench(sub)
    _add_train(sub)
    _add_sweep(sub)
    _add_evaluate(sub)
    _add_plot(sub)
    _add_frontier(sub)
    _add_budget(sub)
    _add_inspect(sub)
    return parser


def _add_build_net(sub) -> None:
    p = sub.add_parser("build-net", help="rebuild the bundled net (or yours) from plain-XML sources with netconvert")
    p.add_argument("--prefix", default=None, help="sources PREFIX.nod.xml, PREFIX.edg.xml[, PREFIX.typ.xml] (default: networks/intersection)")
    p.add_argument("--output", default=None, help="output .net.xml (default: PREFIX.net.xml)")
    p.set_defaults(func=cmd_build_net)


def _add_simulate(sub) -> None:
    p = sub.add_parser("simulate", help="run a scripted or reference policy and print collision/arrival rates, return, speed")
    _scenario_args(p)
    p.add_argument("--policy", default="constant", choices=POLICIES,
                   help="constant, accelerate, decelerate, random; references: gap (a gap-acceptance rule on the "
                        "observation), sumo (SUMO's own driver, --backend sumo only)")
    p.add_argument("--demand-sweep", type=float, nargs="+", default=None, metavar="MAIN_RATE",
                   help="run --policies at each main-road rate [veh/s per arm]; the minor rate keeps the scenario's "
                        "minor/main ratio")
    p.add_argument("--policies", nargs="+", default=["constant", "gap", "sumo"], choices=POLICIES,
                   help="with --demand-sweep: the policies to run (default: constant gap sumo)")
    p.add_argument("--tasks", nargs="+", default=None, help="with --demand-sweep: several scenarios, one figure column each")
    p.add_argument("--figure", default=None, help="with --demand-sweep: write the C.R./arrival figure to this PNG")
    p.add_argument("--calibrated", type=float, default=None, metavar="MAIN_RATE",
                   help="with --figure: mark this main-road rate as the calibrated point")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--heldout", action="store_true", help="use the evaluation seeds of 'evaluate --seed SEED' (a baseline on the same episodes)")
    p.add_argument("--gui", action="store_true", help="watch it in sumo-gui (TraCI)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_simulate)


def _add_render(sub) -> None:
    p = sub.add_parser("render", help="one episode as a GIF (or .mp4, or the last frame as .png): a policy on a scenario, or a run's greedy policy")
    p.add_argument("run", nargs="?", default=None, help="a run folder (its greedy policy and scenario); omit for --policy")
    p.add_argument("--scenario", default="left", help="without a run: bundled task or scenario XML (default: left)")
    p.add_argument("--backend", default=None, help="sumo or highway (default: the run's, or sumo)")
    p.add_argument("--policy", default=None, help=f"without a run: {', '.join(POLICIES)} (default: constant)")
    p.add_argument("--episode-seed", type=int, default=0, help="the episode's seed (reset(seed=...))")
    p.add_argument("--hv-count", type=int, default=None, help="override the HV count")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="scenario overrides (repeatable)")
    p.add_argument("--out", required=True, help="output .gif, .mp4 or .png")
    p.set_defaults(func=cmd_render)


def _add_compare(sub) -> None:
    p = sub.add_parser("compare", help="the same scripted policy on SUMO and highway-env, side by side")
    _scenario_args(p, backend=False)
    p.add_argument("--policy", default="constant", choices=[p for p in POLICIES if p != "sumo"])
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_compare)


def _add_bench(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks: 'env' (decision steps/s vs raw SUMO), 'learner' (update ms per model), "
                                     "'render' (frames/s), 'cell' (where a sweep cell's seconds go)")
    p.add_argument("what", choices=["env", "learner", "render", "cell"])
    _scenario_args(p)
    p.add_argument("--steps", type=int, default=2000, help="env, and bench env after a cell: decision steps to time (default 2000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--models", nargs="*", default=None, help="learner: models to time (default: all); cell: default gcn-gat-d3qn")
    p.add_argument("--episodes", type=int, default=100, help="cell: training episodes (default 100; a Table III cell has 1000)")
    p.add_argument("--eval-episodes", type=int, default=200, help="cell: held-out episodes (default 200; Table III: 2000)")
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--repeats", type=int, default=50, help="learner: timed updates per model")
    p.add_argument("--no-pyg", action="store_true", help="learner: skip the PyG sparse baseline")
    p.add_argument("--saturated", action="store_true",
                   help="learner: synthetic graphs of 8-15 present vehicles (the first release's kept HVs) instead of "
                        "the task's own transitions")
    p.add_argument("--threads", type=int, default=None, help="learner: torch threads (default: the trainer's, 1)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)


def _add_train(sub) -> None:
    run = RunConfig()  # the CLI's defaults are the dataclass's
    p = sub.add_parser("train", help=f"train a model (default: {run.model}) on a scenario; resumable")
    _scenario_args(p)
    p.add_argument("--model", default=run.model, help=f"{', '.join(MODELS)} (default: {run.model})")
    p.add_argument("--episodes", type=int, default=None,
                   help=f"training episodes (default {run.episodes}, as the paper; with --resume: extend to this many)")
    p.add_argument("--seed", type=int, default=run.seed, help="master seed, 0-499 (evaluation seeds are disjoint)")
    p.add_argument("--out", default=run.out, help=f"parent folder of run folders (default: {run.out})")
    p.add_argument("--checkpoint-every", type=int, default=run.checkpoint_every,
                   help=f"episodes between checkpoints (default {run.checkpoint_every})")
    p.add_argument("--preset", default=run.preset, choices=LEARNER_PRESETS,
                   help="learner preset: default (learns in 1000 episodes, see README) or table2 (the paper's Table II as written)")
    p.add_argument("--resume", default=None, metavar="RUN_DIR", help="continue a run where it stopped (--episodes may extend it)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train)


def _add_sweep(sub) -> None:
    from cgrl_sumo.experiments.sweep import SweepSpec

    grid = SweepSpec.__dataclass_fields__  # the sweep's defaults are its dataclass's
    p = sub.add_parser("sweep", help="the paper's Table III: models x tasks x seeds, each trained and evaluated, on Ray; resumable")
    p.add_argument("--models", nargs="+", default=list(grid["models"].default), help="default: all seven")
    p.add_argument("--tasks", nargs="+", default=list(grid["tasks"].default), help="bundled tasks or scenario XML paths")
    p.add_argument("--seeds", nargs="+", type=int, default=list(grid["seeds"].default))
    p.add_argument("--backend", default=grid["backend"].default, help="sumo (default) or highway")
    p.add_argument("--episodes", type=int, default=grid["episodes"].default, help="training episodes per cell (paper: 1000)")
    p.add_argument("--eval-episodes", type=int, default=grid["eval_episodes"].default, help="held-out test episodes per cell (paper: 2000)")
    p.add_argument("--preset", default=grid["preset"].default, choices=LEARNER_PRESETS, help="learner preset of every cell")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="applied to every cell (repeatable)")
    p.add_argument("--out", default="sweeps/table3", help="output folder (default: sweeps/table3)")
    p.add_argument("--address", default=None, help="join an existing Ray cluster (default: RAY_ADDRESS, else a local cluster)")
    p.add_argument("--workers", type=int, default=None, help="CPUs of the local cluster (default: all cores)")
    p.add_argument("--checkpoint-every", type=int, default=grid["checkpoint_every"].default, help="episodes between a cell's checkpoints")
    p.add_argument("--no-references", action="store_true", help="skip the constant/gap/sumo reference cells")
    p.add_argument("--results-from", action="append", default=[], metavar="CSV",
                   help="results.csv of the same grid run elsewhere (another session or machine): its cells count as "
                        "finished and are not rerun; backend and episode counts are checked (repeatable)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_sweep)


def _add_evaluate(sub) -> None:
    p = sub.add_parser("evaluate", help="greedy policy of a run on held-out seeds: C.R., A.R., A.V. with 95%% CIs")
    p.add_argument("run_dir")
    p.add_argument("--episodes", type=int, default=2000, help="test episodes (paper: 2000)")
    p.add_argument("--seed", type=int, default=0, help="evaluation seed (disjoint from training seeds)")
    p.add_argument("--backend", default=None, help="evaluate on another backend than the one trained on")
    p.add_argument("--workers", type=int, default=1, help="processes to split the episodes over, one SUMO each (default 1)")
    p.add_argument("--scenario", default=None, help="evaluate on another task or scenario XML (the run's scenario overrides carry over)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="scenario override for this evaluation, e.g. traffic.main_rate=0.2 (repeatable; recorded in the file name)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_evaluate)


def _add_plot(sub) -> None:
    p = sub.add_parser("plot", help="training curves (reward and loss, smoothed) of runs, or of a sweep folder (the paper's Fig. 3), as a PNG")
    p.add_argument("run_dirs", nargs="+")
    p.add_argument("--out", default=None, help="PNG path (default: <first run>/curves.png)")
    p.add_argument("--window", type=int, default=50, help="smoothing window in episodes")
    p.set_defaults(func=cmd_plot)


def _add_frontier(sub) -> None:
    from cgrl_sumo.experiments.frontier import DISTANCES, HORIZONS

    p = sub.add_parser("frontier", help="C.R. against A.V. and arrival: the gap rule over a grid, constant, sumo and "
                       "every learner of the sweeps, on the same held-out episodes (frontier-<task>.png/.md)")
    p.add_argument("sweeps", nargs="*", help="sweep folders, or LABEL=FOLDER (their results.csv)")
    p.add_argument("--tasks", nargs="+", default=list(TASKS))
    p.add_argument("--episodes", type=int, default=2000, help="held-out episodes per rule point (the sweep's --eval-episodes)")
    p.add_argument("--out", default="docs/figures", help="folder of the figures and tables")
    p.add_argument("--cache", default=None, help="folder of the rule points' JSON (default: runs/frontier-cache); a rerun reuses them")
    p.add_argument("--workers", type=int, default=1, help="processes for the rule points, one SUMO each")
    p.add_argument("--backend", default="sumo")
    p.add_argument("--distances", nargs="+", type=float, default=list(DISTANCES), help="[m] the gap rule's safe distances")
    p.add_argument("--horizons", nargs="+", type=float, default=list(HORIZONS), help="[s] the gap rule's horizons")
    p.add_argument("--route-rule", action="store_true",
                   help="also the gap rule predicting each HV along its lane (prediction=route: the net's routes through the "
                        "junction), its points and front drawn beside the constant-velocity rule's")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_frontier)


def _add_budget(sub) -> None:
    p = sub.add_parser("budget", help="held-out C.R. and A.V. against training episodes, from the snapshots runs kept "
                       "(train/sweep --set run.snapshots=\"250 500\"); PNG and a table beside it")
    p.add_argument("runs", nargs="+", help="run folders or sweep folders")
    p.add_argument("--episodes", type=int, default=2000, help="held-out episodes per point (cached in each run's evaluation/)")
    p.add_argument("--workers", type=int, default=1, help="processes per evaluation, one SUMO each")
    p.add_argument("--out", default="budget.png", help="PNG path; the table is written beside it as .md")
    p.add_argument("--tasks", nargs="+", help="only the runs of these tasks (the scenario's task name; default: all)")
    p.add_argument("--models", nargs="+", help="only the runs of these models (default: all)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_budget)


def _add_inspect(sub) -> None:
    p = sub.add_parser("inspect", help="PNG of one state's observed adjacency beside CGRL's causal adjacency")
    p.add_argument("run_dir")
    p.add_argument("--episode-seed", type=int, default=0, help="env seed of the episode to play")
    p.add_argument("--step", type=int, default=2, help="decisions to play (greedy) before drawing")
    p.add_argument("--out", default=None, help="PNG path (default: RUN_DIR/inspect_seed<S>_step<K>.png, or RUN_DIR/relevance.png)")
    p.add_argument("--relevance", action="store_true",
                   help="ROC AUC of A_c, GATv2 attention and inverse distance against SUMO's relevant HVs (leader, junction foes)")
    p.add_argument("--episodes", type=int, default=200, help="with --relevance: held-out episodes (default 200)")
    p.add_argument("--seed", type=int, default=0, help="with --relevance: evaluation seed")
    p.add_argument("--json", action="store_true", help="with --relevance: print the report as JSON")
    p.set_defaults(func=cmd_inspect)


def _warn_one_line(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"cgrl-sumo: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    warnings.showwarning = _warn_one_line
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:  # Ctrl-C: whatever was running saved what it could and said so
        return 130
    except ConfigError as error:  # a --set/--hv-count value (scenario files raise InputError with their path)
        print(f"cgrl-sumo: error: --set {error}", file=sys.stderr)
        return error.exit_code
    except InputError as error:
        print(f"cgrl-sumo: error: {error}", file=sys.stderr)
        return error.exit_code


if __name__ == "__main__":
    sys.exit(main())
